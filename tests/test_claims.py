"""Claims declared as data, decided by censoring-aware paired tests on hand-made run tables:
each kind, each verdict, the counts and endpoints, the correction, and the registry's checks."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy import stats as scipy_stats
from test_analysis import NOISE, episodes_by, fig5, runs_table, sweep

from rsrl.execution.registry import RegistryError, read_registry
from rsrl.paper import STUDY
from rsrl.statistics import claims

PAPER_CLAIMS = [c for e in STUDY.registry().values() for c in e.claims]


def decide(claim_id: str, runs: pd.DataFrame, **options) -> pd.DataFrame:
    """The paper's claim `claim_id` (every declaration whose id starts so) decided on `runs`."""
    chosen = [spec for spec in PAPER_CLAIMS if spec.id.split()[0] == claim_id]
    return claims.claims_table(runs, chosen, n_boot=200, **options)


def only(table: pd.DataFrame, **where) -> pd.Series:
    rows = table
    for column, value in where.items():
        rows = rows[rows[column] == value]
    assert len(rows) == 1, rows
    return rows.iloc[0]


def test_survival_times_in_each_count():
    runs = runs_table("a", [5, np.nan], ep_rule=40, learn_episodes=100)
    times, censored = claims.survival_times(runs, "near-optimal", claims.COUNTS[0])
    assert list(times) == [5, 91] and list(censored) == [False, True]  # 100 − 10 + 1
    times, _ = claims.survival_times(runs, "near-optimal", claims.COUNTS[1])
    assert list(times) == [45, 131]
    times, censored = claims.survival_times(runs, "settling", claims.COUNTS[2])
    assert list(times) == [500, 50_000] and list(censored) == [False, True]


def test_a_trend_along_three_values_is_reproduced_contradicted_or_inconclusive():
    alphas = [0.4, 0.5, 0.6]
    faster = decide("C2", sweep("alpha", alphas, episodes_by([20, 15, 10]), experiment="fig2"))
    row = only(faster, claim="C2", endpoint="near-optimal", count=claims.COUNTS[0])
    assert row.test.startswith("Page's trend test")
    assert row.p_supports == pytest.approx(
        scipy_stats.page_trend_test(
            np.tile([3.0, 2.0, 1.0], (6, 1)), ranked=True, predicted_ranks=[3, 2, 1]
        ).pvalue
    )
    assert row.verdict == "reproduced" and row.p_supports_holm >= row.p_supports
    slower = decide("C2", sweep("alpha", alphas, episodes_by([10, 15, 20]), experiment="fig2"))
    assert set(slower[slower.claim == "C2"].verdict) == {"contradicted"}
    flat = decide("C2", sweep("alpha", alphas, episodes_by([10, 10, 10]), experiment="fig2"))
    assert set(flat[flat.claim == "C2"].verdict) == {"inconclusive"}
    assert set(flat.endpoint) == {"near-optimal", "settling"}
    assert set(flat[flat.claim == "C2"]["count"]) == set(claims.COUNTS)


def test_endpoints_can_disagree():
    near = [[np.nan] * 6, [np.nan] * 6, [np.nan] * 6]  # never near-optimal
    runs = sweep("alpha", [0.4, 0.5, 0.6], near, experiment="fig2")
    settle = episodes_by([30, 20, 10])
    runs["settling_episode"] = np.concatenate(settle).astype(float)
    runs["settled"] = True
    runs["steps_to_settling"] = runs["settling_episode"] * 100
    table = decide("C2", runs)
    trend = table[table.claim == "C2"]
    assert set(trend[trend.endpoint == "near-optimal"].verdict) == {"inconclusive"}
    assert set(trend[trend.endpoint == "settling"].verdict) == {"reproduced"}
    converge = only(table, claim="C2 (all converge)", endpoint="near-optimal")
    assert converge.verdict == "contradicted" and converge.statistic == 0.0


