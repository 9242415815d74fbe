"""The index draws the verdicts: a matrix of claim rows on named maps, a strip per claim and map
family, the tolerance sensitivity in the same layout, each row linked to its evidence; checked
on hand-written claim tables, so every cell's expected content is known."""

from __future__ import annotations

import re
from html.parser import HTMLParser
from pathlib import Path

import pandas as pd
import pytest

from rsrl.execution.registry import Experiment
from rsrl.publish import pages
from rsrl.publish.study import Report, Study
from rsrl.statistics.claims import TrendClaim

COUNTS = ("learning episodes", "episodes incl. shallow trials", "steps incl. shallow trials")


def claim_row(experiment: str, claim: str, map_name: str, endpoint: str, count: str,
              verdict: str) -> dict:  # fmt: skip
    return {
        "experiment": experiment, "claim": claim, "map": map_name, "endpoint": endpoint,
        "count": count, "verdict": verdict, "test": "sign test", "statistic": 1.0,
        "p_supports": 0.01, "p_opposes": 0.9, "p_supports_holm": 0.02, "p_opposes_holm": 1.0,
        "wins": 9, "losses": 1, "undecidable": 0,
        "effect": f"restricted mean difference up to 40 episodes: -3 ({claim}, {map_name})",
        "criterion": "earlier in more pairs", "evidence": "9 wins, 1 loss of 10 pairs",
    }  # fmt: skip


FAMILY = {"m1": "fam", "m2": "fam", "m3": "fam"}


@pytest.fixture
def drawn_from(tmp_path: Path) -> tuple[Path, Path, Study, dict[str, Experiment]]:
    """What an index of two experiments is drawn from: K1 on two named maps (K1 on map_b only
    near-optimal), K1 "all converge" on one, and F1 on a family of three maps; a page holding
    the anchor of the first experiment's evidence and one without. (reports, tables, study,
    registry)"""
    rows = [
        claim_row("exp1", "K1", "map_a", endpoint, count, verdict)
        for endpoint, verdicts in (
            ("near-optimal", ("reproduced", "contradicted", "inconclusive")),
            ("settling", ("reproduced", "reproduced", "reproduced")),
        )
        for count, verdict in zip(COUNTS, verdicts, strict=True)
    ]
    rows += [claim_row("exp1", "K1", "map_b", "near-optimal", c, "contradicted") for c in COUNTS]
    rows.append(
        claim_row("exp1", "K1 (all converge)", "map_a", "near-optimal", "runs", "inconclusive")
    )
    for map_name, verdict in zip(FAMILY, ("contradicted", "reproduced", "reproduced"), strict=True):
        rows.append(claim_row("fams", "F1", map_name, "settling", COUNTS[0], verdict))
    tables = tmp_path / "reports" / "tables"
    tables.mkdir(parents=True)
    pd.DataFrame(rows).to_csv(tables / "claims.csv", index=False)
    named = [r for r in rows if r["map"] not in FAMILY]
    sensitivity = pd.DataFrame(named)[["experiment", "claim", "map", "endpoint", "count"]]
    sensitivity["tolerance 1"] = "inconclusive"
    sensitivity["tolerance 1.1"] = [r["verdict"] for r in named]
    sensitivity.to_csv(tables / "claims_sensitivity.csv", index=False)
    reports = tables.parent
    (reports / "page1.html").write_text(
        '<html><head><meta name="rsrl-title" content="Page one"></head><body>'
        '<h2>Claims</h2><a id="evidence-exp1"></a></body></html>'
    )
    (reports / "page2.html").write_text(
        '<html><head><meta name="rsrl-title" content="Page two"></head><body></body></html>'
    )
    texts = {"K1": "a larger α converges faster", "F1": "one beats the other on every map"}
    registry = {
        "exp1": Experiment("exp1", "The first experiment", (), "x.toml", claims=(
            TrendClaim("K1", "exp1", "alpha", text=texts["K1"], all_converge=0.95),)),
        "fams": Experiment("fams", "On a family", (), "x.toml", claims=(
            TrendClaim("F1", "fams", "method", text=texts["F1"]),)),
    }  # fmt: skip
    study = Study(
        name="test", title="A <study>", introduction="What is checked.", registries=(),
        pages={n: Report(n, n, tmp_path / f"{n}.ipynb", ()) for n in ("page1", "page2")},
    )  # fmt: skip
    return reports, tables, study, registry


@pytest.fixture
def index(drawn_from) -> str:
    reports, tables, study, registry = drawn_from
    path = pages.write_index(reports, tables, study, [], FAMILY, registry).path
    assert (tables / pages.FAMILY_SHARES).is_file()
    return path.read_text()


