"""Pages read as the export reads: tables with headers in words and symbols, whole episodes,
fractions to three decimals, a CI as [low, high], censored times in words, long tables folded;
and one sentence per claim and map, with the number that says it."""

from __future__ import annotations

import numpy as np
import pandas as pd

from rsrl.publish import figures, reading


def convergence_rows() -> pd.DataFrame:
    """Two configurations as `summaries.convergence_table` gives them: one converged, one
    censored (inf median and CI) whose settling CI is open above."""
    return pd.DataFrame(
        {
            "experiment": "fig5",
            "config_id": ["a", "b"],
            "map": "map_b",
            "method": ["qlearning", "rsrl"],
            "parameter": "alpha, ep_rule",
            "value": ["0.1, 40", "0.12, 150"],
            "runs": [100, 100],
            "converged_fraction": [0.57, 0.04],
            "median_convergence_episode": [587.5, np.inf],
            "ci_low": [582.5, np.inf],
            "ci_high": [np.inf, np.inf],
            "final_return": [950.2021, 952.4719],
            "settled_fraction": [0.61, 1.0],
            "median_settling_episode": [585.5, 278.0],
            "settling_ci_low": [581.25, 275.5],
            "settling_ci_high": [590.0, 283.0],
            "mean_total_steps": [169518.32, 106153.09],
            "p_supports_holm": [0.0000004, 0.0316],
        }
    )


def test_headers_in_words_numbers_for_reading_and_cis_as_intervals():
    table = reading.table_view(convergence_rows())
    assert table.headers == (
        "map", "method", "parameter", "value", "runs",
        "near-optimal: share of runs that reach it", "near-optimal: median learning episode",
        "95 % CI", "return, last learning episodes (mean)",
        "settling: share of runs that reach it", "settling: median learning episode", "95 % CI",
        "steps per run incl. shallow trials (mean)", "p, claim (Holm)",
    )  # fmt: skip
    first, second = table.rows
    assert first == (
        "map_b", "Q-learning", "α, Ep_rule", "0.1, 40", "100", "0.570",
        "588",  # whole episodes, numpy's half to even
        "[582, ∞)",  # the CI's open end
        "950.2", "0.610", "586", "[581, 590]", "169,518.3", "< 0.001",
    )  # fmt: skip
    assert second[1] == "RSRL" and second[6:8] == ("not converged", "not converged")
    assert second[10:12] == ("278", "[276, 283]") and second[13] == "0.032"


def test_verdicts_are_coloured_and_a_long_table_folds_after_its_first_rows():
    rows = pd.DataFrame({"claim": [f"K{i}" for i in range(20)], "verdict": "reproduced"})
    rows.loc[3, "verdict"] = "contradicted"
    page = reading.table_view(rows, shown=5)._repr_html_()
    head, folded = page.split("<details>")
    assert head.count("<tr>") == 1 + 5 and folded.count("<tr>") == 1 + 20
    assert "<summary>all 20 rows</summary>" in folded
    assert "style='background:#d55e00;color:white'>contradicted</td>" in head
    folded = reading.table_view(rows, shown=0, summary="every row")._repr_html_()
    assert folded.count("<table>") == 1 and "<details><summary>every row</summary><table>" in folded
    short = reading.table_view(rows.head(7), shown=5)._repr_html_()  # 7 ≤ 1.5 × 5: whole
    assert "<details>" not in short and short.count("<tr>") == 8


def test_pivoted_verdicts_join_their_column_levels_and_text_is_escaped():
    pivot = pd.DataFrame(
        [["C5", "map_b", "contradicted"]],
        columns=pd.MultiIndex.from_tuples(
            [("claim", ""), ("map", ""), ("near-optimal", "learning episodes")]
        ),
    )
    table = reading.table_view(pivot, drop=())
    assert table.headers == ("claim", "map", "near-optimal · learning episodes")
    odd = reading.table_view(pd.DataFrame({"note": ["<b>&</b>"]}))._repr_html_()
    assert "&lt;b&gt;&amp;&lt;/b&gt;" in odd and "<b>&</b>" not in odd


def claim_row(claim, map_name, endpoint, count, verdict, wins=None, losses=None, open_=None,
              effect="", evidence="") -> dict:  # fmt: skip
    return {"claim": claim, "map": map_name, "endpoint": endpoint, "count": count,
            "verdict": verdict, "wins": wins, "losses": losses, "undecidable": open_,
            "effect": effect, "evidence": evidence}  # fmt: skip


def test_one_sentence_per_claim_and_map_with_the_number_that_says_it():
    episodes, steps = "learning episodes", "steps incl. shallow trials"
    rows = pd.DataFrame([
        claim_row("C5", "map_b", "near-optimal", episodes, "contradicted", 4, 56, 40),
        claim_row("C5", "map_b", "settling", episodes, "reproduced", 100, 0, 0),
        claim_row("C5", "map_b", "near-optimal", steps, "inconclusive", 4, 0, 96),
        claim_row("C5", "map_b", "settling", steps, "reproduced", 100, 0, 0),
        claim_row("C5", "map_a", "near-optimal", episodes, "reproduced", 100, 0, 0),
        claim_row("C5", "map_a", "settling", episodes, "reproduced", 100, 0, 0),
        claim_row("C2", "map_a", "near-optimal", episodes, "reproduced",
                  evidence="median by value (inf: half or more censored): 0.4: 11.5, 0.7: 1"),
        claim_row("C3", "map_a", "mean-return", "per run", "reproduced",
                  effect="100 informative seeds"),
    ])  # fmt: skip
    texts = {"C5": "RSRL converges faster than Q-learning"}
    notes = {("C5", "map_b"): "RSRL ends 6 steps over L*", ("C5", "map_a"): "never said"}
    noted = figures.claim_sentences(rows, texts, notes=notes)
    assert noted[0].endswith("inconclusive under near-optimal; RSRL ends 6 steps over L*.")
    assert "never said" not in noted[1]  # its endpoints agree
    assert figures.claim_sentences(rows, texts) == [
        "**C5 · map_b** (RSRL converges faster than Q-learning), in learning episodes: "
        "contradicted under near-optimal (lost 56 of 100 pairs); reproduced under settling "
        "(won 100 of 100 pairs); in steps incl. shallow trials, inconclusive under near-optimal.",
        "**C5 · map_a** (RSRL converges faster than Q-learning), in learning episodes: "
        "reproduced under near-optimal and settling (won 100 of 100 pairs).",
        "**C2 · map_a** (C2), in learning episodes: reproduced under near-optimal (median "
        "learning episodes by value: 0.4: 11.5, 0.7: 1).",
        "**C3 · map_a** (C3): reproduced on mean-return (100 informative seeds).",
    ]


def test_a_family_claim_is_one_sentence_per_family_counting_its_maps():
    rows = pd.DataFrame([
        claim_row("F1", name, endpoint, "learning episodes", verdict, 1, 0, 0)
        for name, verdict in (("m1", "reproduced"), ("m2", "reproduced"), ("m3", "contradicted"))
        for endpoint in ("near-optimal", "settling")
    ])  # fmt: skip
    families = dict.fromkeys(("m1", "m2", "m3"), "fam")
    assert figures.claim_sentences(rows, {"F1": "faster"}, families) == [
        "**F1 · fam** (faster), in learning episodes: reproduced on 2, contradicted on 1 of 3 "
        "maps under near-optimal; reproduced on 2, contradicted on 1 of 3 maps under settling."
    ]
