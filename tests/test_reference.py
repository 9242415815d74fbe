"""Hand-computed Q updates and the dynamics of the reference loop (paper Algorithm 3)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import ScriptedRng

from rsrl.model.config import ConfigError, LearnerConfig
from rsrl.model.grid import parse_map
from rsrl.model.learner import RuleError, initial_q
from rsrl.model.reference import epsilon_greedy, greedy_route_length, run_episode, run_reference
from rsrl.model.rules import PAPER_RULES, TABU_RULES

STRIP = parse_map("SG\n")
LINE = parse_map("S.G\n")


def test_shallow_trials_on_a_dead_end_strip_follow_eq_2():
    config = LearnerConfig(alpha=0.5, gamma=0.9, ep_rule=2, r_goal=1000.0, r_rule_step=1.0)
    result = run_reference(STRIP, config, episodes=0, rng=ScriptedRng([]))
    # Dead end: the only move is right, into the goal; terminal, so no bootstrap.
    assert result.q[0, 3] == pytest.approx(750.0)  # 0.5*1000, then 0.5*500 + 0.5*1000
    assert list(result.steps) == [1, 1]
    assert list(result.returns) == [1000.0, 1000.0]  # the goal step has no step reward
    assert result.reached_goal.all() and not result.truncated.any()


def test_learning_episode_hand_computed_with_a_blocked_move_and_tie_breaks():
    config = LearnerConfig(method="qlearning", alpha=0.5, gamma=0.9, epsilon=0.0, ep_rule=0)
    q = np.zeros((3, 4))
    # Each step draws u for epsilon, then one number to break the tie among the best actions.
    script = [0.9, 0.9, 0.5, 0.1, 0.5, 0.99]
    steps, total, reached, truncated = run_episode(LINE, config, q, ScriptedRng(script), None)
    # Step 1: all four tie, 0.9 -> index 3 (right), to the middle: Q = 0.5*(-1 + 0.9*0).
    # Step 2: all tie, 0.1 -> up, blocked: stays; Q[1, up] = 0.5*(-1 + 0.9*0) = -0.5.
    # Step 3: down, left, right tie at 0, 0.99 -> right, enters the goal: 0.5*1000.
    expected = np.zeros((3, 4))
    expected[0, 3] = -0.5
    expected[1, 0] = -0.5
    expected[1, 3] = 500.0
    np.testing.assert_array_equal(q, expected)
    assert (steps, total, reached, truncated) == (3, 998.0, True, False)


def test_bootstrap_uses_the_best_next_value():
    config = LearnerConfig(method="qlearning", alpha=0.5, gamma=0.9, epsilon=0.0, ep_rule=0)
    q = np.zeros((3, 4))
    q[1] = [-3.0, 2.0, 7.0, 100.0]
    q[0, 3] = 10.0  # the unique best action at the start: no tie draw
    run_episode(LINE, config, q, ScriptedRng([0.5, 0.5]), None)
    assert q[0, 3] == pytest.approx(0.5 * 10.0 + 0.5 * (-1.0 + 0.9 * 100.0))
    assert q[1, 3] == pytest.approx(0.5 * 100.0 + 0.5 * 1000.0)


def test_epsilon_branch_takes_a_uniform_action_including_blocked_ones():
    row = np.array([0.0, 0.0, 0.0, 5.0])
    assert epsilon_greedy(row, 0.1, ScriptedRng([0.05, 0.1])) == 0  # explore: floor(0.1*4)
    assert epsilon_greedy(row, 0.1, ScriptedRng([0.05, 0.6])) == 2
    assert epsilon_greedy(row, 0.1, ScriptedRng([0.1])) == 3  # u == epsilon: greedy
    assert epsilon_greedy(row, 0.0, ScriptedRng([0.0])) == 3  # epsilon 0 never explores


def test_truncated_episode_bootstraps_its_last_update():
    config = LearnerConfig(
        method="qlearning", alpha=1.0, gamma=0.5, epsilon=0.0, ep_rule=0, max_steps=1
    )
    q = np.zeros((3, 4))
    q[1] = [0.0, 0.0, 0.0, 8.0]
    q[0, 3] = 1.0
    steps, total, reached, truncated = run_episode(LINE, config, q, ScriptedRng([0.5]), None)
    assert (steps, total, reached, truncated) == (1, -1.0, False, True)
    assert q[0, 3] == pytest.approx(-1.0 + 0.5 * 8.0)


def test_rsrl_switches_rewards_and_policy_after_the_shallow_trials():
    config = LearnerConfig(alpha=0.5, gamma=0.9, epsilon=0.0, ep_rule=1, r_rule_step=0.1)
    # Rule phase on S.G: start (0,0) is a dead end -> right; middle: left is prev -> right.
    # Learning: Q[0] best is right (unique), Q[1]: right is the unique best.
    result = run_reference(LINE, config, episodes=1, rng=ScriptedRng([0.5, 0.5]))
    assert list(result.steps) == [2, 2]
    assert result.returns[0] == pytest.approx(0.1 + 1000.0)
    assert result.returns[1] == pytest.approx(-1.0 + 1000.0)
    first = 0.5 * (0.1 + 0.0)
    assert result.q[1, 3] == pytest.approx(0.5 * 500.0 + 0.5 * 1000.0)
    assert result.q[0, 3] == pytest.approx(0.5 * first + 0.5 * (-1.0 + 0.9 * 500.0))


def test_qlearning_has_no_rule_phase():
    config = LearnerConfig(method="qlearning", ep_rule=0, epsilon=0.2)
    result = run_reference(LINE, config, episodes=5, rng=np.random.default_rng(0))
    assert len(result.steps) == 5
    assert (result.returns == 1000.0 - (result.steps - 1)).all()


def test_a_rule_that_gives_no_action_is_reported():
    config = LearnerConfig(ep_rule=1)
    with pytest.raises(RuleError, match=r"rules gave None in cell \(0, 0\)"):
        run_reference(LINE, config, episodes=0, rng=ScriptedRng([]), rules=lambda *_: None)
    with pytest.raises(RuleError, match="rules gave 7"):
        run_reference(LINE, config, episodes=0, rng=ScriptedRng([]), rules=lambda *_: 7)


def test_paper_rules_reach_the_goal_in_the_rule_phase():
    grid = parse_map("S....#....\n..##.#.##.\n...#......\n.#...##.#.\n....#....G\n")
    config = LearnerConfig(ep_rule=20)
    result = run_reference(
        grid, config, episodes=0, rng=np.random.default_rng(5), rules=PAPER_RULES
    )
    assert result.reached_goal.all()
    assert (result.steps >= grid.shortest_path).all()
    assert (result.returns == 1000.0 + (result.steps - 1) * 1.0).all()


def test_greedy_path_follows_the_best_action_and_stops_on_a_loop():
    from rsrl.execution.runs import greedy_path

    q = np.zeros((3, 4))
    q[0, 3] = q[1, 3] = 1.0
    assert greedy_path(LINE, q) == [(0, 0), (1, 0), (2, 0)]
    q[1] = [0.0, 0.0, 2.0, 0.0]  # the middle sends the agent back: a loop
    assert greedy_path(LINE, q) == [(0, 0), (1, 0), (0, 0)]
    assert greedy_path(LINE, np.zeros((3, 4)), max_length=3) == [(0, 0), (0, 0)]  # up: blocked


def test_heuristic_init_is_minus_scale_times_the_distance_from_the_cell_each_action_reaches():
    config = LearnerConfig(method="heuristic-init", ep_rule=0, heuristic_scale=0.5)
    q = initial_q(LINE, config)  # S.G: distances 2, 1, 0; only right and left ever move
    np.testing.assert_array_equal(
        q,
        [
            [-1.0, -1.0, -1.0, -0.5],  # from S: blocked moves stay at distance 2
            [-0.5, -0.5, -1.0, 0.0],  # the middle: left back to S, right into the goal
            [0.0, 0.0, -0.5, 0.0],  # the goal's row is never used (terminal)
        ],
    )
    grid = parse_map("..G\n.#.\nS..\n")  # goal (2, 2), start (0, 0), wall (1, 1)
    q = initial_q(grid, config.with_changes(heuristic_scale=1.0))
    # From the start (distance 4): up reaches (0, 1) at 3, right (1, 0) at 3, others stay.
    np.testing.assert_array_equal(q[grid.start_state], [-3.0, -4.0, -4.0, -3.0])
    # From (1, 0) up is the wall: it stays at distance 3.
    np.testing.assert_array_equal(q[grid.state((1, 0))], [-3.0, -3.0, -4.0, -2.0])


def test_optimistic_init_and_the_other_methods_start_from_constants():
    config = LearnerConfig(method="optimistic-init", ep_rule=0, q_init=7.5)
    np.testing.assert_array_equal(initial_q(LINE, config), np.full((3, 4), 7.5))
    assert LearnerConfig(method="optimistic-init", ep_rule=0).q_init == 1000.0
    for method, ep_rule in (("rsrl", 3), ("qlearning", 0), ("random-trials", 3)):
        config = LearnerConfig(method=method, ep_rule=ep_rule)
        np.testing.assert_array_equal(initial_q(LINE, config), np.zeros((3, 4)))


def test_a_run_starts_from_the_methods_initial_q():
    config = LearnerConfig(method="optimistic-init", ep_rule=0, alpha=0.5, gamma=0.9, q_init=10.0)
    # All four tie at 10: draw 0.9 -> right to the middle; its best is 10: Q = 5 + 0.5*(-1 + 9).
    # Then right again (0.9) into the goal: Q = 5 + 0.5*1000.
    result = run_reference(LINE, config, episodes=1, rng=ScriptedRng([0.5, 0.9, 0.5, 0.9]))
    assert result.q[0, 3] == pytest.approx(5.0 + 0.5 * (-1.0 + 0.9 * 10.0))
    assert result.q[1, 3] == pytest.approx(5.0 + 500.0)
    assert result.q[0, 0] == 10.0
    # The start's untried moves keep their optimistic 10 > 9: the greedy route goes up, blocked.
    assert result.route_length == -1


def test_random_trials_take_uniform_actions_blocked_ones_included_with_the_rule_step_reward():
    config = LearnerConfig(method="random-trials", alpha=0.5, gamma=0.9, ep_rule=1)
    # One draw per step, action floor(4u): up (blocked, stays), right, right into the goal.
    # The rules given are not used by this method.
    result = run_reference(
        LINE, config, episodes=0, rng=ScriptedRng([0.1, 0.9, 0.9]), rules=lambda *_: None
    )
    assert list(result.steps) == [3] and list(result.returns) == [1.0 + 1.0 + 1000.0]
    expected = np.zeros((3, 4))
    expected[0, 0] = 0.5 * 1.0
    expected[0, 3] = 0.5 * 1.0
    expected[1, 3] = 0.5 * 1000.0
    np.testing.assert_array_equal(result.q, expected)


def test_a_memory_rule_is_reset_at_every_shallow_trial():
    # Tabu on S.G: the start's only free move is right, the middle's least visited is the goal.
    config = LearnerConfig(ep_rule=3, rules="tabu")
    result = run_reference(LINE, config, episodes=0, rng=ScriptedRng([]), rules=TABU_RULES)
    assert list(result.steps) == [2, 2, 2]
    assert TABU_RULES.rules[0].visits.size == 0  # the shared object was not touched


def test_greedy_route_length_counts_steps_to_the_goal_and_minus_one_otherwise():
    q = np.zeros((3, 4))
    q[0, 3] = q[1, 3] = 1.0
    assert greedy_route_length(LINE, q) == 2
    q[1] = [0.0, 0.0, 2.0, 0.0]  # the middle sends the agent back: a loop
    assert greedy_route_length(LINE, q) == -1
    assert greedy_route_length(LINE, np.zeros((3, 4))) == -1  # up first: blocked, stays
    q = np.zeros((3, 4))
    q[0] = [1.0, 1.0, 1.0, 1.0]  # ties: the first action (up), blocked
    assert greedy_route_length(LINE, q) == -1
    q[0, 3] = 1.0 + 1e-12
    q[1, 3] = 5.0
    assert greedy_route_length(LINE, q) == 2


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"method": "heuristic-init", "ep_rule": 4}, "ep_rule = 4 with method heuristic-init"),
        ({"method": "optimistic-init", "ep_rule": 1}, "ep_rule = 1 with method optimistic-init"),
        ({"method": "rsrl", "q_init": 5.0}, "q_init = 5 with method rsrl; allowed: 1000"),
        (
            {"method": "qlearning", "ep_rule": 0, "heuristic_scale": 2.0},
            "applies to method heuristic-init only",
        ),
        (
            {"method": "heuristic-init", "ep_rule": 0, "heuristic_scale": -1.0},
            "heuristic_scale = -1 is out of range; allowed: 0 <= heuristic_scale",
        ),
        (
            {"method": "random"},
            "method = 'random' is unknown; allowed: rsrl, qlearning, "
            "random-trials, heuristic-init, optimistic-init",
        ),
    ],
)
def test_method_parameters_are_checked(changes, message):
    with pytest.raises(ConfigError, match=message):
        LearnerConfig(**changes)


def test_random_trials_keep_a_trial_phase():
    assert LearnerConfig(method="random-trials", ep_rule=40).ep_rule == 40
