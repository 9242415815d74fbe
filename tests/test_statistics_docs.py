"""docs/statistics.md names only functions that exist: its table of where each definition lives
is checked against the statistics modules."""

from __future__ import annotations

import importlib
import re
from pathlib import Path

DOC = Path(__file__).resolve().parents[1] / "docs" / "statistics.md"


def named_functions() -> list[tuple[str, str]]:
    """(module, name) of every function the table names; a bare name belongs to the module
    named last before it in its cell."""
    table = DOC.read_text().split("## Where each definition lives", 1)[1]
    found = []
    for row in table.splitlines():
        cells = row.split("|")
        if len(cells) < 4 or cells[2].strip() in ("function", "---"):
            continue
        module = None
        for item in re.findall(r"`([^`]+)`", cells[2]):
            if item.startswith("rsrl."):
                module, name = item.rsplit(".", 1)
            else:
                name = item.split(" ")[0]
            found.append((module, name))
    return found


def test_every_function_the_statistics_page_names_exists():
    named = named_functions()
    assert len(named) > 30
    missing = [
        f"{module}.{name}"
        for module, name in named
        if not hasattr(importlib.import_module(module), name)
    ]
    assert not missing, f"docs/statistics.md names what does not exist: {missing}"
