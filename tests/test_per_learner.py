"""The per-learner study: a method × learner sweep keeps both in its labels, a claim restricted
to one learner (`where`) decides on that learner's runs alone, and the effect per learner is the
hand-computed restricted-mean difference with its CI."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from test_analysis import runs_table

from rsrl.execution.registry import RegistryError, read_registry
from rsrl.paper import STUDY
from rsrl.publish import figures
from rsrl.statistics import claims, comparisons, summaries

LEARNER_CLAIMS = {c.id: c for c in STUDY.registry()["learners"].claims}


def configs(**columns: list) -> pd.DataFrame:
    """Configuration rows of one map: the columns given, the other parameters at a default."""
    n = len(next(iter(columns.values())))
    frame = pd.DataFrame({"alpha": [0.6] * n, "ep_rule": [40] * n, "learner": ["q-learning"] * n})
    return frame.assign(**columns)


def test_swept_parameters_keep_what_varies_within_a_method():
    both = configs(
        method=["rsrl", "rsrl", "qlearning", "qlearning"],
        learner=["q-learning", "sarsa", "q-learning", "sarsa"],
        ep_rule=[40, 40, 0, 0],
    )
    assert summaries.swept_parameters(both) == ["method", "learner"]
    baseline = configs(method=["rsrl", "qlearning"], ep_rule=[40, 0])
    assert summaries.swept_parameters(baseline) == ["method"]
    trials = configs(method=["rsrl", "rsrl", "qlearning"], ep_rule=[20, 40, 0])
    assert summaries.swept_parameters(trials) == ["method", "ep_rule"]
    assert summaries.swept_parameters(configs(method=["rsrl"] * 2, alpha=[0.4, 0.6])) == ["alpha"]


def learner_runs(times: dict[tuple[str, str], list[float]], map_name: str = "map_a"):
    """A `learners` run table: per (method, learner), one run per time (NaN: censored)."""
    return pd.concat(
        runs_table(
            f"learners/{map_name}/method={method},learner={learner}",
            episodes,
            experiment="learners",
            map_name=map_name,
            method=method,
            learner=learner,
            ep_rule=40 if method == "rsrl" else 0,
        )
        for (method, learner), episodes in times.items()
    )


def test_figure_labels_name_the_method_and_the_learner():
    runs = learner_runs(
        {(m, learner): [5.0] for m in ("rsrl", "qlearning") for learner in ("sarsa", "double-q")}
    )
    assert list(figures.labels(runs).values()) == [
        "RSRL, SARSA", "RSRL, Double Q-learning",
        "Q-learning, SARSA", "Q-learning, Double Q-learning",
    ]  # fmt: skip


def test_a_claim_where_one_learner_is_decided_on_that_learners_runs_alone():
    runs = learner_runs(
        {
            ("rsrl", "q-learning"): [5, 6, 7, 5, 6, 7] * 2,
            ("qlearning", "q-learning"): [50, 60, 70, 55, 65, 75] * 2,
            ("rsrl", "sarsa"): [50, 60, 70, 55, 65, 75] * 2,
            ("qlearning", "sarsa"): [5, 6, 7, 5, 6, 7] * 2,
        }
    )
    table = claims.claims_table(runs, [LEARNER_CLAIMS["L1"], LEARNER_CLAIMS["L2"]], n_boot=100)
    learning = table[(table["endpoint"] == "near-optimal") & (table["count"] == claims.COUNTS[0])]
    by_claim = learning.set_index("claim")
    assert (by_claim.loc["L1", "wins"], by_claim.loc["L1", "losses"]) == (12, 0)
    assert (by_claim.loc["L2", "wins"], by_claim.loc["L2", "losses"]) == (0, 12)
    assert by_claim.loc["L1", "p_supports"] == pytest.approx(0.5**12)
    assert by_claim.loc["L1", "verdict"] == "reproduced"
    assert by_claim.loc["L2", "verdict"] == "contradicted"
    # the whole experiment has two arms per method: without `where` it cannot be paired
    unrestricted = claims.TrendClaim("L", "learners", "method", compare=("rsrl", "qlearning"))
    with pytest.raises(ValueError, match="distinct method"):
        claims.claims_table(runs, [unrestricted], n_boot=100)
    assert claims.claims_table(runs, [LEARNER_CLAIMS["L4"]], n_boot=100).empty


def test_a_table_without_the_learner_column_is_all_q_learning():
    runs = pd.concat(
        runs_table(f"learners/map_a/method={method}", episodes, experiment="learners",
                   method=method, ep_rule=40 if method == "rsrl" else 0)
        for method, episodes in (("rsrl", [5, 6, 7]), ("qlearning", [50, 60, 70]))
    ).drop(columns="learner", errors="ignore")  # fmt: skip
    assert "learner" not in runs
    table = claims.claims_table(runs, [LEARNER_CLAIMS["L1"], LEARNER_CLAIMS["L2"]], n_boot=50)
    assert set(table["claim"]) == {"L1"} and set(table["wins"]) <= {3}


USER_FILE = """
[[experiment]]
name = "mine"
[[experiment.panels]]
map = "map_a"
vary = { method = ["rsrl", "qlearning"], learner = ["sarsa", "double-q"] }

