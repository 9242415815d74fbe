"""Tests of rsrl.statistics.endpoints on scripted step sequences, and against the run table of real
runs."""

from __future__ import annotations

import math
from collections import Counter

import numpy as np
import pandas as pd
import pytest
from conftest import TINY_MAPS

from rsrl.execution.runs import Labels, episode_table, run_chunk
from rsrl.model.config import LearnerConfig
from rsrl.model.grid import parse_map
from rsrl.statistics import endpoints, summaries

L_STAR = 10
"""Shortest path of the scripted runs: near-optimal means at most ceil(1.1 * 10) = 11 steps."""


def run(steps: list[int], reached: list[bool] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(steps, reached) of one scripted run; every episode reaches the goal unless told."""
    return np.array(steps), np.array(reached if reached is not None else [True] * len(steps))


def test_step_bound_is_the_ceiling_without_float_error():
    assert endpoints.step_bound(30) == 33  # 1.1 * 30 = 33.000000000000004
    assert endpoints.step_bound(14) == 16  # 15.4
    assert list(endpoints.step_bound(np.array([20, 21]), tolerance=1.0)) == [20, 21]


def test_near_optimal_at_the_first_full_window():
    assert endpoints.near_optimal_episode(*run([30, 20, *[11] * 10]), L_STAR) == 3


def test_near_optimal_broken_window_and_later_window():
    steps, reached = run([*[11] * 9, 12, *[11] * 10, 40])
    assert endpoints.near_optimal_episode(steps, reached, L_STAR) == 11


def test_near_optimal_censored_is_nan():
    assert np.isnan(endpoints.near_optimal_episode(*run([*[11] * 9, 12]), L_STAR))


def test_near_optimal_needs_the_goal_reached():
    steps, reached = run([5] * 12, [True] * 5 + [False] + [True] * 6)
    assert np.isnan(endpoints.near_optimal_episode(steps, reached, L_STAR))
    steps, reached = run([5] * 12, [False] + [True] * 11)
    assert endpoints.near_optimal_episode(steps, reached, L_STAR) == 2


def test_near_optimal_window_at_the_very_end():
    assert endpoints.near_optimal_episode(*run([20] * 5 + [11] * 10), L_STAR) == 6
    assert np.isnan(endpoints.near_optimal_episode(*run([20] * 6 + [11] * 9), L_STAR))
    assert np.isnan(endpoints.near_optimal_episode(*run([11] * 9), L_STAR))  # shorter than a window


def test_near_optimal_window_and_tolerance():
    steps, reached = run([15, 12, 11, 10, 11])
    assert endpoints.near_optimal_episode(steps, reached, L_STAR, window=2) == 3
    assert endpoints.near_optimal_episode(steps, reached, L_STAR, window=2, tolerance=1.5) == 1
    assert endpoints.near_optimal_episode(steps, reached, L_STAR, window=1, tolerance=1.0) == 4
    assert endpoints.near_optimal_episode(*run([33] * 3), 30, window=3) == 1


def test_near_optimal_block_with_a_shortest_path_per_run():
    steps = np.array([[30, 11, 11], [12, 12, 12], [9, 10, 9]])
    reached = np.ones_like(steps, dtype=bool)
    found = endpoints.near_optimal_episode(steps, reached, np.array([10, 11, 8]), window=2)
    np.testing.assert_array_equal(found, [2, 1, np.nan])
    rows = [
        endpoints.near_optimal_episode(s, r, 10, window=2)
        for s, r in zip(steps, reached, strict=True)
    ]
    np.testing.assert_array_equal(
        endpoints.near_optimal_episode(steps, reached, 10, window=2), rows
    )


@pytest.mark.parametrize(
    ("steps", "reached", "kwargs", "message"),
    [
        ([11, 11], [True], {}, "same shape"),
        ([11.0, 11.0], [True, True], {}, "integers"),
        ([11, 11], [1, 1], {}, "booleans"),
        ([11, 11], [True, True], {"window": 0}, "window = 0"),
        ([11, 11], [True, True], {"tolerance": 0.9}, "tolerance = 0.9"),
        ([[11, 11]] * 2, [[True, True]] * 2, {"shortest_path": [10, 10, 10]}, "one value per run"),
        ([11, 11], [True, True], {"shortest_path": 0}, "at least 1"),
        ([11, 11], [True, True], {"shortest_path": np.nan}, "at least 1; got nan"),
    ],
)
def test_near_optimal_refuses_bad_input(steps, reached, kwargs, message):
    kwargs = {"shortest_path": L_STAR, **kwargs}
    with pytest.raises(ValueError, match=message):
        endpoints.near_optimal_episode(np.array(steps), np.array(reached), **kwargs)


@pytest.mark.parametrize(("window", "tolerance"), [(10, 1.1), (3, 1.0), (5, 1.5)])
def test_the_run_table_of_real_runs_equals_plain_loops(window, tolerance):
    grid = parse_map(TINY_MAPS["detour"], source="detour.txt")
    config = LearnerConfig(alpha=0.3, epsilon=0.1, ep_rule=5)
    chunk = run_chunk(grid, config, range(12), 40)
    table = episode_table(grid, config, chunk, Labels("test", "test/detour"))
    runs = summaries.run_convergence(table, window=window, tolerance=tolerance)
    bound = math.ceil(round(tolerance * grid.shortest_path, 9))
    for row, steps, reached in zip(
        runs.itertuples(), chunk.steps.tolist(), chunk.reached_goal.tolist(), strict=True
    ):
        rule, learn = steps[: config.ep_rule], steps[config.ep_rule :]
        passing = [r and s <= bound for s, r in zip(learn, reached[config.ep_rule :], strict=True)]
        first = plain_first_window(passing, window)
        least = plain_bound(passing, window)
        np.testing.assert_equal(row.convergence_episode, first)
        assert row.convergence_bound == least
        assert row.steps_to_convergence_bound == sum(rule) + sum(learn[: least - 1])
        np.testing.assert_equal(
            row.steps_to_convergence, row.steps_to_convergence_bound if first == first else np.nan
        )
    found = endpoints.near_optimal_episode(
        chunk.steps[:, config.ep_rule :],
        chunk.reached_goal[:, config.ep_rule :],
        grid.shortest_path,
        window=window,
        tolerance=tolerance,
    )
    np.testing.assert_array_equal(found, runs["convergence_episode"].to_numpy())
    if (window, tolerance) == (10, 1.1):  # the data have both kinds of run
        assert 0 < np.isnan(found).sum() < len(found)


def plain_bound(passing: list[bool], window: int) -> int:
    """Reference: the first window start, or the first start a longer run could complete."""
    first = plain_first_window(passing, window)
    if first == first:
        return int(first)
    stretch = 0
    while stretch < len(passing) and passing[len(passing) - 1 - stretch]:
        stretch += 1
    return len(passing) + 1 - stretch


@pytest.mark.parametrize(
    ("passing", "expected"),
    [
        ([True] * 3 + [False] + [True] * 3, 4 + 1),  # 5 … 7 pass; a 4th at 8 completes it
        ([False] * 6 + [True] * 2, 7),
        ([True, True, True, False, True, True, False], 8),  # the last fails: E + 1
        ([False, True, True, True, False, True], 6),
        ([True, True, False, True, True, True, False, False], 9),
    ],
)
def test_a_censored_run_is_bounded_by_its_final_stretch_of_passing_episodes(passing, expected):
    steps = np.where(passing, 11, 30)
    reached = np.ones(len(passing), dtype=bool)
    assert endpoints.near_optimal_bound(steps, reached, L_STAR, window=4) == expected
    assert np.isnan(endpoints.near_optimal_episode(steps, reached, L_STAR, window=4))
    assert expected == plain_bound(list(passing), 4)


def test_a_run_that_meets_the_test_is_bounded_by_its_endpoint():
    steps, reached = run([30, *[11] * 4, 30, *[11] * 3])
    assert endpoints.near_optimal_bound(steps, reached, L_STAR, window=4) == 2
    block = np.array([[30, 11, 11, 11, 11], [11, 11, 11, 30, 11]])
    np.testing.assert_array_equal(
        endpoints.near_optimal_bound(block, np.ones_like(block, dtype=bool), L_STAR, window=4),
        [2, 5],
    )
    # the settling bound holds the observed plateau (11): the same episodes pass
    np.testing.assert_array_equal(
        endpoints.settling_bound(block, np.ones_like(block, dtype=bool), window=4, tail=5),
        [2, 5],
    )


def test_final_plateau_is_the_most_frequent_count_ties_to_the_smallest():
    assert endpoints.final_plateau(*run([9, 6, 6, 5, 5])) == 5
    assert endpoints.final_plateau(*run([9, 6, 6, 6, 5, 5])) == 6


def test_final_plateau_counts_only_goal_reaching_episodes_of_the_tail():
    assert endpoints.final_plateau(*run([7, 7, 7, 5], [False, False, False, True])) == 5
    steps, reached = run([9, 9, 9, 4, 4])
    assert endpoints.final_plateau(steps, reached, tail=2) == 4
    assert endpoints.final_plateau(steps, reached, tail=5) == 9
    assert endpoints.final_plateau(steps, reached, tail=50) == 9  # a short run: all of it
    assert np.isnan(endpoints.final_plateau(*run([5, 5], [False, False])))


def test_final_plateau_block():
    steps = np.array([[5, 5, 6, 6, 7], [9, 9, 9, 4, 4], [3, 3, 3, 3, 3]])
    reached = np.array([[1, 1, 1, 1, 0], [1, 1, 1, 0, 0], [0, 0, 0, 0, 0]], dtype=bool)
    np.testing.assert_array_equal(endpoints.final_plateau(steps, reached), [5, 9, np.nan])
    with pytest.raises(ValueError, match="tail = 0"):
        endpoints.final_plateau(steps, reached, tail=0)


def test_settling_on_a_plateau_above_the_shortest_path():
    steps, reached = run([30, 20, *[14] * 60])
    assert endpoints.settling_episode(steps, reached) == 3
    assert np.isnan(endpoints.near_optimal_episode(steps, reached, L_STAR))


def test_settling_tolerance_is_ceil_of_tolerance_times_plateau():
    # P = 14, bound ceil(15.4) = 16: 16 steps pass, 17 do not
    assert endpoints.settling_episode(*run([17, *[16] * 10, *[14] * 50])) == 2
    assert endpoints.settling_episode(*run([20, 16, 16, 16, 17, *[14] * 50])) == 6
    assert endpoints.settling_episode(*run([17, *[16] * 10, *[14] * 50]), tolerance=1.0) == 12


def test_settling_censored_without_a_window_or_without_a_plateau():
    # 14 and 30 ten times each: P = 14 (the tie goes to the smaller), and no 10 in a row pass
    assert endpoints.final_plateau(*run([14, 30] * 10)) == 14
    assert np.isnan(endpoints.settling_episode(*run([14, 30] * 10)))
    assert np.isnan(endpoints.settling_episode(*run([14] * 20, [False] * 20)))


def test_settling_bound_is_an_upper_bound_from_the_tail():
    # P = 40 from the tail; the earlier, shorter episodes are within ceil(1.1 * 40) as well
    assert endpoints.settling_episode(*run([12] * 10 + [40] * 50)) == 1
    # P = 12 (bound 14): the earlier 40s are not
    assert endpoints.settling_episode(*run([40] * 10 + [12] * 50)) == 11
    # only the last `tail` episodes make P: 20 over the last 50, 12 over the last 5
    steps, reached = run([40] * 10 + [20] * 45 + [12] * 5)
    assert endpoints.settling_episode(steps, reached) == 11
    assert np.isnan(endpoints.settling_episode(steps, reached, tail=5))


def test_settling_window_at_the_very_end_and_a_block():
    steps = np.array([[30] * 5 + [14] * 10, [30] * 6 + [14] * 9])
    reached = np.ones_like(steps, dtype=bool)
    np.testing.assert_array_equal(endpoints.settling_episode(steps, reached), [6, np.nan])
    with pytest.raises(ValueError, match="window = 0"):
        endpoints.settling_episode(steps, reached, window=0)


def test_route_excess_steps_over_the_shortest_path():
    np.testing.assert_array_equal(
        endpoints.route_excess(np.array([12, endpoints.NO_ROUTE, 10]), L_STAR), [2, np.inf, 0]
    )
    np.testing.assert_array_equal(
        endpoints.route_excess(np.array([12, 12]), np.array([10, 12])), [2, 0]
    )
    assert endpoints.route_excess(endpoints.NO_ROUTE, L_STAR) == np.inf
    assert endpoints.route_excess(13, L_STAR) == 3


@pytest.mark.parametrize(
    ("length", "message"),
    [(np.array([12, 9]), r"route_length\[1\] = 9 is shorter"), (-2, "shorter"), (12.0, "integers")],
)
def test_route_excess_refuses_impossible_routes(length, message):
    with pytest.raises(ValueError, match=message):
        endpoints.route_excess(length, L_STAR)


def test_survival_data_puts_censored_runs_at_the_horizon():
    times, censored = endpoints.survival_data(np.array([3.0, np.nan, 7.0]), 7)
    np.testing.assert_array_equal(times, [3, 7, 7])
    np.testing.assert_array_equal(censored, [False, True, False])
    times, _ = endpoints.survival_data(np.array([np.nan, np.nan]), np.array([5, 9]))
    np.testing.assert_array_equal(times, [5, 9])
    with pytest.raises(ValueError, match="after its horizon"):
        endpoints.survival_data(np.array([8.0]), 7)


def test_window_horizon_is_the_last_possible_window_start():
    assert endpoints.window_horizon(600) == 591
    assert endpoints.window_horizon(10) == 1
    with pytest.raises(ValueError, match="episodes = 9 must be at least the window"):
        endpoints.window_horizon(9)


def test_steps_survival_data_costs_rule_phase_and_earlier_episodes():
    steps = np.array([[30, 20, 11, 11], [40, 12, 12, 12], [15, 15, 15, 15]])
    bound = np.array([3.0, 1.0, 4.0])
    censored = np.array([False, False, True])
    cost, flags = endpoints.steps_survival_data(steps, bound, censored, np.array([100, 5, 7]))
    # run 0: 100 + 30 + 20; run 1: 5 (nothing before episode 1); run 2 censored: it cannot
    # converge before episode 4, which costs 7 + 45, so it is censored one step below that
    np.testing.assert_array_equal(cost, [150, 5, 7 + 45 - 1])
    np.testing.assert_array_equal(flags, censored)
    cost, _ = endpoints.steps_survival_data(steps, [3, 1, 5], censored)
    np.testing.assert_array_equal(cost, [50, 0, 60 - 1])  # bound E + 1: every episode paid
    with pytest.raises(ValueError, match="one row per bound"):
        endpoints.steps_survival_data(steps[:2], bound, censored)
    with pytest.raises(ValueError, match=r"whole learning episodes 1 … 5"):
        endpoints.steps_survival_data(steps, [3, 1, 6], censored)


def test_survival_times_in_each_count():
    runs = pd.DataFrame(
        {
            "convergence_episode": [5.0, np.nan],
            "steps_to_convergence": [500.0, np.nan],
            "converged": [True, False],
            "convergence_bound": [5.0, 95.0],
            "steps_to_convergence_bound": [500.0, 48_000.0],
            "settling_episode": [5.0, np.nan],
            "steps_to_settling": [500.0, np.nan],
            "settled": [True, False],
            "settling_bound": [5.0, 101.0],
            "steps_to_settling_bound": [500.0, 50_000.0],
            "learn_episodes": 100,
            "ep_rule": 40,
        }
    )
    times, censored = endpoints.survival_times(runs, "near-optimal", endpoints.COUNTS[0])
    assert list(times) == [5, 91] and list(censored) == [False, True]  # 100 − 10 + 1
    times, _ = endpoints.survival_times(runs, "near-optimal", endpoints.COUNTS[1])
    assert list(times) == [45, 131]
    times, censored = endpoints.survival_times(runs, "near-optimal", endpoints.COUNTS[2])
    # censored below the least cost it could still have (48 000), not at its total steps
    assert list(times) == [500, 47_999] and list(censored) == [False, True]
    times, _ = endpoints.survival_times(runs, "settling", endpoints.COUNTS[2])
    assert list(times) == [500, 49_999]
    with pytest.raises(ValueError, match="endpoint = 'soon'"):
        endpoints.survival_times(runs, "soon", endpoints.COUNTS[0])


def plain_plateau(steps: list[int], reached: list[bool], tail: int) -> float:
    """Reference: P by counting, one run at a time."""
    counts = Counter(s for s, r in zip(steps[-tail:], reached[-tail:], strict=True) if r)
    if not counts:
        return math.nan
    best = max(counts.values())
    return float(min(s for s, c in counts.items() if c == best))


def plain_first_window(passing: list[bool], window: int) -> float:
    """Reference: the first start of `window` passing episodes, by scanning."""
    for start in range(len(passing) - window + 1):
        if all(passing[start : start + window]):
            return float(start + 1)
    return math.nan


@pytest.mark.parametrize("seed", range(3))
def test_block_endpoints_equal_plain_loops_on_random_runs(seed):
    rng = np.random.default_rng(seed)
    steps = rng.choice([10, 11, 12, 14, 15, 30], size=(40, 70))
    reached = rng.random((40, 70)) < 0.97
    window, tail, tolerance = 4, 20, 1.1
    plateau = endpoints.final_plateau(steps, reached, tail=tail)
    settling = endpoints.settling_episode(
        steps, reached, window=window, tail=tail, tolerance=tolerance
    )
    near = endpoints.near_optimal_episode(steps, reached, 10, window=window, tolerance=tolerance)
    for run_steps, run_reached, p, settled, converged in zip(
        steps.tolist(), reached.tolist(), plateau, settling, near, strict=True
    ):
        expected_p = plain_plateau(run_steps, run_reached, tail)
        np.testing.assert_equal(p, expected_p)
        bound = math.ceil(round(tolerance * expected_p, 9)) if expected_p == expected_p else -1
        passing = [r and s <= bound for s, r in zip(run_steps, run_reached, strict=True)]
        np.testing.assert_equal(settled, plain_first_window(passing, window))
        passing = [r and s <= 11 for s, r in zip(run_steps, run_reached, strict=True)]
        np.testing.assert_equal(converged, plain_first_window(passing, window))
    assert 0 < np.isnan(settling).sum() < len(settling)  # both kinds of run occur