def test_all_converge_uses_exact_binomial_tests():
    episodes = [[5.0] * 30, [6.0] * 30, [7.0] * 29 + [np.nan]]
    runs = sweep("alpha", [0.4, 0.5, 0.6], episodes, experiment="fig2")
    row = only(decide("C2", runs), claim="C2 (all converge)", endpoint="near-optimal")
    assert row.p_supports == pytest.approx(scipy_stats.binomtest(29, 30, 0.95, "greater").pvalue)
    assert row.statistic == pytest.approx(29 / 30)


def test_a_categorical_comparison_counts_wins_losses_and_undecidable_pairs():
    faster = fig5([5, 6, 7, 5, 6, np.nan], [50, 60, np.nan, 55, 65, np.nan])
    table = decide("C5", faster)
    row = only(table, endpoint="near-optimal", count=claims.COUNTS[0])
    # pair 2: RSRL at 7 before Q-learning's censoring at 91 (a win); pair 5: both censored
    assert (row.wins, row.losses, row.undecidable) == (5, 0, 1)
    assert row.p_supports == pytest.approx(0.5**5)
    assert row.test.startswith("sign test")
    slower = decide("C5", fig5([50, 60, 70, 55, 65, 70], [5, 6, 7, 5, 6, 7]))
    assert (only(slower, endpoint="settling", count=claims.COUNTS[0]).losses) == 6
    neither = decide("C5", fig5([np.nan] * 4, [np.nan] * 4))
    assert set(neither.verdict) == {"inconclusive"}
    assert set(neither.undecidable) == {4}


def test_the_count_with_shallow_trials_can_reverse_a_comparison():
    # RSRL 10 learning episodes after 40 shallow trials; Q-learning 30 episodes without any
    rsrl = runs_table("r", [10.0] * 8, experiment="fig5", ep_rule=40)
    q = runs_table("q", [30.0] * 8, experiment="fig5", method="qlearning", ep_rule=0)
    table = decide("C5", pd.concat([rsrl, q]))
    learning = only(table, endpoint="near-optimal", count=claims.COUNTS[0])
    total = only(table, endpoint="near-optimal", count=claims.COUNTS[1])
    assert (learning.wins, total.losses) == (8, 8)
    assert (learning.verdict, total.verdict) == ("reproduced", "contradicted")


def test_a_value_claim_on_the_mean_return_and_on_the_route():
    epsilons = [0.01, 0.1, 0.2]

    def table(levels, excess):
        return pd.concat(
            runs_table(
                f"e={e}",
                [10] * 6,
                experiment="fig3",
                epsilon=e,
                mean_return=[level - n for n in NOISE],
                route_excess=[x + n for n in NOISE],
            )
            for e, level, x in zip(epsilons, levels, excess, strict=True)
        )

    decided = decide("C3", table([950, 900, 850], [0, 2, 6]))
    assert list(decided.endpoint) == ["mean-return", "route-excess"]
    assert list(decided.claim) == ["C3", "C3 route"]
    assert set(decided.verdict) == {"reproduced"}
    opposite = decide("C3", table([850, 900, 950], [6, 2, 0]))
    assert set(opposite.verdict) == {"contradicted"}


def test_holm_correction_spans_the_rows_of_each_experiment():
    runs = pd.concat(
        [
            sweep("alpha", [0.4, 0.5, 0.6], episodes_by([20, 15, 10]), experiment="fig2"),
            fig5([5, 6, 7, 5, 6, 7], [50, 60, 70, 55, 65, 70]),
        ]
    )
    table = claims.claims_table(runs, PAPER_CLAIMS, n_boot=100)
    assert set(table.claim) == {"C2", "C2 (all converge)", "C5"}
    for claim_ids in (("C2", "C2 (all converge)"), ("C5",)):  # fig2's rows, fig5's rows
        rows = table[table.claim.isin(claim_ids)]
        raw = np.concatenate([rows.p_supports, rows.p_opposes])
        holm = np.concatenate([rows.p_supports_holm, rows.p_opposes_holm])
        smallest = np.argmin(raw)
        assert holm[smallest] == pytest.approx(min(1.0, raw[smallest] * len(raw)))
        assert (holm >= raw - 1e-15).all()


