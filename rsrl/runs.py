"""Runs of one configuration over many seeds, as a tidy episode table (SPEC §3).

Run ``i`` draws from ``SeedSequence(root_seed, spawn_key=(i,))``: the same stream whichever
configuration, process or backend computes it (common random numbers across configurations).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np
import pandas as pd

from rsrl.config import LearnerConfig
from rsrl.engine import run_fast
from rsrl.grid import Cell, Grid
from rsrl.reference import RunResult
from rsrl.rules import PAPER_RULES, Rule

DEFAULT_ROOT_SEED = 0
Engine = Callable[[Grid, LearnerConfig, int, np.random.Generator, Rule], RunResult]

EPISODE_COLUMNS: tuple[str, ...] = (
    "experiment", "config_id", "map", "method", "alpha", "epsilon", "gamma", "ep_rule", "r_goal",
    "r_rule_step", "r_learn_step", "max_steps", "seed", "episode", "phase", "steps", "return",
    "reached_goal", "truncated", "shortest_path",
)  # fmt: skip
"""Columns of an episode table, in order: SPEC §3's plus `config_id`, `max_steps` and
`shortest_path` (L* of the map, so that each table carries what its analysis needs)."""


def run_generator(root_seed: int, run: int) -> np.random.Generator:
    """The generator of run `run`: ``SeedSequence(root_seed, spawn_key=(run,))``."""
    return np.random.default_rng(np.random.SeedSequence(root_seed, spawn_key=(run,)))


@dataclass(frozen=True)
class Labels:
    """What names a configuration in its table: the experiment and the configuration id."""

    experiment: str
    config_id: str


def run_seeds(
    grid: Grid,
    config: LearnerConfig,
    seeds: Iterable[int],
    episodes: int,
    root_seed: int = DEFAULT_ROOT_SEED,
    rules: Rule = PAPER_RULES,
    engine: Engine = run_fast,
) -> list[RunResult]:
    """One `RunResult` per seed (run index) in `seeds`."""
    return [engine(grid, config, episodes, run_generator(root_seed, i), rules) for i in seeds]


def episode_table(
    grid: Grid,
    config: LearnerConfig,
    seeds: Iterable[int],
    results: list[RunResult],
    labels: Labels,
) -> pd.DataFrame:
    """The tidy table of `results` (one per seed in `seeds`): a row per run and episode."""
    seeds = list(seeds)
    n_episodes = len(results[0].steps) if results else 0
    n_rows = len(seeds) * n_episodes
    episode = np.tile(np.arange(1, n_episodes + 1, dtype=np.int64), len(seeds))
    phase = np.where(episode <= config.ep_rule, "rule", "learn")
    columns: dict[str, object] = {
        "experiment": np.full(n_rows, labels.experiment, dtype=object),
        "config_id": np.full(n_rows, labels.config_id, dtype=object),
        "map": np.full(n_rows, grid.name, dtype=object),
        "method": np.full(n_rows, config.method, dtype=object),
        "alpha": np.full(n_rows, config.alpha),
        "epsilon": np.full(n_rows, config.epsilon),
        "gamma": np.full(n_rows, config.gamma),
        "ep_rule": np.full(n_rows, config.ep_rule, dtype=np.int64),
        "r_goal": np.full(n_rows, config.r_goal),
        "r_rule_step": np.full(n_rows, config.r_rule_step),
        "r_learn_step": np.full(n_rows, config.r_learn_step),
        "max_steps": np.full(n_rows, config.max_steps, dtype=np.int64),
        "seed": np.repeat(np.asarray(seeds, dtype=np.int64), n_episodes),
        "episode": episode,
        "phase": phase.astype(object),
        "steps": _concat([r.steps for r in results], np.int64),
        "return": _concat([r.returns for r in results], np.float64),
        "reached_goal": _concat([r.reached_goal for r in results], bool),
        "truncated": _concat([r.truncated for r in results], bool),
        "shortest_path": np.full(n_rows, grid.shortest_path, dtype=np.int64),
    }
    return pd.DataFrame(columns, columns=list(EPISODE_COLUMNS))


def _concat(arrays: list[np.ndarray], dtype: type) -> np.ndarray:
    return np.concatenate(arrays).astype(dtype) if arrays else np.empty(0, dtype=dtype)


def greedy_path(grid: Grid, q: np.ndarray, max_length: int | None = None) -> list[Cell]:
    """The path of the greedy policy of `q` from the start (ties: the first action in order).

    Stops at the goal, on a revisited cell (a loop), or after `max_length` steps
    (default: the number of states).
    """
    limit = grid.n_states if max_length is None else max_length
    state = grid.start_state
    path, seen = [grid.cell(state)], {state}
    while state != grid.goal_state and len(path) <= limit:
        state = int(grid.next_state[state, int(np.argmax(q[state]))])
        path.append(grid.cell(state))
        if state in seen:
            break
        seen.add(state)
    return path
