"""One run followed cell by cell through its shallow trials, and a handful of runs in memory.

`trace_run` recomputes a run with the rules wrapped in a recorder: the engine runs rules that
carry no built-in code through the reference loop (`rsrl.model.engine.run_fast`), which draws
exactly as the compiled rules do, so the run traced is the run itself (its step counts and
final Q-table equal those of an untraced run from the same stream). It gives each shallow
trial's path, the visits of all of them per cell, and the greedy route of the final Q-table.
`sample_runs` is a small experiment kept in memory (no cache, no file) for exploring.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from rsrl.execution.runs import Labels, episode_table, greedy_path, run_chunk
from rsrl.model.config import FIELD_NAMES, PROTOCOL, LearnerConfig
from rsrl.model.engine import run_fast
from rsrl.model.grid import Cell, Grid, parse_map
from rsrl.model.learner import RunResult, run_generator, trial_rules
from rsrl.model.rules import Rule, observe, start_episode
from rsrl.model.rulespec import resolve_rules


@dataclass
class _Recorder:
    """A rule that asks `rule` and records where the agent goes, a path per episode.

    Copied for a run (rules with memory are), it copies `rule` and keeps the same `paths`.
    """

    rule: Rule
    paths: list[list[int]] = field(default_factory=list)

    def reset(self, grid: Grid) -> None:
        self.paths.append([grid.start_state])
        start_episode(self.rule, grid)

    def observe(self, state: int, action: int, next_state: int) -> None:
        self.paths[-1].append(next_state)
        observe(self.rule, state, action, next_state)

    def __call__(self, grid: Grid, state: int, prev: int, rng: np.random.Generator) -> int | None:
        return self.rule(grid, state, prev, rng)

    def __deepcopy__(self, memo: dict[int, Any]) -> _Recorder:
        return _Recorder(copy.deepcopy(self.rule, memo), self.paths)


@dataclass(frozen=True)
class RunTrace:
    """What one run did: its shallow trials' paths, their visits per cell, its final route."""

    grid: Grid
    paths: tuple[tuple[Cell, ...], ...]
    """Each shallow trial's cells (x, y) in order, from the start."""
    visits: np.ndarray
    """``visits[y, x]``: how often the shallow trials entered or started in cell (x, y)."""
    route: tuple[Cell, ...]
    """The greedy route of the final Q-table from the start (`rsrl.execution.runs.greedy_path`)."""
    result: RunResult
    """The run's outcomes, as an untraced run gives them."""


def trace_run(
    grid: Grid,
    config: LearnerConfig,
    episodes: int,
    generator: np.random.Generator,
    rules: Rule | None = None,
) -> RunTrace:
    """Run `config` on `grid` for `episodes` learning episodes from `generator`, recording its
    shallow trials; `rules` default to those `config.rules` names.

    A random-trials run is traced as the RSRL run with the random walk as its rules, which is
    the same run (both learn from zeros after their trials).
    """
    chosen = trial_rules(config, resolve_rules(config.rules) if rules is None else rules)
    recorder = _Recorder(chosen)
    traced = config.with_changes(method="rsrl") if config.method == "random-trials" else config
    result = run_fast(grid, traced, episodes, generator, recorder)
    visits = np.zeros((grid.height, grid.width), dtype=np.int64)
    cells = []
    for path in recorder.paths:
        states = np.asarray(path, dtype=np.int64)
        np.add.at(visits, (states // grid.width, states % grid.width), 1)
        cells.append(tuple(grid.cell(int(s)) for s in path))
    return RunTrace(grid, tuple(cells), visits, tuple(greedy_path(grid, result.q)), result)


def trace_stored_run(
    table: pd.DataFrame, metadata: dict, config_id: str, run: int
) -> tuple[RunTrace, bool]:
    """Run `run` of a stored configuration traced (map, parameters, root seed and episodes from
    the results file's metadata), and whether its every episode's steps and return equal the
    stored table's (`rsrl.execution.runs.replay_run` checks the same way)."""
    stored = metadata["configurations"][config_id]
    name = stored["map"]
    grid = parse_map(metadata["maps"][name], source=f"{name} (metadata)", name=name)
    config = LearnerConfig(**{k: v for k, v in stored.items() if k in FIELD_NAMES})
    trace = trace_run(grid, config, metadata["episodes"], run_generator(metadata["root_seed"], run))
    rows = table[(table["config_id"] == config_id) & (table["seed"] == run)].sort_values("episode")
    matches = np.array_equal(rows["steps"].to_numpy(), trace.result.steps) and np.array_equal(
        rows["return"].to_numpy(), trace.result.returns
    )
    return trace, bool(matches)


def sample_runs(
    grid: Grid,
    config: LearnerConfig,
    seeds: int,
    episodes: int,
    root_seed: int = PROTOCOL.root_seed,
    rules: Rule | None = None,
    name: str = "explore",
) -> pd.DataFrame:
    """The episode table of `seeds` runs of `config` on `grid`, computed in memory (run i from
    `run_generator(root_seed, i)`, as every run of the package), for exploring."""
    chunk = run_chunk(grid, config, range(seeds), episodes, root_seed, rules)
    return episode_table(grid, config, chunk, Labels(name, f"{name}/{grid.name}"))
