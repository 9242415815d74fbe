"""Hand-computed Q updates and the dynamics of the reference loop (paper Algorithm 3)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import ScriptedRng

from rsrl.config import LearnerConfig
from rsrl.grid import parse_map
from rsrl.reference import RuleError, epsilon_greedy, run_episode, run_reference
from rsrl.rules import PAPER_RULES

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
    from rsrl.runs import greedy_path

    q = np.zeros((3, 4))
    q[0, 3] = q[1, 3] = 1.0
    assert greedy_path(LINE, q) == [(0, 0), (1, 0), (2, 0)]
    q[1] = [0.0, 0.0, 2.0, 0.0]  # the middle sends the agent back: a loop
    assert greedy_path(LINE, q) == [(0, 0), (1, 0), (0, 0)]
    assert greedy_path(LINE, np.zeros((3, 4)), max_length=3) == [(0, 0), (0, 0)]  # up: blocked
