"""Many-map summaries and fair counts, on run tables small enough to check by hand."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from test_analysis import runs_table

from rsrl.statistics import comparisons
from rsrl.statistics.claims import COUNTS


def two_methods(map_name: str, rsrl: list[float], qlearning: list[float]) -> pd.DataFrame:
    return pd.concat(
        [
            runs_table(f"{map_name}/r", rsrl, map_name=map_name, experiment="f"),
            runs_table(
                f"{map_name}/q",
                qlearning,
                map_name=map_name,
                experiment="f",
                method="qlearning",
                ep_rule=0,
            ),
        ]
    )


def test_improvement_probability_counts_wins_ties_and_leaves_out_undecidable_pairs():
    runs = pd.concat(
        [
            two_methods("m1", [1, 2, 3, np.nan], [2, 2, 1, np.nan]),  # win, tie, loss, undecidable
            two_methods("m2", [1, 1], [5, 5]),  # two wins
        ]
    )
    result = comparisons.improvement_probability(runs, "method", "rsrl", "qlearning", n_boot=200)
    assert result["estimate"] == pytest.approx((1 + 0.5 + 0 + 1 + 1) / 5)
    assert (result["maps"], result["pairs"]) == (2, 5)
    assert result["undecidable"] == pytest.approx(1 / 6)
    assert result["ci_low"] <= result["estimate"] <= result["ci_high"]
    # resampling whole maps: the interval spans the two maps' own shares, 1.5/3 and 1
    assert result["ci_low"] == pytest.approx(0.5) and result["ci_high"] == pytest.approx(1.0)


def test_per_map_differences_are_restricted_mean_differences():
    runs = two_methods("m1", [2, 4], [6, 8])
    (row,) = comparisons.per_map_differences(runs, "method", "rsrl", "qlearning").itertuples()
    assert row.difference == pytest.approx(3 - 7)
    assert row.horizon == 8


def test_verdict_shares_by_family():
    rows = pd.DataFrame(
        {
            "claim": "F1",
            "map": ["b1", "b2", "p1", "p2"],
            "endpoint": "settling",
            "count": COUNTS[0],
            "verdict": ["reproduced", "reproduced", "contradicted", "inconclusive"],
        }
    )
    shares = comparisons.verdict_shares(rows, lambda name: name[0], {"F1": "faster"})
    by_group = shares.set_index("group")
    assert by_group.loc["b", "share reproduced"] == 1.0
    assert by_group.loc["p", "share contradicted"] == 0.5
    assert list(shares["text"]) == ["faster", "faster"] and list(shares["maps"]) == [2, 2]


def test_fair_counts_put_the_three_counts_side_by_side():
    table = comparisons.fair_counts(two_methods("m", [10, 20, np.nan], [30, 30, 30]))
    rsrl = table[table["method"] == "rsrl"].iloc[0]
    assert rsrl[f"near-optimal, {COUNTS[0]}"] == 20
    assert rsrl[f"near-optimal, {COUNTS[1]}"] == 60  # 40 shallow trials first
    assert rsrl[f"settling, {COUNTS[2]}"] == 2000  # 20 × 100 steps
    assert table[table["method"] == "qlearning"].iloc[0][f"near-optimal, {COUNTS[1]}"] == 30


def test_plain_summary_names_where_each_verdict_holds():
    rows = pd.DataFrame(
        {
            "claim": "C5",
            "map": "map_b",
            "endpoint": ["near-optimal", "settling"],
            "count": COUNTS[0],
            "verdict": ["contradicted", "reproduced"],
        }
    )
    (sentence,) = comparisons.plain_summary(rows, {"C5": "RSRL is faster"})
    assert sentence.startswith("**C5** (RSRL is faster) on map_b: **reproduced** (settling")
    assert "**contradicted** (near-optimal, learning episodes)" in sentence
