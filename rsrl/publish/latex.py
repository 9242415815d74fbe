"""Tables as booktabs LaTeX, one ``table`` environment per file, ready for a paper.

Each table has a first comment line naming the data it came from, ``\\caption`` and ``\\label``
derived from its name, numbers rounded by `rsrl.publish.tables` (every confidence interval as one
``[low, high]`` column at its estimate's precision, a never-converged episode as "not
converged", a parameter as configured), parameter names by their declared symbols (α ->
``$\\alpha$``, Ep_rule -> ``$Ep_{\\textrm{rule}}$``) in headings and in a ``parameter``
column only, and every other text escaped for LaTeX: its special characters, line breaks (one
space: a caption is one paragraph) and any non-ASCII character (Greek and the symbols our tables
use as math, accented letters as accent commands, anything else by its code point), so that
pdflatex with nothing but ``booktabs`` compiles it. A table is laid out to fit a one-column
page's ``\\textwidth``: headings wrap, the type shrinks as far as ``\\scriptsize``, long text
wraps; one wider than a column of a two-column paper is a page-wide ``table*``.
"""

from __future__ import annotations

import math
import re
import unicodedata
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from rsrl.files import atomic_write
from rsrl.model.config import PARAMETERS
from rsrl.publish.tables import (
    DECIMALS,
    Kind,
    column_kinds,
    format_number,
    is_ci_bound,
    round_value,
)

_GREEK = {
    "α": r"\alpha", "β": r"\beta", "γ": r"\gamma", "δ": r"\delta", "ε": r"\varepsilon",
    "ζ": r"\zeta", "η": r"\eta", "θ": r"\theta", "ι": r"\iota", "κ": r"\kappa",
    "λ": r"\lambda", "μ": r"\mu", "ν": r"\nu", "ξ": r"\xi", "π": r"\pi", "ρ": r"\rho",
    "σ": r"\sigma", "ς": r"\varsigma", "τ": r"\tau", "υ": r"\upsilon", "φ": r"\varphi",
    "χ": r"\chi", "ψ": r"\psi", "ω": r"\omega", "Γ": r"\Gamma", "Δ": r"\Delta",
    "Θ": r"\Theta", "Λ": r"\Lambda", "Ξ": r"\Xi", "Π": r"\Pi", "Σ": r"\Sigma",
    "Υ": r"\Upsilon", "Φ": r"\Phi", "Ψ": r"\Psi", "Ω": r"\Omega", "µ": r"\mu",
}  # fmt: skip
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
    "<": r"\textless{}", ">": r"\textgreater{}", "|": r"\textbar{}", '"': r"\texttt{\char34}",
    "·": r"$\cdot$", "−": "$-$", "–": "--", "—": "---", "…": r"\ldots{}", "≤": r"$\leq$",
    "≥": r"$\geq$", "≠": r"$\neq$", "≈": r"$\approx$", "⌈": r"$\lceil$", "⌉": r"$\rceil$",
    "⌊": r"$\lfloor$", "⌋": r"$\rfloor$", "×": r"$\times$", "÷": r"$\div$", "±": r"$\pm$",
    "→": r"$\rightarrow$", "←": r"$\leftarrow$", "∞": r"$\infty$", "√": r"$\surd$",
    "∑": r"$\sum$", "∈": r"$\in$", "°": r"$^\circ$", "²": r"$^2$", "³": r"$^3$",
    "§": r"\S{}", "¶": r"\P{}", "©": r"\copyright{}", "‘": "`", "’": "'", "“": "``",
    "”": "''", "„": ",,", "•": r"$\bullet$", "ß": r"\ss{}", "æ": r"\ae{}",
    "Æ": r"\AE{}", "ø": r"\o{}", "Ø": r"\O{}", "œ": r"\oe{}", "Œ": r"\OE{}", "ł": r"\l{}",
    "Ł": r"\L{}", "ı": r"\i{}", "¡": r"!`", "¿": r"?`",
} | {letter: f"${command}$" for letter, command in _GREEK.items()}  # fmt: skip
"""Characters LaTeX treats specially, and the non-ASCII ones it can set without a package."""
_ACCENTS = {
    "\u0300": "`", "\u0301": "'", "\u0302": "^", "\u0303": "~", "\u0304": "=", "\u0306": "u",
    "\u0307": ".", "\u0308": '"', "\u030a": "r", "\u030b": "H", "\u030c": "v", "\u0327": "c",
    "\u0328": "k",
}  # fmt: skip
"""Combining accents and LaTeX's accent commands for them (é -> ``\\'{e}``)."""
_NEGATIVE = re.compile(r"-\d+(\.\d+)?(e[-+]?\d+)?")
SMALLEST_FRACTION = 10.0 ** -DECIMALS["fraction"]
"""A fraction or probability below this (but not 0) reads ``<0.001``."""
NOT_CONVERGED = "not converged"
"""How an infinite episode or step count (a run that never converged) reads in a table."""
MISSING = "--"
CI_HEADING = r"95\,\% CI"
PARAMETER_COLUMN = "parameter"
"""The one column whose text cells are parameter names (typeset as their symbols)."""
TEXT_WIDTH_PT = 345.0
"""``\\textwidth`` of a one-column article at 10 pt (the preview's): what a table must fit."""
COLUMN_WIDTH_PT = 252.0
"""A column of a two-column paper: a table wider than this is declared page-wide (``table*``)."""
CHAR_PT = 5.0
"""Width of an average character at 10 pt, with slack: the layout's estimate of a cell."""
TABCOLSEP_PT = 6.0
"""LaTeX's space on each side of a column (``\\tabcolsep``)."""
SLACK = 0.9
"""Share of the width a layout plans to fill: what the estimate of a cell may be off by."""
WORD_SLACK = 1.45
"""How much wider than the average a paragraph column's longest word may be (``map_a``)."""
GAPS_PT = (TABCOLSEP_PT, 3.0)
"""Column gaps a table may use: LaTeX's own, then a narrower one."""
SIZES = (("", 1.0), (r"\small", 0.9), (r"\footnotesize", 0.8), (r"\scriptsize", 0.7))
"""Type sizes a table may shrink to, and their scale."""


