"""Tests of rsrl.publish.style through saved files: embedded TrueType, the requested width, same
bytes."""

from __future__ import annotations

import re
from pathlib import Path

import matplotlib as mpl
import matplotlib.pyplot as plt
import pytest

from rsrl.publish import plots, style


@pytest.fixture(autouse=True)
def agg_backend():
    plt.switch_backend("Agg")
    yield
    plt.close("all")


def journal_figure(width: str = "column") -> plt.Figure:
    """A small figure with text in every role (title, labels, ticks, legend, Greek)."""
    with style.journal_style():
        fig, ax = plt.subplots(figsize=style.figure_size(width), layout="constrained")
        ax.plot([1, 2, 3], [3.0, 1.0, 2.0], label="α = 0.6")
        ax.set(title="(a) map_a", xlabel="learning episode", ylabel="return")
        ax.legend()
    return fig


def pdf_fonts(pdf: bytes) -> set[str]:
    """The font subtypes named in a PDF's (uncompressed) font dictionaries."""
    return {
        m.decode() for m in re.findall(rb"/Subtype\s*/(Type3|Type0|TrueType|CIDFontType\d)", pdf)
    }


def media_box(pdf: bytes) -> list[float]:
    found = re.findall(rb"/MediaBox\s*\[\s*([-\d.\s]+)\]", pdf)
    assert len(found) == 1
    return [float(v) for v in found[0].split()]


def test_figure_size_by_name_or_inches_and_bad_input():
    assert style.figure_size("column") == (3.5, 2.625)
    assert style.figure_size("page", aspect=0.5) == (7.2, 3.6)
    assert style.figure_size(5, aspect=1) == (5.0, 5.0)
    with pytest.raises(
        ValueError, match=r"figure width 'poster' is unknown; allowed: column, page"
    ):
        style.figure_size("poster")
    with pytest.raises(ValueError, match="must both be > 0"):
        style.figure_size(0)


def test_journal_style_sets_fonts_sizes_and_palette_only_inside():
    before = mpl.rcParams["pdf.fonttype"]
    with style.journal_style():
        assert mpl.rcParams["pdf.fonttype"] == 42
        assert mpl.rcParams["svg.fonttype"] == "none"
        assert 8 <= mpl.rcParams["font.size"] <= 9
        assert mpl.rcParams["axes.titlesize"] == 9
        first = mpl.rcParams["axes.prop_cycle"].by_key()["color"][0]
        assert first == "#0173b2"  # the colour-blind palette's blue
    assert mpl.rcParams["pdf.fonttype"] == before


@pytest.mark.parametrize(("width", "points"), [("column", 252.0), ("page", 518.4)])
def test_saved_pdf_embeds_truetype_at_the_requested_width(tmp_path: Path, width, points):
    _png, svg, pdf = plots.save_figure(journal_figure(width), tmp_path, "fig", width=width)
    data = pdf.read_bytes()
    assert "Type3" not in pdf_fonts(data)
    assert pdf_fonts(data) & {"TrueType", "CIDFontType2"}
    assert b"/FontFile2" in data  # the TrueType program itself is embedded
    assert media_box(data)[2] == pytest.approx(points, abs=0.01)
    text = svg.read_text()
    assert "<text" in text and "α = 0.6" in text  # text stays text
    assert f'width="{points:g}pt"' in text


def test_save_figure_with_a_width_resizes_keeping_the_aspect(tmp_path: Path):
    fig = plt.figure(figsize=(12.0, 4.5))
    fig.add_subplot().plot([0, 1])
    pdf = plots.save_figure(fig, tmp_path, "wide", width="page")[2]
    assert media_box(pdf.read_bytes())[2:] == pytest.approx([518.4, 194.4], abs=0.01)


def test_saved_files_name_their_source_and_repeat_byte_for_byte(tmp_path: Path):
    source = "fig5.parquet (sha256 0123abcd)"
    first = plots.save_figure(
        journal_figure(), tmp_path / "1", "fig", width="column", source=source
    )
    second = plots.save_figure(
        journal_figure(), tmp_path / "2", "fig", width="column", source=source
    )
    for a, b in zip(first, second, strict=True):
        assert a.read_bytes() == b.read_bytes()
    png, svg, pdf = first
    assert b"fig5.parquet \\(sha256 0123abcd\\)" in pdf.read_bytes()
    assert f"<dc:source>{source}</dc:source>" in svg.read_text()
    assert source.encode() in png.read_bytes()
    assert b"CreationDate" not in pdf.read_bytes()
