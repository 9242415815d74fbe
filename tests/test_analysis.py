"""Tests of rsrl.statistics.summaries on frames small enough to check by hand."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rsrl.statistics import inference, summaries

L_STAR = 10
"""Shortest path of the hand-made runs: an episode is near-optimal at ceil(1.1 * 10) = 11 steps."""


def run_frame(
    learn_steps: list[int],
    *,
    config_id: str = "fig2/map_a/alpha=0.5",
    seed: int = 0,
    rule_steps: tuple[int, ...] = (30, 20),
    reached: list[bool] | None = None,
    experiment: str = "fig2",
    map_name: str = "map_a",
    method: str = "rsrl",
    alpha: float = 0.5,
) -> pd.DataFrame:
    """The episode table of one run: `rule_steps` rule episodes, then `learn_steps`."""
    ep_rule = len(rule_steps)
    steps = np.array([*rule_steps, *learn_steps])
    n = len(steps)
    reached_goal = np.array([True] * ep_rule + (reached or [True] * len(learn_steps)))
    returns = np.where(reached_goal, 1000.0 - (steps - 1), -steps.astype(float))
    return pd.DataFrame(
        {
            "experiment": experiment,
            "config_id": config_id,
            "map": map_name,
            "method": method,
            "alpha": alpha,
            "epsilon": 0.01,
            "gamma": 0.95,
            "ep_rule": ep_rule,
            "r_goal": 1000.0,
            "r_rule_step": 1.0,
            "r_learn_step": -1.0,
            "seed": seed,
            "episode": np.arange(1, n + 1),
            "phase": ["rule"] * ep_rule + ["learn"] * len(learn_steps),
            "steps": steps,
            "return": returns,
            "reached_goal": reached_goal,
            "truncated": ~reached_goal,
            "shortest_path": L_STAR,
        }
    )


def test_optimal_return_is_goal_reward_plus_step_rewards():
    assert summaries.optimal_return(38, 1000.0, -1.0) == 963.0
    assert summaries.optimal_return(1, 1000.0, -1.0) == 1000.0


def test_run_converges_at_first_full_window():
    runs = summaries.run_convergence(run_frame([30, 20, *[11] * 10]))
    row = runs.iloc[0]
    assert bool(row.converged)
    assert row.convergence_episode == 3
    # rule phase 30 + 20, then learning episodes 1 and 2 (30 + 20) before convergence
    assert row.steps_to_convergence == 100
    assert row.rule_steps == 50
    assert row.total_steps == 50 + 50 + 110
    assert row.learn_episodes == 12


def test_run_never_converging_is_censored_and_kept():
    runs = summaries.run_convergence(run_frame([12] * 15))
    assert len(runs) == 1
    assert not runs.converged.iloc[0]
    assert np.isnan(runs.convergence_episode.iloc[0])
    assert np.isnan(runs.steps_to_convergence.iloc[0])


def test_a_broken_window_does_not_count_and_a_later_loss_does_not_matter():
    broken = [*[11] * 9, 50, *[11] * 10]
    assert summaries.run_convergence(run_frame(broken)).convergence_episode.iloc[0] == 11
    lost = [*[11] * 10, *[50] * 5]
    assert summaries.run_convergence(run_frame(lost)).convergence_episode.iloc[0] == 1
    too_short = [11] * 9
    assert not summaries.run_convergence(run_frame(too_short)).converged.iloc[0]


def test_short_but_unfinished_episodes_are_not_near_optimal():
    steps = [5] * 10
    runs = summaries.run_convergence(run_frame(steps, reached=[True] * 9 + [False]))
    assert not runs.converged.iloc[0]


def test_window_and_tolerance_are_parameters():
    steps = [12, 12, 50, 11, 11, 11]
    assert summaries.run_convergence(run_frame(steps), window=3).convergence_episode.iloc[0] == 4
    relaxed = summaries.run_convergence(run_frame(steps), window=2, tolerance=1.2)
    assert relaxed.convergence_episode.iloc[0] == 1


def test_windows_do_not_span_two_runs():
    frame = pd.concat([run_frame([50, *[11] * 5], seed=0), run_frame([11] * 5, seed=1)])
    runs = summaries.run_convergence(frame, window=6)
    assert not runs.converged.any()


def test_row_order_does_not_matter_and_runs_are_sorted():
    frame = pd.concat(
        [
            run_frame([11] * 10, config_id="b", seed=1, alpha=0.7),
            run_frame([50, *[11] * 10], config_id="b", seed=0, alpha=0.7),
            run_frame([12] * 10, config_id="a", seed=0, alpha=0.4),
        ]
    )
    expected = summaries.run_convergence(frame)
    shuffled = summaries.run_convergence(frame.sample(frac=1.0, random_state=1))
    pd.testing.assert_frame_equal(expected, shuffled)
    assert list(zip(expected.config_id, expected.seed, strict=True)) == [
        ("a", 0),
        ("b", 0),
        ("b", 1),
    ]
    assert list(expected.convergence_episode.fillna(-1)) == [-1, 2, 1]


def test_returns_of_the_run():
    runs = summaries.run_convergence(run_frame([11, 21, 31, 41]), last=2)
    # returns 1000 - (steps - 1): 990, 980, 970, 960
    assert runs.mean_return.iloc[0] == 975.0
    assert runs.final_return.iloc[0] == 965.0


def test_gaps_in_learning_episodes_are_refused():
    frame = run_frame([11] * 5)
    with pytest.raises(ValueError, match="without gaps"):
        summaries.run_convergence(frame.drop(index=4))
    with pytest.raises(ValueError, match="lacks the columns: shortest_path"):
        summaries.run_convergence(frame.drop(columns="shortest_path"))


def test_bootstrap_of_constant_values_is_that_value():
    estimate, low, high = summaries.bootstrap_ci(np.full(5, 3.0))
    assert (estimate, low, high) == (3.0, 3.0, 3.0)


def test_bootstrap_ci_covers_a_known_mean():
    values = np.linspace(3.0, 7.0, 41)  # mean 5, standard error sd / sqrt(41) = 0.19
    estimate, low, high = summaries.bootstrap_ci(values, seed=3)
    assert estimate == pytest.approx(5.0)
    assert low < 5.0 < high
    standard_error = values.std() / np.sqrt(len(values))
    assert high - low == pytest.approx(2 * 1.96 * standard_error, rel=0.1)


def test_bootstrap_is_seeded_and_resamples_whole_runs():
    values = np.arange(12.0).reshape(6, 2) ** 2
    first = summaries.bootstrap_ci(values, seed=5)
    assert np.array_equal(first[1], summaries.bootstrap_ci(values, seed=5)[1])
    column = summaries.bootstrap_ci(values[:, 1], seed=5)
    assert np.allclose([first[1][1], first[2][1]], column[1:])


def test_bootstrap_median_keeps_infinity():
    estimate, low, high = summaries.bootstrap_ci([1.0, 2.0, np.inf], statistic="median")
    assert estimate == 2.0
    assert low == 1.0
    assert high == np.inf


@settings(max_examples=300, deadline=None)
@given(
    values=st.lists(
        st.sampled_from([0.0, -0.0, 1.0, 2.0, 3.5, 7.0, 1.7e308, 5e-324, np.inf, -np.inf]),
        min_size=1,
        max_size=25,
    ),
    n_boot=st.integers(1, 30),
    seed=st.integers(0, 2**32 - 1),
)
def test_resampled_medians_are_numpys_medians_of_the_resamples_bit_for_bit(values, n_boot, seed):
    values = np.array(values)
    indices = np.random.default_rng(seed).integers(0, len(values), size=(n_boot, len(values)))
    counts = np.stack([np.bincount(row, minlength=len(values)) for row in indices])
    with np.errstate(invalid="ignore", over="ignore"):  # inf - inf, 1.7e308 + 1.7e308: as numpy
        medians = summaries.resampled_medians(values, counts)
        expected = np.median(values[indices], axis=1)
    assert medians.tobytes() == expected.tobytes()


def test_a_number_seeds_resamples_are_drawn_once_and_kept_read_only():
    indices = inference.resampled_indices(7, 10, 50)
    assert inference.resampled_indices(7, 10, 50) is indices
    assert not indices.flags.writeable
    assert np.array_equal(indices, inference.generator(7).integers(0, 10, size=(50, 10)))
    counts = inference.resample_counts(7, 10, 50)
    assert inference.resample_counts(7, 10, 50) is counts and not counts.flags.writeable
    assert np.array_equal(counts[3], np.bincount(indices[3], minlength=10))
    assert not np.array_equal(inference.resampled_indices(8, 10, 50), indices)


def test_a_numpy_integer_seed_is_the_number_and_a_fraction_is_no_seed():
    assert inference.resampled_indices(np.int64(7), 10, 50) is inference.resampled_indices(
        7, 10, 50
    )
    with pytest.raises(TypeError):
        summaries.bootstrap_ci([1.0, 2.0, 3.0], statistic="median", seed=2.5)


def test_a_generators_resamples_are_drawn_anew_from_its_stream():
    stream, twin = np.random.default_rng(3), np.random.default_rng(3)
    first = inference.resampled_indices(stream, 10, 50)
    assert np.array_equal(first, twin.integers(0, 10, size=(50, 10)))
    counts = inference.resample_counts(stream, 10, 50)
    assert np.array_equal(
        counts[0], np.bincount(twin.integers(0, 10, size=(50, 10))[0], minlength=10)
    )
    assert first.flags.writeable


def groupby_config_summary(runs: pd.DataFrame, n_boot: int, seed: int) -> pd.DataFrame:
    """`config_summary` as it was written first, a pandas group at a time: the reference."""
    rows = []

    def censored(group, metric):
        reached = group["settled" if "settling" in metric else "converged"]
        return np.where(reached, group[metric].to_numpy(float), np.inf)

    for _, group in runs.groupby("config_id", sort=False):
        values = censored(group, "convergence_episode")
        median, low, high = (
            np.median(values),
            *inference.percentile_interval(
                np.median(
                    values[inference.generator(seed).integers(0, len(group), (n_boot, len(group)))],
                    axis=1,
                )
            ),
        )
        head = group.iloc[0]
        extra = {}
        if "settling_episode" in group:
            values = censored(group, "settling_episode")
            picks = inference.generator(seed).integers(0, len(group), (n_boot, len(group)))
            extra = {
                "settled_fraction": group["settled"].mean(),
                "median_settling_episode": np.median(values),
                "settling_ci_low": inference.percentile_interval(np.median(values[picks], axis=1))[
                    0
                ],
                "settling_ci_high": inference.percentile_interval(np.median(values[picks], axis=1))[
                    1
                ],
                "median_steps_to_settling": np.median(censored(group, "steps_to_settling")),
            }
        if "route_excess" in group:
            extra["median_route_excess"] = float(np.median(group["route_excess"]))
            extra["optimal_route_fraction"] = float((group["route_excess"] == 0).mean())
        rows.append({
            **head[summaries.config_columns(group)].to_dict(),
            "runs": len(group),
            "learn_episodes": int(group["learn_episodes"].max()),
            "converged_fraction": group["converged"].mean(),
            "median_convergence_episode": median,
            "ci_low": low,
            "ci_high": high,
            "median_steps_to_convergence": np.median(censored(group, "steps_to_convergence")),
            "mean_rule_steps": group["rule_steps"].mean(),
            "mean_return": group["mean_return"].mean(),
            "final_return": group["final_return"].mean(),
            "optimal_return": summaries.optimal_return(
                head["shortest_path"], head["r_goal"], head["r_learn_step"]
            ).item(),
            "mean_total_steps": group["total_steps"].mean(),
            **extra,
        })  # fmt: skip
    return pd.DataFrame(rows)


SETTLING_COLUMNS = [
    "settled", "settling_episode", "steps_to_settling", "settling_bound", "steps_to_settling_bound"
]  # fmt: skip


@pytest.mark.parametrize("drop", [[], ["route_excess"], SETTLING_COLUMNS])
def test_config_summary_equals_the_summary_of_each_pandas_group(drop):
    rng = np.random.default_rng(11)
    tables = []
    for name, size in (("a", 9), ("b", 10), ("c", 1)):
        episodes = rng.integers(1, 90, size).astype(float)
        episodes[rng.random(size) < 0.3] = np.nan
        returns = rng.normal(900, 30, size)
        returns[0] = np.nan  # pandas leaves it out of the mean
        excess = rng.integers(0, 3, size).astype(float)
        excess[-1] = np.nan  # np.median gives NaN for the configuration, nanmedian would not
        tables.append(runs_table(name, list(episodes), mean_return=list(returns),
                                 route_excess=list(excess), alpha=rng.random()))  # fmt: skip
    runs = pd.concat(tables, ignore_index=True)
    runs = runs.iloc[rng.permutation(len(runs))].reset_index(
        drop=True
    )  # configurations interleaved
    runs = runs.drop(columns=drop)
    summary = summaries.config_summary(runs, n_boot=40, seed=4)
    expected = groupby_config_summary(runs, n_boot=40, seed=4)
    pd.testing.assert_frame_equal(summary, expected, check_exact=True)
    for column in summary.select_dtypes("number"):  # bit for bit: -0.0 is not 0.0
        assert summary[column].to_numpy().tobytes() == expected[column].to_numpy().tobytes()
    assert list(summary.config_id) == list(dict.fromkeys(runs.config_id))


def test_learning_curves_average_runs_per_episode():
    frame = pd.concat([run_frame([11, 21], seed=0), run_frame([31, 41], seed=1)])
    curves = summaries.learning_curves(frame)
    assert list(curves.learn_episode) == [1, 2]
    assert list(curves.runs) == [2, 2]
    # returns: run 0 990, 980; run 1 970, 960
    assert list(curves.mean_return) == [980.0, 970.0]
    assert np.all(curves.ci_low >= [970.0, 960.0])
    assert np.all(curves.ci_high <= [990.0, 980.0])
    # 50 rule steps per run, then 11 + 31 and 11 + 21 + 31 + 41 steps
    assert list(curves.mean_cumulative_steps) == [50 + 21, 50 + 52]
    assert curves.config_id.iloc[0] == "fig2/map_a/alpha=0.5"
    assert "seed" not in curves


def test_config_summary_counts_censored_runs_as_infinite():
    frame = pd.concat(
        [
            run_frame([50, 50, *[11] * 10], seed=0),  # converges at 3
            run_frame([50, 50, 50, 50, *[11] * 10], seed=1),  # at 5
            run_frame([50] * 14, seed=2),  # censored
        ]
    )
    summary = summaries.config_summary(summaries.run_convergence(frame))
    row = summary.iloc[0]
    assert row.runs == 3
    assert row.converged_fraction == pytest.approx(2 / 3)
    assert row.median_convergence_episode == 5
    assert row.ci_low == 3
    assert row.ci_high == np.inf
    assert row.optimal_return == 991.0
    half = summaries.config_summary(summaries.run_convergence(frame[frame.seed != 1]))
    assert half.median_convergence_episode.iloc[0] == np.inf


def runs_table(
    config_id: str,
    episodes: list[float],
    *,
    experiment: str = "fig2",
    map_name: str = "map_a",
    method: str = "rsrl",
    learn_episodes: int = 100,
    mean_return: list[float] | None = None,
    settling: list[float] | None = None,
    route_excess: list[float] | None = None,
    **parameters: float,
) -> pd.DataFrame:
    """A run table as `run_convergence` gives, one run per value (NaN: censored).

    The settling endpoint is the near-optimal one unless `settling` gives it. A censored run
    could still meet its endpoint at episode `learn_episodes` + 1 at the earliest (its last
    episode failed), after all its 50 000 steps.
    """
    episode = np.array(episodes, dtype=float)
    converged = ~np.isnan(episode)
    settle = episode if settling is None else np.array(settling, dtype=float)
    extra = {} if route_excess is None else {"route_excess": route_excess}
    config = {"alpha": 0.5, "epsilon": 0.01, "gamma": 0.95, "ep_rule": 40, **parameters}
    return pd.DataFrame(
        {
            "experiment": experiment,
            "config_id": config_id,
            "map": map_name,
            "method": method,
            **config,
            "r_goal": 1000.0,
            "r_rule_step": 1.0,
            "r_learn_step": -1.0,
            "shortest_path": L_STAR,
            "seed": np.arange(len(episodes)),
            "converged": converged,
            "convergence_episode": episode,
            "steps_to_convergence": episode * 100,
            "convergence_bound": np.where(converged, episode, learn_episodes + 1),
            "steps_to_convergence_bound": np.where(converged, episode * 100, 50_000),
            "rule_steps": 400,
            "total_steps": 50_000,
            "learn_episodes": learn_episodes,
            "mean_return": mean_return if mean_return is not None else 900.0,
            "final_return": 990.0,
            "settled": ~np.isnan(settle),
            "settling_episode": settle,
            "steps_to_settling": settle * 100,
            "settling_bound": np.where(np.isnan(settle), learn_episodes + 1, settle),
            "steps_to_settling_bound": np.where(np.isnan(settle), 50_000, settle * 100),
            **extra,
        }
    )


def test_paired_difference_on_hand_data():
    runs = pd.concat(
        [runs_table("rsrl", [2, 3, 4], method="rsrl"), runs_table("q", [5, 7, np.nan])]
    )
    # differences 2 - 5, 3 - 7, 4 - (100 + 1): -3, -4, -97
    median = summaries.paired_difference(runs, "rsrl", "q")
    assert median.estimate == -4.0
    assert median.pairs == 3
    assert (median.treatment_censored, median.control_censored) == (0, 1)
    assert median.ci_low >= -97 and median.ci_high <= -3
    mean = summaries.paired_difference(runs, "rsrl", "q", statistic="mean")
    assert mean.estimate == pytest.approx(-104 / 3)
    # steps: 200 - 500, 300 - 700, 400 - 50_000 (censored: the run's total steps)
    steps = summaries.paired_difference(runs, "rsrl", "q", metric="steps_to_convergence")
    assert steps.estimate == -400.0


def test_paired_difference_uses_common_seeds_only():
    runs = pd.concat([runs_table("a", [1, 2, 3]), runs_table("b", [4, 6])])
    assert summaries.paired_difference(runs, "a", "b").pairs == 2
    with pytest.raises(ValueError, match="no runs of configuration 'c'"):
        summaries.paired_difference(runs, "a", "c")


def test_method_comparison_pairs_methods_within_each_map():
    runs = pd.concat(
        [
            runs_table("a/rsrl", [2, 3], experiment="fig5", method="rsrl"),
            runs_table("a/q", [5, 7], experiment="fig5", method="qlearning", ep_rule=0),
            runs_table("b/rsrl", [9, 9], experiment="fig5", map_name="map_b", method="rsrl"),
            runs_table("b/q", [9, 9], experiment="fig5", map_name="map_b", method="qlearning"),
        ]
    )
    table = summaries.method_comparison(runs, metrics=("convergence_episode",))
    assert list(table["map"]) == ["map_a", "map_b"]
    assert list(table.estimate) == [-3.5, 0.0]
    assert list(table.treatment) == ["a/rsrl", "b/rsrl"]


def sweep(
    parameter: str,
    values: list[float],
    episodes: list[list[float]],
    *,
    experiment: str,
    map_name: str = "map_a",
    **kwargs,
) -> pd.DataFrame:
    return pd.concat(
        runs_table(
            f"{experiment}/{map_name}/{parameter}={value}",
            runs,
            experiment=experiment,
            map_name=map_name,
            **{parameter: value},
            **kwargs,
        )
        for value, runs in zip(values, episodes, strict=True)
    )


NOISE = [0, 1, 2, 0, 1, 2]
"""Per-seed offsets shared by every configuration (common random numbers)."""


def episodes_by(medians: list[float]) -> list[list[float]]:
    return [[m + n for n in NOISE] for m in medians]


def fig5(rsrl: list[float], qlearning: list[float]) -> pd.DataFrame:
    return pd.concat(
        [
            runs_table("fig5/map_a/rsrl", rsrl, experiment="fig5"),
            runs_table("fig5/map_a/q", qlearning, experiment="fig5", method="qlearning"),
        ]
    )


def test_convergence_table_columns_and_swept_parameter():
    runs = pd.concat(
        [
            sweep("alpha", [0.4, 0.6], episodes_by([20, 10]), experiment="fig2"),
            fig5([5, 6, 7], [50, 60, 70]).assign(
                ep_rule=lambda f: np.where(f.method == "rsrl", 40, 0)
            ),
        ]
    )
    table = summaries.convergence_table(summaries.config_summary(runs, n_boot=200))
    assert list(table.columns) == [
        "experiment",
        "config_id",
        "map",
        "method",
        "parameter",
        "value",
        "runs",
        "converged_fraction",
        "median_convergence_episode",
        "ci_low",
        "ci_high",
        "final_return",
        "settled_fraction",
        "median_settling_episode",
        "settling_ci_low",
        "settling_ci_high",
        "mean_total_steps",
    ]
    assert list(table.parameter) == ["alpha", "alpha", "method", "method"]
    assert list(table.value) == [0.4, 0.6, "rsrl", "qlearning"]
    assert list(table.median_convergence_episode) == [21.0, 11.0, 6.0, 60.0]


def test_a_censored_run_is_bounded_where_a_longer_run_could_still_converge():
    # 15 episodes over the bound, then 5 within it: no window of 10 fits, but one starting at
    # episode 16 would complete by episode 25, so 16 is the earliest the run could converge
    censored = run_frame([12] * 15 + [11] * 5, config_id="b", seed=0, alpha=0.7)
    converged = run_frame([50, 50, *[11] * 18], config_id="a", seed=0, alpha=0.4)
    runs = summaries.run_convergence(pd.concat([converged, censored]))
    late = runs[runs.config_id == "b"].iloc[0]
    assert not late.converged
    assert late.convergence_bound == 16
    assert late.steps_to_convergence_bound == 50 + 15 * 12  # rule phase, then episodes 1 … 15
    assert late.total_steps == 50 + 15 * 12 + 5 * 11
    early = runs[runs.config_id == "a"].iloc[0]
    assert (early.convergence_bound, early.steps_to_convergence_bound) == (3, 150)
    # the paired difference takes the censored run at its least value, not at E + 1 or its total
    assert summaries.paired_difference(runs, "a", "b").estimate == 3 - 16
    steps = summaries.paired_difference(runs, "a", "b", metric="steps_to_convergence")
    assert steps.estimate == 150 - 230
    assert (steps.treatment_censored, steps.control_censored) == (0, 1)
