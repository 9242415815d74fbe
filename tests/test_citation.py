"""The licence and citation files agree with the package metadata."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def project() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]


def test_license_file_is_the_licence_pyproject_names():
    assert project()["license"] == "MIT"
    assert project()["license-files"] == ["LICENSE"]
    text = (ROOT / "LICENSE").read_text()
    assert text.startswith("MIT License\n")
    assert "Permission is hereby granted, free of charge" in text


def test_citation_names_this_version_and_the_reproduced_paper():
    text = (ROOT / "CITATION.cff").read_text()
    top = dict(re.findall(r"^([a-z-]+): (.+)$", text, flags=re.MULTILINE))
    assert top["cff-version"] == "1.2.0"
    assert top["type"] == "software"
    assert top["version"] == f'"{project()["version"]}"'
    assert top["license"] == "MIT"
    references = text.split("\nreferences:\n", 1)[1]
    assert (
        'title: "Reinforcement Learning for Robots Path Planning with Rule-based Shallow-trial"'
        in references
    )
