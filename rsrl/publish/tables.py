"""Numbers rounded to what they mean, for tables people read (CSV for reading, LaTeX).

One rule per kind of column, decided from its name, so every exported table rounds alike:
episodes, steps, runs and other counts are whole numbers, their means keep one decimal (a mean
of 47.6 steps is not 48); returns have one decimal; fractions
and probabilities three; parameters are shown exactly as configured; other reals two decimals.
A confidence bound (``ci_low``/``ci_high``, "CI low"/"CI high", ``settling_ci_low``, ...) is
rounded like the estimate in the column just before it. Full precision stays in the parquet files.
"""

from __future__ import annotations

import csv
import math
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Literal

import numpy as np
import pandas as pd

from rsrl.files import atomic_write
from rsrl.model.config import PARAMETERS

Kind = Literal["count", "mean_count", "return", "fraction", "parameter", "real", "text"]
DECIMALS: Mapping[Kind, int] = {"count": 0, "mean_count": 1, "return": 1, "fraction": 3, "real": 2}
"""Decimals kept per kind; a parameter keeps all its digits, text is left alone."""
PARAMETER_COLUMNS = (*PARAMETERS, "value", "tolerance")
"""Columns holding parameter values, shown exactly, never rounded (``value`` is the swept one of
a convergence table)."""

_KIND_PATTERNS: tuple[tuple[Kind, re.Pattern[str]], ...] = (
    ("fraction", re.compile(r"fraction|probabilit|share|rate\b|p[ _-]?value|^p\b")),
    ("mean_count", re.compile(r"\bmean\b.*(episode|steps?\b)")),
    (
        "count",
        re.compile(
            r"episode|steps?\b|runs\b|seeds?\b|pairs|censored|count|shortest|^l\*$|wins|losses|undecid|excess"
        ),
    ),
    ("return", re.compile(r"return|reward")),
)
_CI_BOUND = re.compile(r"^(?:.+[ _])?ci[ _](low|high)$")
"""A confidence bound: ``ci_low``, ``CI high``, ``settling_ci_low``, ..."""


def _normalised(name: object) -> str:
    return str(name).strip().lower()


def is_ci_bound(name: object) -> bool:
    """Whether a column is the lower or upper bound of a confidence interval."""
    return bool(_CI_BOUND.match(_normalised(name)))


def column_kind(name: object, values: pd.Series) -> Kind:
    """The kind of a column, from its name and dtype (see the module docstring)."""
    if not (pd.api.types.is_numeric_dtype(values) and not pd.api.types.is_bool_dtype(values)):
        return "text"
    key = _normalised(name)
    if key in PARAMETER_COLUMNS:
        return "parameter"
    words = key.replace("_", " ")
    for kind, pattern in _KIND_PATTERNS:
        if pattern.search(words):
            return kind
    return "real"


def column_kinds(frame: pd.DataFrame) -> dict[str, Kind]:
    """The kind of every column of `frame`; a CI bound takes its estimate's (the column before)."""
    kinds: dict[str, Kind] = {}
    previous: Kind = "real"
    for name in frame.columns:
        kind = column_kind(name, frame[name])
        if is_ci_bound(name) and kind != "text":
            kind = previous
        else:
            previous = kind
        kinds[name] = kind
    return kinds


def round_value(value: float, kind: Kind) -> float:
    """`value` rounded for `kind` (numpy's half to even); inf and NaN are kept as they are."""
    return float(_rounded(np.asarray(value, dtype=float), kind))


def _rounded(values: np.ndarray, kind: Kind) -> np.ndarray:
    if kind in ("parameter", "text"):
        return values
    return np.round(values, DECIMALS[kind]) + 0.0  # + 0.0 turns -0.0 into 0.0


def round_for_reading(frame: pd.DataFrame) -> pd.DataFrame:
    """A copy of `frame` with every numeric column rounded to what it means.

    Count columns without inf or NaN become integers; with them they stay float (inf marks a
    run that never converged).
    """
    rounded = frame.copy()
    for name, kind in column_kinds(frame).items():
        if kind in ("parameter", "text"):
            continue
        column = _rounded(frame[name].to_numpy(dtype=float, na_value=np.nan), kind)
        if kind == "count" and np.isfinite(column).all():
            column = column.astype(np.int64)
        rounded[name] = column
    return rounded


def format_number(value: float) -> str:
    """A rounded number as plain text: ``57``, ``962.6``, ``0.95``, ``inf``, ``nan``."""
    if not math.isfinite(value):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")
    return str(int(value)) if float(value).is_integer() else repr(float(value))


def write_csv(frame: pd.DataFrame, path: Path, source: str | None = None) -> Path:
    """Write `frame` rounded for reading as CSV at `path` (atomically), first line
    ``# source: ...`` when `source` is given; read it back with ``read_csv(path, comment="#")``.

    Every text field is quoted (a name holding ``#``, a comma, a quote or a line break reads
    back as it was, and never as a comment); numbers are not.
    """
    rounded = round_for_reading(frame)

    def write(temporary: Path) -> None:
        with temporary.open("w", newline="", encoding="utf-8") as handle:
            if source:
                handle.write(f"# source: {' '.join(source.split())}\n")
            rounded.to_csv(handle, index=False, quoting=csv.QUOTE_NONNUMERIC)

    return atomic_write(path, write)
