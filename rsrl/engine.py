"""The fast engine: the loop of `rsrl.reference` compiled with numba, equal to it exactly.

The compiled loop draws from the same `numpy.random.Generator` (numba shares its bit
generator), in the same order, with the same arithmetic, so for one seed it returns the same
per-episode steps, returns and flags and the same final Q-table, bit for bit; the tests prove it.

Built-in rules run compiled. A user's own rule runs in Python for the shallow trials, after
which the learning phase continues compiled on the same Q-table and generator.
"""

from __future__ import annotations

import numba
import numpy as np

from rsrl.config import LearnerConfig
from rsrl.grid import Grid
from rsrl.reference import RuleError, RunResult, new_result, rule_action, run_episode
from rsrl.rules import PAPER_RULES, NoBacktrack, Rule, TowardsGoal, as_chain

ENGINE_VERSION = "1"
"""Bump when a change alters any result for some seed: it is part of every cache key."""

TOWARDS_GOAL = TowardsGoal.code
NO_BACKTRACK = NoBacktrack.code


@numba.njit(cache=True)
def _choose(k: int, rng: np.random.Generator) -> int:
    if k == 1:
        return 0
    return min(int(rng.random() * k), k - 1)


@numba.njit(cache=True)
def _rule_action(codes, next_state, blocked_count, width, goal_x, goal_y, state, prev, rng):
    for code in codes:
        if code == TOWARDS_GOAL:
            if blocked_count[state] != 0:
                continue
            dx = goal_x - state % width
            dy = goal_y - state // width
            x_move = 3 if dx > 0 else 2
            y_move = 0 if dy > 0 else 1
            if abs(dx) > abs(dy):
                return x_move
            if abs(dy) > abs(dx):
                return y_move
            return y_move if _choose(2, rng) == 0 else x_move
        if code == NO_BACKTRACK:
            n_free = 0
            only = -1
            for a in range(4):
                if next_state[state, a] != state:
                    n_free += 1
                    only = a
            if n_free == 1:
                return only
            n_options = 0
            options = np.empty(4, dtype=np.int64)
            for a in range(4):
                following = next_state[state, a]
                if following != state and following != prev:
                    options[n_options] = a
                    n_options += 1
            if n_options > 0:
                return options[_choose(n_options, rng)]
    return -1


@numba.njit(cache=True)
def _run_episodes(
    next_state, blocked_count, width, start, goal, codes,
    first, last, ep_rule, alpha, epsilon, gamma, r_goal, r_rule_step, r_learn_step, max_steps,
    rng, q, steps_out, returns_out, reached_out, truncated_out,
):  # fmt: skip
    """Episodes `first` to `last - 1` (index < ep_rule: shallow trial); -1, or a rule-less state."""
    goal_x = goal % width
    goal_y = goal // width
    ties = np.empty(4, dtype=np.int64)
    for index in range(first, last):
        shallow = index < ep_rule
        step_reward = r_rule_step if shallow else r_learn_step
        state = start
        prev = -1
        steps = 0
        total = 0.0
        while True:
            if shallow:
                action = _rule_action(
                    codes, next_state, blocked_count, width, goal_x, goal_y, state, prev, rng
                )
                if action < 0:
                    return state
            elif rng.random() < epsilon:
                action = _choose(4, rng)
            else:
                best = max(max(q[state, 0], q[state, 1]), max(q[state, 2], q[state, 3]))
                n_ties = 0
                for a in range(4):
                    if q[state, a] == best:
                        ties[n_ties] = a
                        n_ties += 1
                action = ties[_choose(n_ties, rng)]
            following = next_state[state, action]
            steps += 1
            terminal = following == goal
            if terminal:
                reward = r_goal
                future = 0.0
            else:
                reward = step_reward
                future = max(
                    max(q[following, 0], q[following, 1]), max(q[following, 2], q[following, 3])
                )
            q[state, action] = (1.0 - alpha) * q[state, action] + alpha * (reward + gamma * future)
            total += reward
            prev = state
            state = following
            if terminal or steps >= max_steps:
                break
        steps_out[index] = steps
        returns_out[index] = total
        reached_out[index] = terminal
        truncated_out[index] = not terminal
    return -1


