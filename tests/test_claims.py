"""Claims declared as data, decided by censoring-aware paired tests on hand-made run tables:
each kind, each verdict, the counts and endpoints, the correction, and the registry's checks."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy import stats as scipy_stats
from statsmodels.stats.multitest import multipletests
from test_analysis import NOISE, episodes_by, fig5, runs_table, sweep

from rsrl.execution.registry import RegistryError, read_registry
from rsrl.paper import STUDY
from rsrl.statistics import claims
from rsrl.statistics.endpoints import COUNTS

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


def test_a_trend_along_three_values_is_reproduced_contradicted_or_inconclusive():
    alphas = [0.4, 0.5, 0.6]
    faster = decide("C2", sweep("alpha", alphas, episodes_by([20, 15, 10]), experiment="fig2"))
    row = only(faster, claim="C2", endpoint="near-optimal", count=COUNTS[0])
    assert row.test.startswith("Page's trend test")
    assert row.p_supports == pytest.approx(
        scipy_stats.page_trend_test(
            np.tile([3.0, 2.0, 1.0], (6, 1)), ranked=True, predicted_ranks=[3, 2, 1]
        ).pvalue
    )
    assert row.verdict == "reproduced"
    assert row.order.startswith("no step opposes it")
    slower = decide("C2", sweep("alpha", alphas, episodes_by([10, 15, 20]), experiment="fig2"))
    assert set(slower[slower.claim == "C2"].verdict) == {"contradicted"}
    flat = decide("C2", sweep("alpha", alphas, episodes_by([10, 10, 10]), experiment="fig2"))
    assert set(flat[flat.claim == "C2"].verdict) == {"inconclusive"}
    assert set(flat.endpoint) == {"near-optimal", "settling"}
    assert set(flat[flat.claim == "C2"]["count"]) == set(COUNTS)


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
    row = only(table, endpoint="near-optimal", count=COUNTS[0])
    # pair 2: RSRL at 7 before Q-learning's censoring at 91 (a win); pair 5: both censored
    assert (row.wins, row.losses, row.undecidable) == (5, 0, 1)
    assert row.p_supports == pytest.approx(0.5**5)
    assert row.test.startswith("sign test")
    slower = decide("C5", fig5([50, 60, 70, 55, 65, 70], [5, 6, 7, 5, 6, 7]))
    assert (only(slower, endpoint="settling", count=COUNTS[0]).losses) == 6
    neither = decide("C5", fig5([np.nan] * 4, [np.nan] * 4))
    assert set(neither.verdict) == {"inconclusive"}
    assert set(neither.undecidable) == {4}


def test_the_count_with_shallow_trials_can_reverse_a_comparison():
    # RSRL 10 learning episodes after 40 shallow trials; Q-learning 30 episodes without any
    rsrl = runs_table("r", [10.0] * 8, experiment="fig5", ep_rule=40)
    q = runs_table("q", [30.0] * 8, experiment="fig5", method="qlearning", ep_rule=0)
    table = decide("C5", pd.concat([rsrl, q]))
    learning = only(table, endpoint="near-optimal", count=COUNTS[0])
    total = only(table, endpoint="near-optimal", count=COUNTS[1])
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
        expected = multipletests(raw, method="holm")[1]  # statsmodels, on this family alone
        np.testing.assert_allclose(holm, expected, rtol=1e-12)
    # one family over both experiments would correct more: the fig5 rows' values differ
    pooled = multipletests(np.concatenate([table.p_supports, table.p_opposes]), method="holm")[1]
    assert not np.allclose(pooled[: len(table)], table.p_supports_holm)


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
    row = only(table, endpoint="near-optimal", count=COUNTS[1])
    assert row["map"] == "map_a vs map_b"
    assert "map_a 10 (at the edge of the grid), map_b 100 (at the edge of the grid)" in row.effect
    assert row.statistic == 1.0 and row.verdict == "reproduced"
    # B = 200 replicates cannot show a p-value below 1/200
    assert (row.p_supports, row.bootstrap_replicates) == (1 / 200, 200)
    assert "p < 1/200 = 0.005" in claims.claims_markdown(table.iloc[[0]])
    middle = claims.claims_table(ep_grid([300, 5, 200], [300, 200, 20]), [claim], n_boot=200)
    assert (
        "map_a 50, map_b 100 (at the edge of the grid)"
        in only(middle, endpoint="near-optimal", count=COUNTS[1]).effect
    )
    reversed_ = claims.claims_table(ep_grid([300, 200, 20], [5, 5, 5]), [claim], n_boot=200)
    assert set(reversed_[reversed_["count"] == COUNTS[1]].verdict) == {"contradicted"}
    # in steps every run of a map costs the same whatever Ep_rule (the hand-made tables pay
    # 100 steps per learning episode and none for the trials): tied costs choose nothing
    steps = reversed_[reversed_["count"] == COUNTS[2]]
    assert set(steps.verdict) == {"inconclusive"}
    assert all("map_b undetermined (restricted means tied)" in e for e in steps.effect)
    with pytest.raises(ValueError, match="one common ep_rule grid"):
        uneven = ep_grid([5, 5, 5], [5, 5, 5])
        uneven.loc[uneven["map"] == "map_b", "ep_rule"] *= 2
        claims.claims_table(uneven, [claim])


def test_a_claim_of_another_experiment_gives_no_row():
    assert decide("C2", fig5([5, 6, 7], [50, 60, 70])).empty


def test_sensitivity_decides_each_tolerance_on_its_own_window_test():
    from test_analysis import run_frame

    # every episode takes 12 steps, L* = 10: within ⌈1.2·10⌉ but not ⌈1.1·10⌉; α = 0.6 converges
    # at once, α = 0.5 after 5 episodes, α = 0.4 after 10, so only the looser tolerances see C2
    def steps(delay: int, seed: int) -> list[int]:
        return [30] * (delay + seed % 2) + [12] * 20

    episodes = pd.concat(
        run_frame(steps(d, s), config_id=f"fig2/map_a/alpha={a}", alpha=a, seed=s)
        for a, d in ((0.4, 10), (0.5, 5), (0.6, 0))
        for s in range(6)
    )
    table = claims.claims_sensitivity(episodes, PAPER_CLAIMS, n_boot=50)
    assert list(table.columns[:5]) == ["experiment", "claim", "map", "endpoint", "count"]
    row = table[(table.claim == "C2") & (table.endpoint == "near-optimal")].iloc[0]
    verdicts = [row[f"tolerance {t}"] for t in ("1", "1.1", "1.2", "1.5")]
    assert verdicts == ["inconclusive", "inconclusive", "reproduced", "reproduced"]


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


# --- the effect's horizon (issue 15, item 1) -----------------------------------------------------


def test_the_effect_runs_to_the_larger_maximum_when_nothing_is_censored():
    # nothing censored: one arm takes 5–7 episodes, the other 50–400; the restricted means
    # must run to 400, where both curves are known, and then equal the plain means
    rsrl = [5, 6, 7, 5, 6, 7, 5, 6]
    qlearning = [50, 100, 150, 200, 250, 300, 350, 400]
    runs = pd.concat(
        [
            runs_table("r", rsrl, experiment="fig5", learn_episodes=600),
            runs_table("q", qlearning, experiment="fig5", method="qlearning", learn_episodes=600),
        ]
    )
    row = only(decide("C5", runs), endpoint="near-optimal", count=COUNTS[0])
    assert row.horizon == 400
    expected = np.mean(rsrl) - np.mean(qlearning)  # −219.125
    assert f"up to 400 episodes: {expected:.4g} [" in row.effect
    assert row.effect.startswith("restricted mean difference")


def test_the_effect_stops_at_the_earliest_censoring_time_of_either_arm():
    # Q-learning's last run is censored at 91 (100 episodes − 10 + 1); RSRL's runs end at 5–7
    row = only(
        decide("C5", fig5([5, 6, 7, 5], [50, 60, 70, np.nan])),
        endpoint="near-optimal",
        count=COUNTS[0],
    )
    assert row.horizon == 91
    # restricted means up to 91: RSRL 5.75, Q-learning (50 + 60 + 70 + 91) / 4 = 67.75
    assert "up to 91 episodes: -62 [" in row.effect


def test_an_effect_without_events_before_the_horizon_is_not_estimable():
    # every run of both arms censored: both restricted means would equal the horizon
    row = only(decide("C5", fig5([np.nan] * 4, [np.nan] * 4)), endpoint="settling", count=COUNTS[2])
    assert "not estimable" in row.effect and "0 [0, 0]" not in row.effect
    assert row.horizon == 50_000 - 1


# --- steps censored at their least possible cost (item 2) --------------------------------------


def test_a_run_censored_in_steps_is_censored_at_its_least_possible_cost():
    # 12 pairs: RSRL converges after 2 000 steps; Q-learning never converges, but its final
    # stretch of passing episodes means it could still have converged after 1 000 steps had it
    # gone on. In learning episodes RSRL (20) is before Q-learning's censoring (91): wins. In
    # steps the pairs cannot be ordered (censoring at the run's 50 000 total steps called them
    # wins, p = 1/4096, "reproduced")
    runs = fig5([20.0] * 12, [np.nan] * 12)
    q = runs["method"] == "qlearning"
    runs.loc[q, ["steps_to_convergence_bound", "steps_to_settling_bound"]] = 1_000.0
    table = decide("C5", runs)
    episodes = only(table, endpoint="near-optimal", count=COUNTS[0])
    steps = only(table, endpoint="near-optimal", count=COUNTS[2])
    assert (episodes.wins, episodes.verdict) == (12, "reproduced")
    assert (steps.wins, steps.undecidable, steps.p_supports) == (0, 12, 1.0)
    assert steps.verdict == "inconclusive"


# --- ties in the cost optimum (item 3) ---------------------------------------------------------


def test_a_map_whose_costs_are_all_tied_decides_nothing():
    claim = claims.NeedsMoreClaim("C4", "grid", "ep_rule", "map_a", "map_b")
    runs = ep_grid([5, 5, 5], [300, 200, 20])
    easy = runs["map"] == "map_a"
    # every map_a run censored: each Ep_rule costs exactly the horizon; the first grid value
    # used to win with share 1.00 and map_b's 100 made "map_b needs more" reproduced
    for column in ("convergence_episode", "steps_to_convergence", "settling_episode",
                   "steps_to_settling"):  # fmt: skip
        runs.loc[easy, column] = np.nan
    runs.loc[easy, ["converged", "settled"]] = False
    table = claims.claims_table(runs, [claim], n_boot=200)
    assert set(table.verdict) == {"inconclusive"}
    row = only(table, endpoint="near-optimal", count=COUNTS[1])
    assert "map_a undetermined (restricted means tied)" in row.effect
    assert "map_a: restricted means [" in row.evidence and "undetermined 1.00" in row.evidence
    assert (row.p_supports, row.p_opposes) == (1.0, 1.0)


def test_cost_optimum_table_shows_the_whole_bootstrap_distribution():
    claim = claims.NeedsMoreClaim("C4", "grid", "ep_rule", "map_a", "map_b")
    table = claims.cost_optimum_table(ep_grid([5, 5, 5], [300, 200, 20]), claim, n_boot=100)
    chosen = table[(table.endpoint == "near-optimal") & (table["count"] == COUNTS[1])]
    assert list(chosen.side) == ["map_a"] * 3 + ["map_b"] * 3
    assert list(chosen.value) == [10, 50, 100] * 2
    # map_a: 10 + 6, 50 + 6, 100 + 6 (NOISE averages 1; all runs converge): 10 is cheapest
    np.testing.assert_allclose(chosen.restricted_mean[:3], [16, 56, 106])
    assert list(chosen.cost_optimal) == [True, False, False, False, False, True]
    assert chosen.share.sum() == pytest.approx(2.0)


# --- a categorical claim needs its order (item 4) ----------------------------------------------


BASELINES = """
[[experiment]]
name = "mine"
panels = [{ map = "map_a", vary = { method = ["heuristic-init", "qlearning"] } }]
"""


def test_a_categorical_claim_without_compare_is_refused():
    text = BASELINES + '[[claim]]\nid = "H"\nexperiment = "mine"\nparameter = "method"\n'
    with pytest.raises(RegistryError, match=r"parameter = 'method' is categorical .* compare"):
        read_registry(text, "my.toml", base_dir=None)
    needs = 'kind = "needs-more"\neasier = "map_a"\nharder = "map_b"\n'
    with pytest.raises(RegistryError, match="categorical; allowed for a needs-more claim"):
        read_registry(text + needs, "my.toml", base_dir=None)


def test_a_categorical_claim_built_in_python_is_not_ordered_alphabetically():
    runs = pd.concat(
        [
            runs_table("h", [5.0] * 12, experiment="mine", method="heuristic-init", ep_rule=0),
            runs_table("q", [50.0] * 12, experiment="mine", method="qlearning", ep_rule=0),
        ]
    )
    unordered = claims.TrendClaim("H", "mine", "method")
    with pytest.raises(claims.ClaimError, match="heuristic-init, qlearning"):
        claims.claims_table(runs, [unordered], n_boot=50)
    ordered = claims.TrendClaim("H", "mine", "method", compare=("heuristic-init", "qlearning"))
    assert set(claims.claims_table(runs, [ordered], n_boot=50).verdict) == {"reproduced"}


# --- order broken between neighbours (item 5) ---------------------------------------------------


def hundred_seeds(medians: list[float]) -> list[list[float]]:
    return [[m + NOISE[s % len(NOISE)] for s in range(100)] for m in medians]


def test_a_trend_broken_between_neighbours_is_not_reproduced():
    # medians 61, 11, 21, 31 along α: the first step is much faster, every later step slower
    # in every pair. Page's test alone called C2 reproduced
    alphas = [0.4, 0.5, 0.6, 0.7]
    runs = sweep("alpha", alphas, hundred_seeds([61, 11, 21, 31]), experiment="fig2",
                 learn_episodes=600)  # fmt: skip
    row = only(decide("C2", runs), claim="C2", endpoint="near-optimal", count=COUNTS[0])
    assert row.p_supports_holm <= 0.05  # Page's test on its own supports the claim
    assert row.verdict == "inconclusive"
    assert row.order.startswith("broken against the claim at 0.5 → 0.6 (Holm p ")
    assert "0.4 → 0.5: 100 for, 0 against; 0.5 → 0.6: 0 for, 100 against" in row.order


def test_an_opposite_trend_broken_between_neighbours_is_not_contradicted():
    alphas = [0.4, 0.5, 0.6, 0.7]
    runs = sweep("alpha", alphas, hundred_seeds([11, 61, 51, 41]), experiment="fig2",
                 learn_episodes=600)  # fmt: skip
    row = only(decide("C2", runs), claim="C2", endpoint="near-optimal", count=COUNTS[0])
    assert row.p_opposes_holm <= 0.05 and row.verdict == "inconclusive"
    assert "0.5 → 0.6: 100 for, 0 against; 0.6 → 0.7: 100 for, 0 against" in row.order


# --- censoring-aware ranks (item 6) ------------------------------------------------------------


def test_page_ranks_censored_runs_only_where_the_data_order_them():
    # in steps, Ep_rule 50 is censored in every run, below 1 000 steps (its least possible
    # cost), under the 3 000 and 2 000 steps the others paid: those pairs cannot be ordered.
    # Ranked last, Ep_rule 50 would be the slowest in every one of 30 seeds
    runs = sweep("ep_rule", [20, 30, 50], [[30.0] * 30, [20.0] * 30, [np.nan] * 30],
                 experiment="fig4")  # fmt: skip
    censored = runs["ep_rule"] == 50
    runs.loc[censored, ["steps_to_convergence_bound", "steps_to_settling_bound"]] = 1_000.0
    row = only(decide("C4", runs), endpoint="near-optimal", count=COUNTS[2])
    # ranks per seed: 2.5 (3 000 after 2 000), 1.5, and 2 for the run nobody can place
    expected = scipy_stats.page_trend_test([[2.5, 1.5, 2.0]] * 30, ranked=True)
    assert row.p_opposes == pytest.approx(expected.pvalue)
    last = scipy_stats.page_trend_test([[2.0, 1.0, 3.0]] * 30, ranked=True)
    assert last.pvalue < 1e-4 < row.p_opposes  # ranked last, the claim looked contradicted
    assert row.verdict == "inconclusive"


# --- families (item 8) -----------------------------------------------------------------------


def family(maps: int, wins: int, pairs: int = 20) -> pd.DataFrame:
    """RSRL against Q-learning on `maps` maps of one family: `wins` of `pairs` seeds first."""
    frames = []
    for m in range(maps):
        rsrl = [5.0] * wins + [50.0] * (pairs - wins)
        q = [20.0] * pairs
        frames.append(
            pd.concat(
                [
                    runs_table(f"f/m{m}/r", rsrl, experiment="families", map_name=f"m{m:02d}"),
                    runs_table(
                        f"f/m{m}/q",
                        q,
                        experiment="families",
                        map_name=f"m{m:02d}",
                        method="qlearning",
                        ep_rule=0,
                    ),
                ]
            )
        )
    return pd.concat(frames)


FAMILY_CLAIM = claims.TrendClaim("F1", "families", "method", compare=("rsrl", "qlearning"))


@pytest.mark.parametrize("maps", [3, 30])
def test_a_family_is_judged_as_a_family_and_its_maps_describe(maps):
    runs = family(maps, wins=18)
    families = {f"m{m:02d}": "fam" for m in range(maps)}
    table = claims.claims_table(runs, [FAMILY_CLAIM], n_boot=200, families=families)
    decided = only(table, map="fam", endpoint="near-optimal", count=COUNTS[0])
    assert decided.test == "sign test over the family's maps" and not decided.descriptive
    assert (decided.wins, decided.losses) == (maps, 0)
    assert decided.p_supports == pytest.approx(0.5**maps)
    assert decided.effect.startswith("probability of improvement 0.900 [")
    # each map is corrected within its own six rows: its verdict does not shrink with the
    # number of maps (one Holm family of all maps' rows needed 20 of 20 wins at 30 maps)
    one = only(table, map="m00", endpoint="near-optimal", count=COUNTS[0])
    assert one.descriptive and one.verdict == "reproduced"
    expected = multipletests(
        np.concatenate(
            [table[table["map"] == "m00"].p_supports, table[table["map"] == "m00"].p_opposes]
        ),
        method="holm",
    )[1]
    np.testing.assert_allclose(one.p_supports_holm, expected[0])


def test_family_rows_are_corrected_together():
    runs = family(5, wins=18)
    table = claims.claims_table(
        runs, [FAMILY_CLAIM], n_boot=100, families={f"m{m:02d}": "fam" for m in range(5)}
    )
    rows = table[table["map"] == "fam"]
    assert len(rows) == 6  # two endpoints × three counts
    expected = multipletests(np.concatenate([rows.p_supports, rows.p_opposes]), method="holm")[1]
    np.testing.assert_allclose(np.concatenate([rows.p_supports_holm, rows.p_opposes_holm]),
                               expected)  # fmt: skip


# --- settling is descriptive (item 10) ---------------------------------------------------------


def test_settling_rows_are_marked_descriptive():
    table = decide("C5", fig5([5, 6, 7, 5, 6, 7], [50, 60, 70, 55, 65, 70]))
    settling = table[table.endpoint == "settling"]
    assert (
        settling.descriptive.all() and not table[table.endpoint == "near-optimal"].descriptive.any()
    )
    assert all("descriptive (settling" in test for test in settling.test)
    assert "(descriptive)" in claims.claims_markdown(settling.iloc[[0]])
