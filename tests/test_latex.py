"""Tests of rsrl.publish.tables and rsrl.publish.latex: rounding by meaning, booktabs read back,
TeX."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from rsrl.publish import latex, tables

TEX_ENGINES = ("pdflatex", "lualatex", "tectonic")


def convergence_frame() -> pd.DataFrame:
    """Two rows shaped like a convergence table, one converged and one censored."""
    return pd.DataFrame(
        {
            "experiment": ["fig2", "fig2"],
            "config_id": ["fig2/map_a/alpha=0.4", "fig2/map_b/alpha=0.125"],
            "map": ["map_a", "map_b"],
            "parameter": ["alpha", "ep_rule"],
            "value": [0.4, 0.125],
            "runs": [100, 100],
            "converged_fraction": [0.95, 0.123456],
            "median_convergence_episode": [57.5, np.inf],
            "ci_low": [50.2, 100.0],
            "ci_high": [60.0, np.inf],
            "final_return": [962.5554000000001, -12.34],
        }
    )


def rows_of(tex: str) -> tuple[list[str], list[list[str]]]:
    r"""The heading and the body rows of a booktabs table, split on ``&``."""
    lines = tex.splitlines()
    top, mid, bottom = (lines.index(rule) for rule in (r"\toprule", r"\midrule", r"\bottomrule"))
    assert top < mid < bottom
    assert mid == top + 2

    def split(line: str) -> list[str]:
        assert line.endswith(r" \\")
        return [part.strip() for part in re.split(r"(?<!\\)&", line[: -len(r" \\")])]

    return split(lines[top + 1]), [split(line) for line in lines[mid + 1 : bottom]]


def test_kinds_follow_column_names_and_bounds_follow_their_estimate():
    kinds = tables.column_kinds(convergence_frame())
    assert kinds == {
        "experiment": "text", "config_id": "text", "map": "text", "parameter": "text",
        "value": "parameter", "runs": "count", "converged_fraction": "fraction",
        "median_convergence_episode": "count", "ci_low": "count", "ci_high": "count",
        "final_return": "return",
    }  # fmt: skip
    other = pd.DataFrame({"mean_return": [1.0], "CI low": [0.5], "CI high": [1.5], "x": [2.0]})
    assert list(tables.column_kinds(other).values()) == ["return"] * 3 + ["real"]
    means = pd.DataFrame({"mean steps, last 50": [47.64], "mean_rule_steps": [1.0], "steps": [3]})
    assert list(tables.column_kinds(means).values()) == ["mean_count"] * 2 + ["count"]
    assert tables.round_for_reading(means).iloc[0].tolist() == [47.6, 1.0, 3]
    tests = pd.DataFrame(
        {
            "p_supports_holm": [2e-9],
            "p (Holm)": [0.5],
            "wins": [3],
            "route_excess": [6.0],
            "x": [1.0],
        }
    )
    kinds = ["fraction", "fraction", "count", "count", "real"]
    assert list(tables.column_kinds(tests).values()) == kinds
    assert [latex.cell(v, "fraction") for v in (2e-9, 0.0, 0.0456)] == [
        "$<0.001$",
        "0.000",
        "0.046",
    ]
    flags = pd.DataFrame({"converged": [True], "steps": ["many"]})
    assert set(tables.column_kinds(flags).values()) == {"text"}


def test_round_for_reading_rounds_by_kind_and_keeps_infinity():
    rounded = tables.round_for_reading(convergence_frame())
    assert rounded["final_return"].tolist() == [962.6, -12.3]
    assert rounded["converged_fraction"].tolist() == [0.95, 0.123]
    assert rounded["value"].tolist() == [0.4, 0.125]  # parameters are never rounded
    assert rounded["median_convergence_episode"].tolist() == [58.0, np.inf]
    assert rounded["runs"].dtype == np.int64
    assert rounded["ci_low"].dtype == np.int64
    assert rounded["ci_low"].tolist() == [50, 100]
    assert tables.round_value(-0.04, "return") == 0.0
    assert str(tables.round_value(-0.04, "return")) == "0.0"


def test_csv_has_a_source_line_and_reads_back_rounded(tmp_path: Path):
    path = tables.write_csv(convergence_frame(), tmp_path / "c.csv", "fig2.parquet (ab12)")
    text = path.read_text()
    assert text.splitlines()[0] == "# source: fig2.parquet (ab12)"
    assert "962.5554" not in text
    assert text.splitlines()[1].startswith('"experiment","config_id",')
    assert text.splitlines()[2].endswith(",100,0.95,58.0,50,60.0,962.6")
    back = pd.read_csv(path, comment="#")
    assert back["median_convergence_episode"].tolist() == [58.0, np.inf]
    assert back.shape == convergence_frame().shape
    plain = tables.write_csv(convergence_frame(), tmp_path / "p.csv")
    assert plain.read_text().startswith('"experiment",')


def test_latex_table_is_booktabs_with_rounded_cells_and_one_ci_column():
    tex = latex.latex_table(convergence_frame(), "convergence_fig2", source="fig2.parquet (x)")
    lines = tex.splitlines()
    assert lines[0] == "% source: fig2.parquet (x)"
    assert r"\caption{Convergence fig2}" in lines
    assert r"\label{tab:convergence-fig2}" in lines
    assert r"\begin{tabular}{llllrrrrrr}" in lines
    heading, body = rows_of(tex)
    assert len(heading) == 10  # eleven columns, the CI's two bounds in one
    assert heading[3:7] == ["parameter", "value", "runs", r"converged\_fraction"]
    assert heading[8] == r"95\,\% CI"
    assert body == [
        ["fig2", r"fig2/map\_a/alpha=0.4", r"map\_a", r"$\alpha$", "0.4", "100", "0.950", "58",
         "[50, 60]", "962.6"],
        ["fig2", r"fig2/map\_b/alpha=0.125", r"map\_b", r"$Ep_{\textrm{rule}}$", "0.125", "100",
         "0.123", "not converged", r"[100, $\infty$]", "$-12.3$"],
    ]  # fmt: skip


def test_named_index_becomes_the_first_column_with_symbols():
    table = pd.DataFrame(
        {"map_a": ["0.6", "40", "-1"], "map_b": ["0.12", "150", "-1"]},
        index=pd.Index(["α", "Ep_rule", "R_learning-step"], name="parameter"),
    )
    heading, body = rows_of(latex.latex_table(table, "table1", title="Table I"))
    assert heading == ["parameter", r"map\_a", r"map\_b"]
    assert body == [
        [r"$\alpha$", "0.6", "0.12"],
        [r"$Ep_{\textrm{rule}}$", "40", "150"],
        [r"$R_{\textrm{learning-step}}$", "$-1$", "$-1$"],
    ]


def test_escape_special_and_non_ascii_characters():
    assert latex.escape(r"50% & $5 #1 a_b {c} ~ ^ \ <>") == (
        r"50\% \& \$5 \#1 a\_b \{c\} \textasciitilde{} \textasciicircum{} \textbackslash{} "
        r"\textless{}\textgreater{}"
    )
    assert (
        latex.escape("⌈1.1·L*⌉ − ε ≥ 0")
        == r"$\lceil$1.1$\cdot$L*$\rceil$ $-$ $\varepsilon$ $\geq$ 0"
    )
    assert latex.header("r_rule_step") == r"$R_{\textrm{rule-step}}$"
    assert latex.header("mean_rule_steps") == r"mean\_rule\_steps"
    assert latex.header("α") == r"$\alpha$"
    assert latex.label("Claims (C2–C5)") == "tab:claims-c2-c5"


def test_missing_values_and_long_text_columns():
    long = " ".join(["evidence"] * 30)
    frame = pd.DataFrame(
        {"claim": ["C2", "C3"], "evidence": [long, None], "estimate": [np.nan, -np.inf],
         "pairs": pd.array([pd.NA, 7], dtype="Int64")}
    )  # fmt: skip
    tex = latex.latex_table(frame, "claims")
    assert re.search(r"\\begin\{tabular\}\{lp\{0\.\d+\\linewidth\}rr\}", tex), tex
    _, body = rows_of(tex)
    assert body == [["C2", long, "--", "--"], ["C3", "--", r"$-\infty$", "7"]]


def test_write_latex_table_writes_one_whole_file(tmp_path: Path):
    path = latex.write_latex_table(convergence_frame(), tmp_path, "convergence_fig2")
    assert path == tmp_path / "convergence_fig2.tex"
    assert path.read_text() == latex.latex_table(convergence_frame(), "convergence_fig2")
    assert [p.name for p in tmp_path.iterdir()] == ["convergence_fig2.tex"]


def _engine() -> str | None:
    return next((e for e in TEX_ENGINES if shutil.which(e)), None)


@pytest.mark.skipif(_engine() is None, reason="no TeX engine (pdflatex, lualatex, tectonic)")
def test_tables_compile_standalone(tmp_path: Path):
    frame = convergence_frame()
    claims = pd.DataFrame(
        {"claim": ["C4"], "criterion": ["⌈1.1·L*⌉ steps; 95% CI of ε − γ ≥ 0 & more_than {x}"]}
    )
    typeset = [latex.latex_table(frame, "convergence"), latex.latex_table(claims, "claims")]
    (tmp_path / "tables.tex").write_text(latex.standalone_document(typeset))
    engine = _engine()
    command = [engine, "tables.tex"] if engine == "tectonic" else [
        engine, "-interaction=nonstopmode", "-halt-on-error", "tables.tex"
    ]  # fmt: skip
    result = subprocess.run(command, cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stdout[-2000:]
    assert (tmp_path / "tables.pdf").stat().st_size > 1000
