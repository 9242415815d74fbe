"""The journal figure style: matplotlib settings every figure is drawn and saved with.

Fonts are embedded as TrueType (Type 42) in PDF and PostScript, which venues accept where they
reject Type 3, and kept as text in SVG; sizes are legible at print size (8 pt, titles 9 pt) on
figures one journal column (3.5 in) or a full page width (7.2 in) wide; colours come from the
colour-blind palette; output carries no date and SVG ids use a fixed salt, so the same figure
gives the same bytes every time.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator, Mapping

import matplotlib as mpl
from cycler import cycler
from matplotlib.colors import to_rgb

PALETTE = "colorblind"
"""Seaborn's palette of that name: distinguishable with the common colour-vision deficiencies."""
PALETTE_COLOURS = (
    "#0173b2", "#de8f05", "#029e73", "#d55e00", "#cc78bc",
    "#ca9161", "#fbafe4", "#949494", "#ece133", "#56b4e9",
)  # fmt: skip
"""`PALETTE`'s ten colours, as seaborn defines them (``seaborn.color_palette("colorblind")``,
which the tests hold them to). Written out here because importing seaborn imports scipy.stats:
about 0.9 s of every page's kernel, for a list of colours."""
WIDTHS: Mapping[str, float] = {"column": 3.5, "page": 7.2}
"""Figure widths in inches: one journal column, the full text width."""
MAX_PANELS: Mapping[str, int] = {"screen": 8, "column": 4, "page": 4}
"""The most maps a figure draws a panel of, by where it is read: a page on screen, a journal
column or page; an experiment on more maps shows the first (on screen) or none (in a journal),
and its tables show every map."""
DEFAULT_ASPECT = 0.75
"""Height over width of a figure unless told otherwise."""
SVG_HASH_SALT = "rsrl"
"""Fixed salt for the ids in SVG output, so that files do not change between runs."""
SAVE_METADATA: Mapping[str, Mapping[str, None]] = {
    "png": {},
    "svg": {"Date": None},
    "pdf": {"CreationDate": None},
}
"""Metadata removed per format, so that saved files carry no date."""

SAVE_RC: Mapping[str, object] = {
    "pdf.fonttype": 42,
    "ps.fonttype": 42,
    "svg.fonttype": "none",
    "svg.hashsalt": SVG_HASH_SALT,
}
"""What matters when a figure is written: embedded TrueType, text as text, fixed SVG ids."""


def colours(n: int) -> list[tuple[float, float, float]]:
    """`n` colours of `PALETTE` as RGB, repeating it past its ten (as seaborn's
    ``color_palette(PALETTE, n)`` gives them)."""
    return [to_rgb(PALETTE_COLOURS[k % len(PALETTE_COLOURS)]) for k in range(n)]


def journal_rc() -> dict[str, object]:
    """The whole style as matplotlib rc parameters (`SAVE_RC` plus fonts, lines, colours)."""
    return {
        **SAVE_RC,
        "font.family": "sans-serif",
        "font.sans-serif": ["DejaVu Sans"],  # ships with matplotlib: the same glyphs everywhere
        "font.size": 8,
        "axes.titlesize": 9,
        "axes.labelsize": 8,
        "xtick.labelsize": 8,
        "ytick.labelsize": 8,
        "legend.fontsize": 8,
        "legend.title_fontsize": 8,
        "axes.linewidth": 0.6,
        "lines.linewidth": 1.0,
        "lines.markersize": 4,
        "xtick.major.width": 0.6,
        "ytick.major.width": 0.6,
        "axes.prop_cycle": cycler(color=list(PALETTE_COLOURS)),
        "figure.figsize": figure_size("column"),
        "figure.dpi": 100,
        "savefig.dpi": 300,
    }


def figure_size(
    width: str | float = "column", aspect: float = DEFAULT_ASPECT
) -> tuple[float, float]:
    """(width, height) in inches of a figure `width` wide (``"column"``, ``"page"`` or inches)."""
    if isinstance(width, str):
        if width not in WIDTHS:
            raise ValueError(f"figure width {width!r} is unknown; allowed: {', '.join(WIDTHS)}")
        width = WIDTHS[width]
    if not width > 0 or not aspect > 0:
        raise ValueError(f"figure width {width} and aspect {aspect} must both be > 0")
    return float(width), float(width) * float(aspect)


@contextlib.contextmanager
def journal_style() -> Iterator[None]:
    """Draw and save the figures made inside this block in the journal style."""
    with mpl.rc_context(journal_rc()):
        yield