[[claim]]
id = "M1"
experiment = "mine"
parameter = "method"
compare = ["rsrl", "qlearning"]
"""


def test_where_is_read_from_the_registry():
    text = USER_FILE + 'where = { learner = "sarsa" }\n'
    (claim,) = read_registry(text, "my.toml", base_dir=None)["mine"].claims
    assert claim.where == (("learner", "sarsa"),)


@pytest.mark.parametrize(
    ("where", "message"),
    [
        ('{ learner = "tabular" }', r"my.toml: claim 'M1': where.learner = 'tabular' is unknown"),
        ('{ method = "rsrl" }', "where.method is not allowed; allowed: a parameter other than me"),
        ('{ colour = "red" }', "where.colour is not allowed"),
        ("{ alpha = 2.0 }", "where.alpha = 2 is out of range"),
        ('"sarsa"', "where must be a table of parameters"),
        ("{}", "where must be a table of parameters"),
        ('{ learner = "q-learning" }', "where.learner = 'q-learning' matches no configuration"),
    ],
)
def test_bad_where_is_refused_naming_the_field(where: str, message: str):
    with pytest.raises(RegistryError, match=message):
        read_registry(USER_FILE + f"where = {where}\n", "my.toml", base_dir=None)


def test_paired_effects_on_one_map_and_on_a_group_of_maps():
    # pairs (5, 50), (6, 60), (7, 70): nothing censored, horizon 70, differences −45, −54, −63
    one = learner_runs({("rsrl", "sarsa"): [5, 6, 7], ("qlearning", "sarsa"): [50, 60, 70]})
    effects = comparisons.paired_effects(
        one, "method", "rsrl", "qlearning", by="learner", n_boot=200
    )
    assert len(effects) == 2 * 2  # two endpoints × two counts
    row = effects[(effects["endpoint"] == "near-optimal") & (effects["count"] == claims.COUNTS[0])]
    row = row.iloc[0]
    assert (row["learner"], row["group"], row["maps"]) == ("sarsa", "map_a", 1)
    assert row["estimate"] == pytest.approx(-54.0)
    assert -63.0 <= row["ci_low"] < -54.0 < row["ci_high"] <= -45.0
    trials = effects[
        (effects["endpoint"] == "near-optimal") & (effects["count"] == claims.COUNTS[1])
    ]
    assert trials.iloc[0]["estimate"] == pytest.approx(46.0 - 60.0)  # RSRL's 40 trials counted
    other = learner_runs(
        {("rsrl", "sarsa"): [10, 10, 10], ("qlearning", "sarsa"): [20, 20, 20]}, "map_b"
    )
    family = comparisons.paired_effects(
        pd.concat([one, other]), "method", "rsrl", "qlearning", by="learner",
        group_of={"map_a": "fam", "map_b": "fam"}.get, n_boot=200,
    )  # fmt: skip
    row = family[(family["endpoint"] == "near-optimal") & (family["count"] == claims.COUNTS[0])]
    row = row.iloc[0]
    assert (row["group"], row["maps"]) == ("fam", 2)
    assert row["estimate"] == pytest.approx((-54.0 - 10.0) / 2)
    assert -54.0 - 1e-9 <= row["ci_low"] < row["ci_high"] <= -10.0 + 1e-9


def test_the_effect_figure_has_a_panel_per_endpoint_and_count_and_a_point_per_learner():
    runs = learner_runs(
        {
            ("rsrl", "double-q"): [8, 9, 10],
            ("qlearning", "double-q"): [9, np.nan, 11],
            ("rsrl", "sarsa"): [5, 6, 7],
            ("qlearning", "sarsa"): [50, 60, 70],
            ("rsrl", "expected-sarsa"): [np.nan] * 3,
            ("qlearning", "expected-sarsa"): [np.nan] * 3,
        }
    )
    effects = comparisons.paired_effects(
        runs, "method", "rsrl", "qlearning", by="learner", n_boot=50
    )
    assert list(dict.fromkeys(effects["learner"])) == ["sarsa", "expected-sarsa", "double-q"]
    never = effects[effects["learner"] == "expected-sarsa"]
    assert never["estimate"].isna().all() and set(never["maps"]) == {0}  # not estimable
    fig = figures.effect_figure(effects, "learner", "RSRL − without rules")
    assert len(fig.axes) == 4
    _, names = fig.axes[1].get_legend_handles_labels()
    assert names == ["SARSA", "Expected SARSA", "Double Q-learning"]
    assert fig.axes[0].get_xticklabels()[0].get_text() == "map_a"
    assert "(episodes)" in fig.axes[0].get_ylabel()
    assert (
        "not estimable" in fig.get_supxlabel() and "Expected SARSA on map_a" in fig.get_supxlabel()
    )


def test_a_tally_sentence_counts_verdicts_per_map_and_per_group():
    rows = pd.DataFrame(
        {
            "map": ["map_a", "map_a", "m1", "m1", "m2", "m2"],
            "verdict": ["reproduced", "reproduced", "reproduced", "inconclusive",
                        "contradicted", "inconclusive"],
        }
    )  # fmt: skip
    sentence = figures.tally_sentence("SARSA", rows, {"m1": "fam", "m2": "fam"}.get)
    assert sentence == (
        "SARSA: on map_a reproduced in 2 of 2 tests; on fam (2 maps) reproduced in 1, "
        "contradicted in 1, inconclusive in 2 of 4 tests."
    )
