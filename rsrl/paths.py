"""Where the checkout keeps its notebooks, and the folders a notebook opened there defaults to.

The command line resolves `data/` and `reports/` against the working directory (`rsrl.cli`);
these are only the defaults of a notebook opened interactively in the checkout, whose own
working directory is `notebooks/`.
"""

from __future__ import annotations

from pathlib import Path

_CHECKOUT = Path(__file__).resolve().parents[1]
PROJECT_ROOT = _CHECKOUT if (_CHECKOUT / "pyproject.toml").exists() else Path.cwd()
NOTEBOOKS = PROJECT_ROOT / "notebooks"
DATA = PROJECT_ROOT / "data"


def folder(given: str | Path | None, default: Path) -> Path:
    """`given` as a path, or `default` when it is None (a notebook parameter left unset)."""
    return default if given is None else Path(given)
