"""The data folder a notebook opened interactively defaults to.

`rsrl report` hands every notebook it executes its folders as parameters, resolved against the
working directory (`rsrl.cli`), and the notebooks themselves ship inside the package. This is
only the default of a person's session (`make lab`) that leaves `data_dir` unset: the
checkout's `data/` when the package runs from the checkout, else the working directory's.
"""

from __future__ import annotations

from pathlib import Path

_CHECKOUT = Path(__file__).resolve().parents[1]
DATA = (_CHECKOUT if (_CHECKOUT / "pyproject.toml").exists() else Path.cwd()) / "data"


def folder(given: str | Path | None, default: Path) -> Path:
    """`given` as a path, or `default` when it is None (a notebook parameter left unset)."""
    return default if given is None else Path(given)