def escape(text: object) -> str:
    """`text` for LaTeX's text mode: whitespace runs (line breaks too) as one space, special
    characters escaped, non-ASCII as LaTeX (`_CHARACTERS`, accents), anything else by its
    code point."""
    words = " ".join(str(text).split())
    return "".join(_escaped(character) for character in unicodedata.normalize("NFC", words))


def _escaped(character: str) -> str:
    if character in _CHARACTERS:
        return _CHARACTERS[character]
    if character.isascii():
        return character if character.isprintable() else _code_point(character)
    base, *marks = unicodedata.normalize("NFD", character)
    if base.isascii() and base.isalpha() and marks and all(m in _ACCENTS for m in marks):
        for mark in marks:
            base = rf"\{_ACCENTS[mark]}{{{base}}}"
        return base
    return _code_point(character)


def _code_point(character: str) -> str:
    """A character LaTeX cannot set without a package, shown by its code point."""
    return rf"\texttt{{U+{ord(character):04X}}}"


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
    if kind == "parameter":  # as configured: 0.125 and 1e-05 as they were given, 20 as 20
        text = format_number(value)
    else:
        text = f"{round_value(value, kind):.{DECIMALS[kind]}f}"
    return f"${text}$" if text.startswith("-") else text


def cell(value: object, kind: Kind, parameters: bool = False) -> str:
    """One table entry: text escaped, a number rounded. Only where the cell names parameters
    (`parameters`: the ``parameter`` column) is a parameter name typeset as its symbol."""
    if value is None or value is pd.NA or (isinstance(value, float) and math.isnan(value)):
        return MISSING
    if kind == "text":
        text = f"{value:g}" if isinstance(value, float) else str(value)
        if _NEGATIVE.fullmatch(text):  # a number given as text, e.g. Table I's "-1"
            return f"${text}$"
        if parameters:
            names = [name.strip() for name in text.split(",")]
            return ", ".join(symbol(name) or escape(name) for name in names)
        return escape(text)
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
            columns.append((CI_HEADING, kind, [_interval(a, b, kind) for a, b in pairs]))
            index += 2
            continue
        parameters = str(name).strip().lower() == PARAMETER_COLUMN
        entries = [cell(value, kind, parameters) for value in frame[name]]
        columns.append((header(name), kind, entries))
        index += 1
    return columns


def visible_length(entry: str) -> int:
    """About how many characters wide `entry` (LaTeX) is printed: a command (a symbol such as
    ``\\infty``) counts as two, an escaped character as one."""
    text = re.sub(r"\\.", "x", re.sub(r"\\[A-Za-z]+(\{\})?", "xx", entry))
    return len(re.sub(r"[${}]", "", text))


def _wrapped(heading: str, width: int) -> list[str]:
    """The words of `heading` in lines of at most `width` visible characters (a word longer
    than that has a line of its own)."""
    lines: list[str] = []
    for word in heading.split(" "):
        if lines and visible_length(lines[-1]) + 1 + visible_length(word) <= width:
            lines[-1] += " " + word
        else:
            lines.append(word)
    return lines


@dataclass(frozen=True)
class Layout:
    """How a table is set: type size, column gap, column specification, headings, and whether
    it is page-wide."""

    size: str
    gap: float
    alignment: str
    headings: list[str]
    wide: bool


