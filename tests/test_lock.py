"""The lock file pins every dependency, and the environment `make install` built follows it."""

from __future__ import annotations

import re
import tomllib
from importlib import metadata
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
LOCK = ROOT / "requirements" / "lock.txt"


def normalised(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def locked() -> dict[str, str]:
    pins = {}
    for line in LOCK.read_text().splitlines():
        if line and not line.startswith("#"):
            name, version = line.split("==")
            pins[normalised(name)] = version
    return pins


def test_lock_pins_every_requirement_of_the_package_and_its_extras():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    extras = project["optional-dependencies"]
    wanted = [*project["dependencies"], *extras["dev"], *extras["dask"], *extras["gym"]]
    names = {normalised(re.split(r"[<>=!~\[; ]", spec, maxsplit=1)[0]) for spec in wanted}
    assert names <= set(locked())
    assert "rsrl" not in locked()


def test_installed_versions_are_the_locked_ones():
    pins = locked()
    installed = {normalised(d.metadata["Name"]): d.version for d in metadata.distributions()}
    differing = {n: (v, installed.get(n)) for n, v in pins.items() if installed.get(n) != v}
    assert not differing, f"run `make install` to follow {LOCK.name}: {differing}"
