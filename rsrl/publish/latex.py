"""Tables as booktabs LaTeX, one ``table`` environment per file, ready for a paper.

Each table has a first comment line naming the data it came from, ``\\caption`` and ``\\label``
derived from its name, numbers rounded by `rsrl.publish.tables` (a confidence interval as one
``[low, high]`` column, a never-converged episode as "not converged"), the parameters by their
declared symbols (α → ``$\\alpha$``, Ep_rule → ``$Ep_{\\textrm{rule}}$``) and every other
LaTeX special character escaped. The only package it needs is ``booktabs``.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from pathlib import Path

import pandas as pd

from rsrl.files import atomic_write
from rsrl.model.config import PARAMETERS
from rsrl.publish.tables import DECIMALS, Kind, column_kinds, is_ci_bound, round_value

_GREEK = {"α": r"\alpha", "ε": r"\varepsilon", "γ": r"\gamma"}
SHORTEST_PATH = r"$L^*$"
"""How L* (the shortest path, column ``shortest_path``) is written."""


def _math(symbol: str) -> str:
    """A parameter's declared symbol in LaTeX: ``α`` -> ``$\\alpha$``, ``Ep_rule`` ->
    ``$Ep_{\\textrm{rule}}$``."""
    if symbol in _GREEK:
        return f"${_GREEK[symbol]}$"
    base, _, subscript = symbol.partition("_")
    return rf"${base}_{{\textrm{{{subscript}}}}}$" if subscript else f"${symbol}$"


SYMBOLS: dict[str, str] = {
    key: _math(parameter.symbol)
    for name, parameter in PARAMETERS.items()
    if parameter.symbol != name
    for key in (name, parameter.symbol.lower())
} | {"shortest_path": SHORTEST_PATH, "l*": SHORTEST_PATH}
"""Parameter names and their declared symbols (Table I's labels), lower case -> LaTeX."""

_CHARACTERS = {
    "\\": r"\textbackslash{}", "&": r"\&", "%": r"\%", "$": r"\$", "#": r"\#", "_": r"\_",
    "{": r"\{", "}": r"\}", "~": r"\textasciitilde{}", "^": r"\textasciicircum{}",
    "<": r"\textless{}", ">": r"\textgreater{}",
    "α": r"$\alpha$", "ε": r"$\varepsilon$", "γ": r"$\gamma$", "·": r"$\cdot$", "−": "$-$",
    "–": "--", "—": "---", "…": r"\ldots{}", "≤": r"$\leq$", "≥": r"$\geq$", "⌈": r"$\lceil$",
    "⌉": r"$\rceil$", "×": r"$\times$", "±": r"$\pm$", "§": r"\S{}", "∞": r"$\infty$",
}  # fmt: skip
"""Characters LaTeX treats specially, and the non-ASCII ones our tables use."""
_NEGATIVE = re.compile(r"-\d+(\.\d+)?(e[-+]?\d+)?")
SMALLEST_FRACTION = 10.0 ** -DECIMALS["fraction"]
"""A fraction or probability below this (but not 0) reads ``<0.001``."""
NOT_CONVERGED = "not converged"
"""How an infinite episode or step count (a run that never converged) reads in a table."""
MISSING = "--"
LONG_TEXT = 32
"""A text column with a longer entry wraps, in a paragraph column."""
TEXT_WIDTH = 0.6
"""Share of the line width that the wrapping columns divide among themselves."""


def escape(text: str) -> str:
    """`text` with LaTeX's special characters escaped and our non-ASCII symbols as LaTeX."""
    return "".join(_CHARACTERS.get(character, character) for character in text)


def symbol(name: object) -> str:
    """A parameter's symbol for a name or Table I label (``alpha``, ``α``, ``Ep_rule``), else ''."""
    return SYMBOLS.get(str(name).strip().lower(), "")


def header(name: object) -> str:
    """A column heading: a parameter's symbol, else the name escaped (rename columns to taste)."""
    return symbol(name) or escape(str(name))


def label(name: str) -> str:
    r"""The ``\label`` of the table called `name`: ``tab:`` and its letters, digits and dashes."""
    return "tab:" + re.sub(r"[^A-Za-z0-9]+", "-", name).strip("-").lower()


def caption(name: str) -> str:
    """The default caption of the table called `name`: its words, first one capitalised."""
    words = re.sub(r"[_\s]+", " ", name).strip()
    return escape(words[:1].upper() + words[1:])


def _number(value: float, kind: Kind) -> str:
    if math.isnan(value):
        return MISSING
    if math.isinf(value):
        return r"$\infty$" if value > 0 else r"$-\infty$"
    if kind == "fraction" and 0 < abs(value) < SMALLEST_FRACTION:
        return rf"$<{SMALLEST_FRACTION:g}$"  # a p-value of 2e-9 is not 0.000
    text = f"{value:g}" if kind == "parameter" else f"{round_value(value, kind):.{DECIMALS[kind]}f}"
    return f"${text}$" if text.startswith("-") else text


def cell(value: object, kind: Kind) -> str:
    """One table entry: text escaped (a parameter label as its symbol), a number rounded."""
    if value is None or value is pd.NA or (isinstance(value, float) and math.isnan(value)):
        return MISSING
    if kind == "text":
        text = f"{value:g}" if isinstance(value, float) else str(value)
        if _NEGATIVE.fullmatch(text):  # a number given as text, e.g. Table I's "-1"
            return f"${text}$"
        return symbol(text) or escape(text)
    if kind == "count" and math.isinf(float(value)) and float(value) > 0:
        return NOT_CONVERGED
    return _number(float(value), kind)


def _interval(low: object, high: object, kind: Kind) -> str:
    if pd.isna(low) or pd.isna(high):
        return MISSING
    return f"[{_number(float(low), kind)}, {_number(float(high), kind)}]"


def _pairs_with_next(name: object, following: object) -> bool:
    """Whether `name` is a CI's lower bound and `following` its upper bound."""
    low, high = str(name).lower(), str(following).lower()
    return is_ci_bound(name) and low.endswith("low") and high == low[:-3] + "high"


def _columns(frame: pd.DataFrame) -> list[tuple[str, Kind, list[str]]]:
    """(heading, kind, entries) per output column; a CI's two bounds become one column."""
    kinds = column_kinds(frame)
    names = list(frame.columns)
    columns, index = [], 0
    while index < len(names):
        name = names[index]
        kind = kinds[name]
        following = names[index + 1] if index + 1 < len(names) else None
        if kind != "text" and following is not None and _pairs_with_next(name, following):
            pairs = zip(frame[name], frame[following], strict=True)
            columns.append((r"95\,\% CI", kind, [_interval(a, b, kind) for a, b in pairs]))
            index += 2
            continue
        columns.append((header(name), kind, [cell(value, kind) for value in frame[name]]))
        index += 1
    return columns


def _alignment(columns: list[tuple[str, Kind, list[str]]]) -> str:
    long = [k for k, (_, kind, entries) in enumerate(columns)
            if kind == "text" and max(map(len, entries), default=0) > LONG_TEXT]  # fmt: skip
    width = f"{TEXT_WIDTH / len(long):.2f}" if long else ""
    return "".join(
        (rf"p{{{width}\linewidth}}" if k in long else "l") if kind == "text" else "r"
        for k, (_, kind, _) in enumerate(columns)
    )


def latex_table(
    frame: pd.DataFrame, name: str, *, title: str | None = None, source: str | None = None
) -> str:
    r"""`frame` as a booktabs ``table``: ``\caption`` `title` (default from `name`), ``\label``.

    A named index (Table I's parameter names) becomes the first column. `source` names the data
    the table came from, in the first line as a comment.
    """
    if not isinstance(frame.index, pd.RangeIndex) or frame.index.name is not None:
        frame = frame.reset_index()
    columns = _columns(frame)
    rows = zip(*(entries for _, _, entries in columns), strict=True) if columns else iter(())
    body = [" & ".join(row) + r" \\" for row in rows]
    lines = [
        f"% source: {' '.join((source or 'not recorded').split())}",
        r"% needs \usepackage{booktabs}",
        r"\begin{table}",
        r"\centering",
        rf"\caption{{{escape(title) if title is not None else caption(name)}}}",
        rf"\label{{{label(name)}}}",
        rf"\begin{{tabular}}{{{_alignment(columns)}}}",
        r"\toprule",
        " & ".join(heading for heading, _, _ in columns) + r" \\",
        r"\midrule",
        *body,
        r"\bottomrule",
        r"\end{tabular}",
        r"\end{table}",
    ]
    return "\n".join(lines) + "\n"


def write_latex_table(
    frame: pd.DataFrame,
    directory: Path | str,
    name: str,
    *,
    title: str | None = None,
    source: str | None = None,
) -> Path:
    """Write `latex_table` to `directory/name.tex` (atomically) and return its path."""
    text = latex_table(frame, name, title=title, source=source)
    return atomic_write(Path(directory) / f"{name}.tex", lambda t: t.write_text(text))


def standalone_document(tables: Sequence[str]) -> str:
    """A minimal LaTeX document around `tables` (texts of `latex_table`), to compile or preview."""
    parts = [r"\documentclass{article}", r"\usepackage{booktabs}", r"\begin{document}"]
    return "\n".join([*parts, *tables, r"\end{document}"]) + "\n"