@numba.njit(cache=True)
def _rule_walks(next_state, blocked_count, width, start, goal, codes, n_walks, max_steps, rng):
    """Steps of `n_walks` rule-only walks, `max_steps + 1` if unfinished; and a failing state."""
    goal_x = goal % width
    goal_y = goal // width
    lengths = np.empty(n_walks, dtype=np.int64)
    for walk in range(n_walks):
        state = start
        prev = -1
        steps = 0
        while state != goal and steps <= max_steps:
            action = _rule_action(
                codes, next_state, blocked_count, width, goal_x, goal_y, state, prev, rng
            )
            if action < 0:
                return lengths, state
            prev = state
            state = next_state[state, action]
            steps += 1
        lengths[walk] = steps
    return lengths, -1


def run_fast(
    grid: Grid,
    config: LearnerConfig,
    episodes: int,
    rng: np.random.Generator,
    rules: Rule = PAPER_RULES,
) -> RunResult:
    """One run, as `rsrl.reference.run_reference`, on the compiled loop."""
    n_episodes = config.ep_rule + episodes
    result = new_result(n_episodes, grid.n_states)
    codes = as_chain(rules).codes()
    first = 0
    if codes is None:
        for index in range(config.ep_rule):
            result.record(index, run_episode(grid, config, result.q, rng, rules))
        first, codes = config.ep_rule, ()
    failed_state = _run_episodes(
        grid.next_state, grid.blocked_count, grid.width, grid.start_state, grid.goal_state,
        np.asarray(codes, dtype=np.int64), first, n_episodes, config.ep_rule,
        config.alpha, config.epsilon, config.gamma, config.r_goal, config.r_rule_step,
        config.r_learn_step, config.max_steps, rng,
        result.q, result.steps, result.returns, result.reached_goal, result.truncated,
    )  # fmt: skip
    if failed_state >= 0:
        _no_rule_applies(grid, failed_state)
    return result


def rule_walk_lengths(
    grid: Grid,
    rng: np.random.Generator,
    n_walks: int = 1000,
    max_steps: int | None = None,
    rules: Rule = PAPER_RULES,
) -> np.ndarray:
    """Steps that rule-only walks (no learning) take from start to goal.

    A walk still short of the goal after `max_steps` (default 100·L*) counts as
    ``max_steps + 1``. These are the map statistics of docs/semantics.md.
    """
    cap = 100 * grid.shortest_path if max_steps is None else max_steps
    codes = as_chain(rules).codes()
    if codes is None:
        return _python_walks(grid, rng, n_walks, cap, rules)
    lengths, failed_state = _rule_walks(
        grid.next_state, grid.blocked_count, grid.width, grid.start_state, grid.goal_state,
        np.asarray(codes, dtype=np.int64), n_walks, cap, rng,
    )  # fmt: skip
    if failed_state >= 0:
        _no_rule_applies(grid, failed_state)
    return lengths


def _python_walks(
    grid: Grid, rng: np.random.Generator, n_walks: int, cap: int, rules: Rule
) -> np.ndarray:
    lengths = np.empty(n_walks, dtype=np.int64)
    for walk in range(n_walks):
        state, prev, steps = grid.start_state, -1, 0
        while state != grid.goal_state and steps <= cap:
            action = rule_action(rules, grid, state, prev, rng)
            prev, state = state, int(grid.next_state[state, action])
            steps += 1
        lengths[walk] = steps
    return lengths


def _no_rule_applies(grid: Grid, state: int) -> None:
    raise RuleError(f"no rule gives an action in cell {grid.cell(state)}")
