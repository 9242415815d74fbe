"""Many-map summaries and fair counts, on run tables small enough to check by hand."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from test_analysis import runs_table

from rsrl.statistics import comparisons
from rsrl.statistics.endpoints import COUNTS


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


def test_improvement_probability_counts_every_pair():
    runs = pd.concat(
        [
            two_methods("m1", [1, 2, 3, np.nan], [2, 2, 1, np.nan]),  # win, tie, loss, undecidable
            two_methods("m2", [1, 1], [5, 5]),  # two wins
        ]
    )
    result = comparisons.improvement_probability(runs, "method", "rsrl", "qlearning", n_boot=200)
    # the undecidable pair counts ½ instead of being left out
    assert result["estimate"] == pytest.approx((1 + 0.5 + 0 + 0.5 + 1 + 1) / 6)
    assert (result["maps"], result["pairs"]) == (2, 6)
    assert result["undecidable"] == pytest.approx(1 / 6)
    assert result["ci_low"] < result["estimate"] < result["ci_high"]


def test_improvement_probability_does_not_depend_on_which_pairs_the_horizon_leaves():
    # RSRL censored at 91 learning episodes, Q-learning observed at 95 of its 105: undecidable
    # in learning episodes; with the 40 shallow trials counted RSRL's censoring moves to 131
    # and Q-learning wins. Left out, the undecidable pairs made the two counts read 0.5 and 0
    rsrl = runs_table("r", [np.nan, np.nan, 10, 10], map_name="m", experiment="f")
    q = runs_table("q", [95, 95, 20, 5], map_name="m", experiment="f", method="qlearning",
                   ep_rule=0, learn_episodes=105)  # fmt: skip
    runs = pd.concat([rsrl, q])
    learning = comparisons.improvement_probability(runs, "method", "rsrl", "qlearning", n_boot=50)
    trials = comparisons.improvement_probability(
        runs, "method", "rsrl", "qlearning", count=COUNTS[1], n_boot=50
    )
    assert learning["estimate"] == pytest.approx((0.5 + 0.5 + 1 + 0) / 4)
    assert learning["undecidable"] == pytest.approx(0.5)
    assert trials["estimate"] == pytest.approx((0 + 0 + 0 + 0) / 4)  # 50 > 20 and 50 > 5 too


def test_improvement_probability_of_one_map_has_an_interval_from_its_runs():
    runs = two_methods("m1", [1, 1, 1, 9, 9, 1, 1, 1], [5] * 8)
    result = comparisons.improvement_probability(runs, "method", "rsrl", "qlearning", n_boot=400)
    assert result["maps"] == 1 and result["estimate"] == pytest.approx(6 / 8)
    assert result["ci_low"] < 0.75 < result["ci_high"]  # resampling the map's pairs


def test_improvement_probability_refuses_mismatched_seeds():
    runs = two_methods("m1", [1, 2, 3], [2, 2, 2])
    runs.loc[(runs["method"] == "qlearning") & (runs["seed"] == 2), "seed"] = 7
    with pytest.raises(ValueError, match="map m1: method = rsrl and qlearning ran different seeds"):
        comparisons.improvement_probability(runs, "method", "rsrl", "qlearning", n_boot=10)


def test_family_improvements_are_improvement_probabilities_within_each_family():
    runs = pd.concat(
        [
            two_methods("m1", [1, 2, 3, 4], [2, 2, 1, 9]),
            two_methods("m2", [1, 1, 1, 1], [5, 5, 5, 5]),
            two_methods("m3", [7, 7, 7, 7], [3, 3, 3, 3]),
        ]
    )
    families = {"m3": "hard", "m1": "easy", "m2": "easy", "elsewhere": "absent"}
    table = comparisons.family_improvements(
        runs, [("method", "rsrl", "qlearning")], families, n_boot=60, seed=2
    )
    assert list(dict.fromkeys(table["family"])) == ["hard", "easy", "absent"]  # first seen
    for row in table.itertuples(index=False):
        chosen = runs[runs["map"].map(families) == row.family]
        expected = comparisons.improvement_probability(
            chosen, "method", "rsrl", "qlearning", endpoint=row.endpoint, count=row.count,
            n_boot=60, seed=2,
        )  # fmt: skip
        found = {k: getattr(row, k) for k in expected}
        assert found == pytest.approx(expected, nan_ok=True)
    assert row.comparison == "rsrl vs qlearning"
    assert set(table["count"]) == set(COUNTS[1:])
    absent = table[table["family"] == "absent"]
    assert (absent["maps"] == 0).all() and absent["estimate"].isna().all()
    assert len(table) == 3 * 2 * len(COUNTS[1:])  # families x endpoints x counts


def test_per_map_differences_are_restricted_mean_differences():
    runs = pd.concat(
        [two_methods("m1", [2, 4], [6, 8]), two_methods("m2", [np.nan] * 2, [np.nan] * 2)]
    )
    table = comparisons.per_map_differences(runs, "method", "rsrl", "qlearning")
    first = table.iloc[0]
    assert first.difference == pytest.approx(3 - 7)
    assert first.horizon == 8
    # no run of either arm converges before the horizon (91): nothing to estimate
    assert np.isnan(table.iloc[1].difference) and table.iloc[1].horizon == 91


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


def test_route_quality_and_its_sentence():
    runs = pd.concat(
        [
            two_methods("m1", [1, 1, 1, 1], [2, 2, 2, 2]).assign(
                route_excess=[0, 0, 6, 6, 0, 0, 0, 0]
            ),
            two_methods("m2", [1, 1, 1, 1], [2, 2, 2, 2]).assign(
                route_excess=[0, 2, 2, 2, 0, 0, 0, 2]
            ),
        ]
    )
    quality = comparisons.route_quality(runs, "method", ["rsrl", "qlearning"])
    assert list(quality.optimal_route_fraction) == [3 / 8, 7 / 8]
    assert list(quality.maps_under_half) == [1, 0]  # m1: 2 of 4 is not under half; m2: 1 of 4
    assert comparisons.route_sentence(quality, "method") == (
        "RSRL ends on a shortest route in 38% of runs against 88% for Q-learning "
        "(under half its runs on 1 of 2 maps)"
    )


def test_plain_summary_adds_the_routes_when_the_endpoints_disagree():
    rows = pd.DataFrame(
        {
            "claim": "C5",
            "map": ["map_b", "map_b", "map_a", "map_a"],
            "endpoint": ["near-optimal", "settling"] * 2,
            "count": COUNTS[0],
            "verdict": ["contradicted", "reproduced", "inconclusive", "reproduced"],
        }
    )
    routes = {("C5", "map_b"): "RSRL ends on a shortest route in 0% of runs"}
    first, second = comparisons.plain_summary(rows, {"C5": "RSRL is faster"}, routes)
    assert first.endswith("; RSRL ends on a shortest route in 0% of runs.")
    assert "shortest route" not in second


def test_family_summary_states_both_endpoints_and_the_split_of_maps():
    rows = pd.DataFrame(
        {
            "claim": "F1",
            "map": ["fam", "fam", "b1", "b2", "b1", "b2"],
            "endpoint": ["near-optimal", "settling"] + ["near-optimal"] * 2 + ["settling"] * 2,
            "count": COUNTS[0],
            "verdict": [
                "contradicted",
                "reproduced",
                "contradicted",
                "inconclusive",
                "reproduced",
                "reproduced",
            ],
            "effect": [
                "probability of improvement 0.3",
                "probability of improvement 0.9",
                "",
                "",
                "",
                "",
            ],
        }
    )
    group_of = {"b1": "fam", "b2": "fam"}.get
    routes = {("F1", "fam"): "RSRL ends on a shortest route in 45% of runs"}
    (sentence,) = comparisons.family_summary(rows, group_of, {"F1": "faster"}, routes)
    assert sentence == (
        "**F1** (faster) on fam, learning episodes: near-optimal: **contradicted** (probability "
        "of improvement 0.3; maps: 0 reproduced / 1 contradicted / 1 inconclusive); settling: "
        "**reproduced** (probability of improvement 0.9; maps: 2 reproduced / 0 contradicted / "
        "0 inconclusive); RSRL ends on a shortest route in 45% of runs."
    )