def layout(columns: list[tuple[str, Kind, list[str]]]) -> Layout:
    """A layout that fits `TEXT_WIDTH_PT` by estimate (with a `SLACK` for its error): each
    heading wrapped to its column's entries (at least its longest word), then the largest type
    of `SIZES` and the widest gap of `GAPS_PT` that fit; where even the smallest do not, the
    longest text columns of several words become paragraph columns (no narrower than their
    longest word) that share what is left. Wider than `COLUMN_WIDTH_PT` is page-wide."""
    budget = TEXT_WIDTH_PT * SLACK
    widths, words, lines = [], [], []
    for heading, _, entries in columns:
        longest = max((visible_length(e) for e in entries), default=1)
        word = max((visible_length(w) for w in heading.split(" ")), default=1)
        wrapped = _wrapped(heading, max(longest, word, 4))
        widths.append(max([longest, *map(visible_length, wrapped)]))
        longest_word = max((visible_length(w) for e in entries for w in e.split(" ")), default=1)
        words.append(max(longest_word, word) + 1)
        lines.append(wrapped)

    def points(scale: float, gap: float, chars: Sequence[int]) -> float:
        return sum(chars) * CHAR_PT * scale + len(chars) * 2 * gap

    options = [(size, scale, gap) for size, scale in SIZES for gap in GAPS_PT]
    fitting = [o for o in options if points(o[1], o[2], widths) <= budget]
    size, scale, gap = fitting[0] if fitting else options[-1]
    shown = list(widths)
    paragraphs: dict[int, float] = {}
    if not fitting:  # the longest text columns wrap, each to no less than its longest word
        text = [k for k, c in enumerate(columns) if c[1] == "text" and words[k] < widths[k] * 0.6]
        for k in sorted(text, key=lambda k: -widths[k]):
            paragraphs[k] = 0.0
            shown[k] = words[k]
            if points(scale, gap, shown) <= budget:
                break
        fixed = points(scale, gap, [w for k, w in enumerate(shown) if k not in paragraphs])
        spare = max(budget - fixed - len(paragraphs) * 2 * gap, 0.0)
        wanted = {k: widths[k] for k in paragraphs}
        for k in paragraphs:  # the space left, shared in proportion to what each would take
            share = spare * wanted[k] / sum(wanted.values())
            least = words[k] * CHAR_PT * scale * WORD_SLACK
            paragraphs[k] = max(share, least) / TEXT_WIDTH_PT
    alignment = "".join(
        rf"p{{{paragraphs[k]:.3f}\linewidth}}" if k in paragraphs
        else ("l" if kind == "text" else "r")
        for k, (_, kind, _) in enumerate(columns)
    )  # fmt: skip
    headings = [
        heading if k in paragraphs or len(lines[k]) == 1  # a paragraph column wraps its own
        else _stacked(lines[k], "l" if kind == "text" else "r")
        for k, (heading, kind, _) in enumerate(columns)
    ]  # fmt: skip
    used = points(scale, gap, shown) if not paragraphs else budget
    return Layout(size, gap, alignment, headings, used > COLUMN_WIDTH_PT)


def _stacked(lines: Sequence[str], align: str) -> str:
    """Heading lines one above the other, in a cell (plain LaTeX: no package)."""
    return rf"\begin{{tabular}}[b]{{@{{}}{align}@{{}}}}" + r" \\ ".join(lines) + r"\end{tabular}"


def latex_table(
    frame: pd.DataFrame, name: str, *, title: str | None = None, source: str | None = None
) -> str:
    r"""`frame` as a booktabs ``table``: ``\caption`` `title` (default from `name`), ``\label``.

    A named index (Table I's parameter names) becomes the first column. `source` names the data
    the table came from, in the first line as a comment. The table is laid out to fit the page
    (`layout`); one wider than a column of two is a page-wide ``table*``.
    """
    if not isinstance(frame.index, pd.RangeIndex) or frame.index.name is not None:
        frame = frame.reset_index()
    columns = _columns(frame)
    set_as = layout(columns)
    rows = zip(*(entries for _, _, entries in columns), strict=True) if columns else iter(())
    body = [" & ".join(row) + r" \\" for row in rows]
    environment = "table*" if set_as.wide else "table"
    lines = [
        f"% source: {' '.join((source or 'not recorded').split())}",
        r"% needs \usepackage{booktabs}",
        rf"\begin{{{environment}}}",
        r"\centering",
        *([set_as.size] if set_as.size else []),
        *([rf"\setlength{{\tabcolsep}}{{{set_as.gap:g}pt}}"] if set_as.gap != TABCOLSEP_PT else []),
        rf"\caption{{{escape(title) if title is not None else caption(name)}}}",
        rf"\label{{{label(name)}}}",
        rf"\begin{{tabular}}{{{set_as.alignment}}}",
        r"\toprule",
        " & ".join(set_as.headings) + r" \\",
        r"\midrule",
        *body,
        r"\bottomrule",
        r"\end{tabular}",
        rf"\end{{{environment}}}",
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