def ep_grid(easy_medians, hard_medians, grid=(10, 50, 100)) -> pd.DataFrame:
    """A common Ep_rule grid on two maps; times in learning episodes."""
    return pd.concat(
        runs_table(
            f"{name}/{value}",
            [m + n for n in NOISE] * 3,
            experiment="grid",
            map_name=name,
            ep_rule=value,
            learn_episodes=600,
        )
        for name, medians in (("map_a", easy_medians), ("map_b", hard_medians))
        for value, m in zip(grid, medians, strict=True)
    )


def test_needs_more_compares_the_cost_optimal_values_of_two_maps():
    claim = claims.NeedsMoreClaim("C4", "grid", "ep_rule", "map_a", "map_b")
    # with the shallow trials counted: map_a cheapest at 10 (10 + 5), map_b at 100 (100 + 20)
    table = claims.claims_table(ep_grid([5, 5, 5], [300, 200, 20]), [claim], n_boot=200)
    row = only(table, endpoint="near-optimal", count=claims.COUNTS[1])
    assert row["map"] == "map_a vs map_b"
    assert "map_a 10, map_b 100" in row.effect
    assert row.statistic == 1.0 and row.verdict == "reproduced"
    reversed_ = claims.claims_table(ep_grid([300, 200, 20], [5, 5, 5]), [claim], n_boot=200)
    assert set(reversed_.verdict) == {"contradicted"}
    with pytest.raises(ValueError, match="common ep_rule grid"):
        uneven = ep_grid([5, 5, 5], [5, 5, 5])
        uneven.loc[uneven["map"] == "map_b", "ep_rule"] *= 2
        claims.claims_table(uneven, [claim])


def test_a_claim_of_another_experiment_gives_no_row():
    assert decide("C2", fig5([5, 6, 7], [50, 60, 70])).empty


def test_sensitivity_has_a_column_per_tolerance():
    from test_analysis import run_frame

    episodes = pd.concat(
        run_frame([12] * 20, config_id=f"fig2/map_a/alpha={a}", alpha=a, seed=s)
        for a in (0.4, 0.5, 0.6)
        for s in range(3)
    )
    table = claims.claims_sensitivity(episodes, PAPER_CLAIMS, n_boot=50)
    assert list(table.columns[:5]) == ["experiment", "claim", "map", "endpoint", "count"]
    assert [c for c in table.columns if c.startswith("tolerance")] == [
        "tolerance 1", "tolerance 1.1", "tolerance 1.2", "tolerance 1.5",
    ]  # fmt: skip


USER_FILE = """
[[experiment]]
name = "mine"
panels = [{ map = "map_a", vary = { gamma = [0.8, 0.9] } }]
"""


@pytest.mark.parametrize(
    ("claim", "message"),
    [
        ('id = "G"\nexperiment = "mine"\nparameter = "gamma"\nkind = "odd"', "kind = 'odd'"),
        ('id = "G"\nexperiment = "mine"\nparameter = "gamma"\nmetric = "speed"', "metric = 'sp"),
        ('id = "G"\nexperiment = "mine"\nparameter = "gamma"\ncolour = 1', "unknown key 'colo"),
        ('id = "G"\nexperiment = "other"\nparameter = "gamma"', "names experiment 'other'"),
        ('id = "G"\nexperiment = "mine"\nparameter = "alpha"', "does not vary"),
        ('id = "G"\nexperiment = "mine"\nparameter = "gamma"\ndirection = "up"', "direction"),
        ('id = "G"\nexperiment = "mine"\nparameter = "gamma"\nall_converge = 1', "all_converge"),
        ('experiment = "mine"\nparameter = "gamma"', "needs id"),
    ],
)
def test_bad_claim_declarations_are_refused_naming_the_field(claim: str, message: str):
    with pytest.raises(RegistryError, match=message):
        read_registry(USER_FILE + "\n[[claim]]\n" + claim + "\n", "my.toml", base_dir=None)


def test_a_user_claim_is_attached_to_its_experiment():
    text = USER_FILE + '\n[[claim]]\nid = "G1"\nexperiment = "mine"\nparameter = "gamma"\n'
    (claim,) = read_registry(text, "my.toml", base_dir=None)["mine"].claims
    assert claim == claims.TrendClaim(id="G1", experiment="mine", parameter="gamma")
