"""Runs of one configuration over many seeds, as a tidy episode table (docs/semantics.md).

Run ``i`` draws from ``SeedSequence(root_seed, spawn_key=(i,))``: the same stream whichever
configuration, process or backend computes it (common random numbers across configurations).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from rsrl.model.config import FIELD_NAMES, PARAMETERS, PROTOCOL, LearnerConfig
from rsrl.model.grid import Cell, Grid, parse_map
from rsrl.model.learner import RunResult, run_generator
from rsrl.model.rules import Rule
from rsrl.model.rulespec import resolve_rules

if TYPE_CHECKING:  # imported where a table is built: a worker computes runs, never tables
    import pandas as pd
    import pyarrow as pa

Engine = Callable[[Grid, LearnerConfig, int, np.random.Generator, Rule], RunResult]

OUTCOME_COLUMNS: tuple[str, ...] = (
    "seed", "episode", "phase", "steps", "return", "reached_goal", "truncated", "shortest_path",
    "final_route_length",
)  # fmt: skip
EPISODE_COLUMNS: tuple[str, ...] = ("experiment", "config_id", "map", *PARAMETERS, *OUTCOME_COLUMNS)
"""Columns of an episode table, in order: the labels, every learner parameter (`PARAMETERS`),
then the outcomes of each episode, `shortest_path` (L* of the map, so that each table carries
what its analysis needs) and `final_route_length`: the length of the greedy route of the run's
final Q-table from the start (-1 when it does not reach the goal), the same on every row of
the run."""


@dataclass(frozen=True)
class Labels:
    """What names a configuration in its table: the experiment and the configuration id."""

    experiment: str
    config_id: str


OUTCOMES = ("steps", "returns", "reached_goal", "truncated")
"""The per-episode outcomes of a chunk, arrays of shape (runs, episodes)."""
RUN_OUTCOMES = ("route_length",)
"""The per-run outcomes of a chunk, arrays of shape (runs,)."""


@dataclass(frozen=True)
class Chunk:
    """Outcomes of consecutive runs `seeds`: per episode (`OUTCOMES`, shape (runs, episodes))
    and per run (`RUN_OUTCOMES`, shape (runs,): the final greedy route's length, -1 if it does
    not reach the goal)."""

    seeds: range
    steps: np.ndarray
    returns: np.ndarray
    reached_goal: np.ndarray
    truncated: np.ndarray
    route_length: np.ndarray

    @staticmethod
    def join(chunks: Sequence[Chunk]) -> Chunk:
        """Consecutive chunks as one."""
        return Chunk(
            seeds=range(chunks[0].seeds.start, chunks[-1].seeds.stop),
            **{
                name: np.concatenate([getattr(c, name) for c in chunks])
                for name in (*OUTCOMES, *RUN_OUTCOMES)
            },
        )


def run_chunk(
    grid: Grid,
    config: LearnerConfig,
    seeds: range,
    episodes: int,
    root_seed: int = PROTOCOL.root_seed,
    rules: Rule | None = None,
    engine: Engine | None = None,
) -> Chunk:
    """Runs `seeds` of `config` on `grid` (run i from `run_generator(root_seed, i)`).

    The rules are those `config.rules` names unless `rules` gives them; the engine is the
    compiled `rsrl.model.engine.run_fast` (numba loads with it) unless `engine` gives another.
    """
    if engine is None:
        from rsrl.model.engine import run_fast

        engine = run_fast
    rules = resolve_rules(config.rules) if rules is None else rules
    results = [engine(grid, config, episodes, run_generator(root_seed, i), rules) for i in seeds]
    shape = (len(seeds), config.ep_rule + episodes)
    return Chunk(
        seeds=seeds,
        **{name: np.array([getattr(r, name) for r in results]).reshape(shape) for name in OUTCOMES},
        route_length=np.array([r.route_length for r in results], dtype=np.int64),
    )


def episode_arrow(grid: Grid, config: LearnerConfig, chunk: Chunk, labels: Labels) -> pa.Table:
    """The tidy table of `chunk` as Arrow: a row per run and episode, columns `EPISODE_COLUMNS`.

    Built column by column in Arrow, text columns dictionary-encoded (one word each), which is
    much faster than a DataFrame of Python strings for the tens of millions of rows of a large
    sweep; parquet stores them dictionary-encoded and they read back as plain strings.
    """
    import pyarrow as pa

    numpy_types = {float: np.float64, int: np.int64}
    n_runs, n_episodes = chunk.steps.shape
    n_rows = n_runs * n_episodes
    episode = np.tile(np.arange(1, n_episodes + 1, dtype=np.int64), n_runs)
    seeds = np.arange(chunk.seeds.start, chunk.seeds.stop, dtype=np.int64)
    first = pa.array(np.zeros(n_rows, dtype=np.int8))

    def text(*values: str, codes: np.ndarray | None = None) -> pa.Array:
        # The codes index `values` by construction (0, or a flag), so Arrow's check of every
        # index, forty times the cost of the column itself, is skipped.
        indices = first if codes is None else pa.array(codes.astype(np.int8))
        return pa.DictionaryArray.from_arrays(indices, pa.array(values, pa.string()), safe=False)

    def constant(name: str) -> pa.Array:
        value = getattr(config, name)
        if PARAMETERS[name].kind is str:
            return text(value)
        return pa.array(np.full(n_rows, value, dtype=numpy_types[PARAMETERS[name].kind]))

    columns = {
        "experiment": text(labels.experiment),
        "config_id": text(labels.config_id),
        "map": text(grid.name),
        **{name: constant(name) for name in PARAMETERS},
        "seed": np.repeat(seeds, n_episodes),
        "episode": episode,
        "phase": text("learn", "rule", codes=episode <= config.ep_rule),
        "steps": chunk.steps.reshape(-1).astype(np.int64, copy=False),
        "return": chunk.returns.reshape(-1).astype(np.float64, copy=False),
        "reached_goal": chunk.reached_goal.reshape(-1).astype(bool, copy=False),
        "truncated": chunk.truncated.reshape(-1).astype(bool, copy=False),
        "shortest_path": np.full(n_rows, grid.shortest_path, dtype=np.int64),
        "final_route_length": np.repeat(chunk.route_length.astype(np.int64), n_episodes),
    }
    return pa.table({name: columns[name] for name in EPISODE_COLUMNS})


def episode_table(grid: Grid, config: LearnerConfig, chunk: Chunk, labels: Labels) -> pd.DataFrame:
    """`episode_arrow` as a pandas DataFrame (text columns as strings, as read from parquet)."""
    return as_read(episode_arrow(grid, config, chunk, labels))


def as_read(table: pa.Table) -> pd.DataFrame:
    """An episode table built in Arrow as pandas reads it back from its parquet file: the
    dictionary-encoded text columns as plain strings."""
    import pyarrow as pa

    plain = [pa.string() if pa.types.is_dictionary(f.type) else f.type for f in table.schema]
    return table.cast(
        pa.schema([pa.field(f.name, t) for f, t in zip(table.schema, plain, strict=True)])
    ).to_pandas()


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


@dataclass(frozen=True)
class Replay:
    """Run `run` of a stored configuration recomputed: its map, final Q and a consistency check."""

    grid: Grid
    q: np.ndarray
    matches: bool
    """True when every episode's steps and return equal the stored table's."""


def replay_run(table: pd.DataFrame, metadata: dict, config_id: str, run: int) -> Replay:
    """Recompute run `run` of `config_id` from a results file's table and metadata.

    The map, parameters, root seed and episodes all come from the metadata, so the replay is
    the stored run itself; `matches` confirms it episode for episode.
    """
    stored_config = metadata["configurations"][config_id]
    map_name = stored_config["map"]
    grid = parse_map(metadata["maps"][map_name], source=f"{map_name} (metadata)", name=map_name)
    config = LearnerConfig(**{k: v for k, v in stored_config.items() if k in FIELD_NAMES})
    rules = resolve_rules(config.rules)
    generator = run_generator(metadata["root_seed"], run)
    from rsrl.model.engine import run_fast

    result = run_fast(grid, config, metadata["episodes"], generator, rules)
    rows = table[(table["config_id"] == config_id) & (table["seed"] == run)].sort_values("episode")
    matches = np.array_equal(rows["steps"].to_numpy(), result.steps) and np.array_equal(
        rows["return"].to_numpy(), result.returns
    )
    return Replay(grid=grid, q=result.q, matches=bool(matches))
