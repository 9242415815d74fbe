"""What every learning loop shares: a run's random stream, its result, its start and its errors.

The reference loop (`rsrl.model.reference`) and the fast engine (`rsrl.model.engine`) both take
these from here, so neither depends on the other for its types.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rsrl.model.config import LearnerConfig
from rsrl.model.grid import Grid
from rsrl.model.rules import RANDOM_TRIALS, Rule, goal_distance

ENGINE_VERSION = "2"
"""Bump when a change alters any result of the loops (reference and engine) for some seed: it
is part of every cache key. Kept here, with what every loop shares, so that a key is made
without importing the compiler."""


def run_generator(root_seed: int, run: int) -> np.random.Generator:
    """The generator of run `run`: ``SeedSequence(root_seed, spawn_key=(run,))``."""
    return np.random.default_rng(np.random.SeedSequence(root_seed, spawn_key=(run,)))


class RuleError(RuntimeError):
    """A rule offered no valid action in a state it was asked about."""


class NumericError(ArithmeticError):
    """A Q-value or return that is not a finite number (an overflow the parameters allowed)."""


def check_finite(result: RunResult) -> None:
    """Refuse a run whose Q-tables or returns hold inf or NaN."""
    for name, values in (("Q-value", result.tables), ("return", result.returns)):
        if not np.isfinite(values).all():
            raise NumericError(
                f"a {name} became {values[~np.isfinite(values)].flat[0]}: the rewards overflow "
                "double precision; use smaller rewards, gamma or max_steps"
            )


@dataclass(frozen=True)
class RunResult:
    """Per-episode outcomes of one run (all `ep_rule + episodes` episodes), its final Q and the
    length of the final Q's greedy route (-1: it does not reach the goal).

    `tables` holds the learner's own tables, shape (k, states, 4): one, or Double Q-learning's
    two (A, B). `q` is the value estimate: the one table (a view of it), or the mean of the two,
    whose greedy actions are those of their sum, on which Double Q-learning acts.
    """

    steps: np.ndarray
    returns: np.ndarray
    reached_goal: np.ndarray
    truncated: np.ndarray
    q: np.ndarray
    tables: np.ndarray
    route_length: int = -1

    def record(self, index: int, outcome: tuple[int, float, bool, bool]) -> None:
        """Store episode `index`'s (steps, return, reached_goal, truncated)."""
        (
            self.steps[index],
            self.returns[index],
            self.reached_goal[index],
            self.truncated[index],
        ) = outcome


def new_result(n_episodes: int, q: np.ndarray, n_tables: int = 1) -> RunResult:
    """Zeroed output arrays for a run of `n_episodes` whose `n_tables` tables start as `q`."""
    tables = np.repeat(q[np.newaxis], n_tables, axis=0)
    return RunResult(
        steps=np.zeros(n_episodes, dtype=np.int64),
        returns=np.zeros(n_episodes, dtype=np.float64),
        reached_goal=np.zeros(n_episodes, dtype=bool),
        truncated=np.zeros(n_episodes, dtype=bool),
        q=tables[0],
        tables=tables,
    )


def table_count(config: LearnerConfig) -> int:
    """How many Q-tables the learner keeps: two for Double Q-learning, else one."""
    return 2 if config.learner == "double-q" else 1


def value_estimate(tables: np.ndarray) -> np.ndarray:
    """The Q estimate of a learner's tables: the one table, or the mean of Double Q's two."""
    return tables[0] if len(tables) == 1 else 0.5 * (tables[0] + tables[1])


def initial_q(grid: Grid, config: LearnerConfig) -> np.ndarray:
    """The Q-table a run of `config` starts from.

    heuristic-init: ``Q0(s, a) = -κ·d(s')`` with `s'` the cell that `a` reaches from `s` (`s`
    itself when the move is blocked), `d` the Manhattan distance to the goal and κ
    `config.heuristic_scale`; the greedy policy of Q0 heads for the goal. Starting from this
    table is equivalent to learning from zeros with rewards shaped by the potential of the
    state-action pair, which leaves the optimal policy unchanged. optimistic-init: every entry
    `config.q_init`. Every other method: zeros.
    """
    if config.method == "heuristic-init":
        distance = np.array([goal_distance(grid, s) for s in range(grid.n_states)], dtype=float)
        return -config.heuristic_scale * distance[grid.next_state]
    if config.method == "optimistic-init":
        return np.full((grid.n_states, 4), config.q_init, dtype=np.float64)
    return np.zeros((grid.n_states, 4), dtype=np.float64)


def trial_rules(config: LearnerConfig, rules: Rule) -> Rule:
    """The policy of the trial episodes: uniform random moves for random-trials, else `rules`."""
    return RANDOM_TRIALS if config.method == "random-trials" else rules
