"""The folders rsrl reads and writes by default, named once.

The command line and the Python API resolve `DATA_FOLDER` (results) and `REPORTS_FOLDER`
(pages, figures, tables) against the working directory, and `rsrl report` hands every notebook
it executes its folders as parameters (the notebooks ship inside the package). `DATA` is only
the default of a person's session (`make lab`) that leaves `data_dir` unset: the checkout's
`data/` when the package runs from the checkout, else the working directory's.
"""

from __future__ import annotations

from pathlib import Path

DATA_FOLDER = Path("data")
"""Results: one parquet table per experiment, and the cache of run units."""
REPORTS_FOLDER = Path("reports")
"""Pages (HTML), with `figures/` and `tables/` beside them."""
_CHECKOUT = Path(__file__).resolve().parents[1]
DATA = (_CHECKOUT if (_CHECKOUT / "pyproject.toml").exists() else Path.cwd()) / DATA_FOLDER


def folder(given: str | Path | None, default: Path) -> Path:
    """`given` as a path, or `default` when it is None (a notebook parameter left unset)."""
    return default if given is None else Path(given)