def test_the_index_is_rewritten_when_what_it_is_drawn_from_changes_and_only_then(drawn_from):
    reports, tables, study, registry = drawn_from

    def write(**changes) -> bool:
        """Whether writing the index wrote it (else it was fresh)."""
        arguments = {"data_files": [], "families": FAMILY, "registry": registry, **changes}
        return not pages.write_index(reports, tables, study, **arguments).fresh

    assert write()
    assert not write()
    assert write(force=True)
    (tables / pages.FAMILY_SHARES).unlink()
    assert write() and (tables / pages.FAMILY_SHARES).is_file()
    claims_csv = tables / "claims.csv"
    claims_csv.write_text(claims_csv.read_text().replace("contradicted", "inconclusive", 1))
    assert write()
    assert not write()
    page = reports / "page2.html"
    page.write_text(page.read_text().replace("<body>", "<body><a id='evidence-fams'></a>"))
    assert write()
    assert "page2.html#evidence-fams" in (reports / "index.html").read_text()
    assert write(families={**FAMILY, "m3": "other"})
    data = reports.parent / "fig.parquet"
    pd.DataFrame({"episode": [1, 2]}).to_parquet(data)
    assert write(data_files=[data])
    assert not write(data_files=[data])
    pd.DataFrame({"episode": [1, 3]}).to_parquet(data)
    assert write(data_files=[data])


class Rows(HTMLParser):
    """The rows of every table: a list of (tag, attributes, text) cells per row."""

    def __init__(self) -> None:
        super().__init__()
        self.tables: list[list[list[tuple[str, dict, str]]]] = []
        self.cell: list | None = None

    def handle_starttag(self, tag, attrs):
        if tag == "table":
            self.tables.append([])
        elif tag == "tr":
            self.tables[-1].append([])
        elif tag in ("td", "th"):
            self.cell = [tag, dict(attrs), ""]
        elif tag == "span" and self.cell is not None and self.cell[0] == "td":
            self.cell[2] += f"[{dict(attrs).get('class', '')}]"

    def handle_data(self, data):
        if self.cell is not None:
            self.cell[2] += data

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self.cell is not None:
            self.tables[-1][-1].append(tuple(self.cell))
            self.cell = None


def tables_of(page: str) -> list:
    parser = Rows()
    parser.feed(page)
    return parser.tables


def test_the_matrix_has_a_row_per_claim_and_map_and_a_cell_per_endpoint_and_count(index):
    matrix = tables_of(index)[0]
    headers = [text for _, _, text in matrix[1]]
    assert headers == [*COUNTS, "runs that reach it", *COUNTS]
    assert [text for _, _, text in matrix[0]] == ["claim · map", "near-optimal", "settling"]
    body = {row[0][2]: row[1:] for row in matrix[2:] if len(row) > 1}
    assert list(body) == [
        "K1 · map_aa larger α converges faster",
        "K1 · map_ba larger α converges faster",
        "K1 (all converge) · map_aevery alpha converges in more than 95% of runs",
    ]
    k1a = [(a.get("class"), text) for _, a, text in body["K1 · map_aa larger α converges faster"]]
    assert k1a == [
        ("reproduced", "reproduced"), ("contradicted", "contradicted"),
        ("inconclusive", "inconclusive"), ("none", ""),
        ("reproduced", "reproduced"), ("reproduced", "reproduced"), ("reproduced", "reproduced"),
    ]  # fmt: skip
    k1b = body["K1 · map_ba larger α converges faster"]
    assert [a["class"] for _, a, _ in k1b] == ["contradicted"] * 3 + ["none"] * 4
    assert "up to 40 episodes: -3 (K1, map_b)" in k1b[0][1]["title"]  # the effect on hover
    assert "9 wins, 1 loss of 10 pairs" in k1b[0][1]["title"]
    groups = [row[0][2] for row in matrix if len(row) == 1]
    assert groups == ["The first experiment"]


def test_each_row_links_to_the_page_section_of_its_evidence(index):
    links = re.findall(r"<a href='([^']+)'>(K[12][^<]*)</a>", index)
    assert {target for target, _ in links} == {"page1.html#evidence-exp1"}
    assert len(links) == 3 + 3  # the matrix and the sensitivity matrix, three rows each
    assert "<a href='page2.html'>Page two</a>" in index
    assert "<title>A &lt;study&gt;</title>" in index


def test_a_family_claim_is_a_strip_of_its_maps_sorted_by_verdict(index):
    strips = tables_of(index)[1]
    assert [text for _, _, text in strips[1]] == ["learning episodes"]
    (row,) = [r for r in strips if r[0][2].startswith("F1")]
    assert row[0][2] == "F1 · fam (3 maps)one beats the other on every map"
    assert row[1][2] == "[reproduced][reproduced][contradicted][n reproduced]2 · [n contradicted]1"
    titles = re.findall(r"<span class='(\w+)' title='(m\d): ", index)
    assert titles == [("reproduced", "m2"), ("reproduced", "m3"), ("contradicted", "m1")]


def test_the_sensitivity_matrix_shows_a_mark_per_tolerance(index):
    sensitivity = tables_of(index)[3]  # after the matrix, the strips and the share table
    body = {row[0][2]: row[1:] for row in sensitivity[2:] if len(row) > 1}
    k1b = body["K1 · map_ba larger α converges faster"]
    assert [text for _, _, text in k1b] == ["[inconclusive][contradicted]"] * 3 + [""] * 4
    assert "a mark per tolerance (1, 1.1)" in index
