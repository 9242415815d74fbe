"""Where things live, from one place: the project folder of a checkout, else the working folder."""

from __future__ import annotations

from pathlib import Path

_CHECKOUT = Path(__file__).resolve().parents[1]
PROJECT_ROOT = _CHECKOUT if (_CHECKOUT / "pyproject.toml").exists() else Path.cwd()
DATA = PROJECT_ROOT / "data"
NOTEBOOKS = PROJECT_ROOT / "notebooks"
REPORTS = PROJECT_ROOT / "reports"
FIGURES = REPORTS / "figures"
TABLES = REPORTS / "tables"


def folder(given: str | Path | None, default: Path) -> Path:
    """`given` as a path, or `default` when it is None (a notebook parameter left unset)."""
    return default if given is None else Path(given)
