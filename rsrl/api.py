"""The Python front door: run a configuration or read results in one call.

``rsrl.run(map, ...)`` is ``rsrl run --map ...`` from Python: the same experiment, the same
cache under `data`, the same parallel runner, the same tidy table; ``rsrl.load(path)`` reads
one results file or a folder of them. Both give the episode rows, or (``table="runs"``,
``"curves"``) the run table or the learning curves derived from them once and stored beside
them (`rsrl.execution.derived`).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pandas as pd

from rsrl.execution import derived
from rsrl.execution.registry import single
from rsrl.execution.runner import Settings, run_experiments
from rsrl.execution.store import read_table
from rsrl.model.config import PROTOCOL, check_run_size
from rsrl.model.grid import Grid, load_map
from rsrl.model.rulespec import spec_of
from rsrl.paper import STUDY
from rsrl.paths import DATA_FOLDER


def run(
    map: str | Path | Grid,
    *,
    method: str = "rsrl",
    rules: str | Callable[..., Any] = "paper",
    seeds: int = PROTOCOL.seeds,
    episodes: int = PROTOCOL.episodes,
    root_seed: int = PROTOCOL.root_seed,
    jobs: int = 1,
    data: str | Path = DATA_FOLDER,
    name: str | None = None,
    backend: str = "loky",
    scheduler: str | None = None,
    force: bool = False,
    progress: bool | None = None,
    table: str = "episodes",
    **parameters: Any,
) -> pd.DataFrame:
    """Runs `seeds` of one configuration on `map`; the tidy episode table (one row per episode),
    or its run table or learning curves (`table`, as `load` takes it).

    `map` is a bundled name, a map file or a `Grid`. Parameters not given (``alpha=0.3``, ...)
    are the map's base ones, as with ``rsrl run --map``. `rules` is a built-in name, an import
    path ``module:attribute`` or a module-level rule function (its source is part of the cache
    key). Results are cached under `data` and written to ``data/NAME.parquet`` (default name
    ``MAP_METHOD``, or ``MAP_METHOD_LEARNER`` for a `learner` other than Q-learning); the rows
    equal those of the CLI for the same configuration and seeds, whatever `jobs` or `backend`.
    """
    _check_table(table)
    grid = map if isinstance(map, Grid) else load_map(map)
    learner = STUDY.base_config(grid.name, method).with_changes(rules=spec_of(rules), **parameters)
    check_run_size(seeds, episodes, learner.ep_rule)
    experiment = single(grid, learner, name)
    settings = Settings(
        seeds=seeds, episodes=episodes, root_seed=root_seed, jobs=jobs, out=Path(data),
        backend=backend, scheduler=scheduler, force=force, progress=progress,
    )  # fmt: skip
    (path,) = run_experiments([experiment], settings)
    return _read(path, table)


TABLES = ("episodes", "runs", "curves")
"""What `load` and `run` give: the episode rows, the run table
(`rsrl.statistics.summaries.run_convergence` of them) or the learning curves
(`summaries.learning_curves`, 95 % bootstrap bands of 2000 replicates)."""


def load(path: str | Path, table: str = "episodes") -> pd.DataFrame:
    """The `table` (one of `TABLES`) of a results file, or of every ``*.parquet`` in a folder,
    as one. The run table and the curves are read from where they were stored when the results
    were written (computed then, or now if they are missing or out of date)."""
    _check_table(table)
    path = Path(path)
    if path.is_dir():
        files = sorted(path.glob("*.parquet"))
        if not files:
            raise FileNotFoundError(f"{path}: no results files (*.parquet)")
        return pd.concat([_read(f, table) for f in files], ignore_index=True)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file or folder")
    return _read(path, table)


def _check_table(table: str) -> None:
    if table not in TABLES:
        raise ValueError(f"table = {table!r} is unknown; allowed: {', '.join(TABLES)}")


def _read(path: Path, table: str) -> pd.DataFrame:
    if table == "episodes":
        return read_table(path)
    return derived.runs(path) if table == "runs" else derived.curves(path)


def default_jobs() -> int:
    """Every core this process may use."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
