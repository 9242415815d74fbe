"""The Python front door: run a configuration or read results in one call.

``rsrl.run(map, ...)`` is ``rsrl run --map ...`` from Python: the same experiment, the same
cache under `data`, the same parallel runner, the same tidy table; ``rsrl.load(path)`` reads
one results file or a folder of them, verified as every reader verifies them. Both give the
episode rows, or (``table="runs"``, ``"curves"``) the run table or the learning curves derived
from them once and stored beside them (`rsrl.execution.derived`).

Both refuse bad input as the command line does, with the same checks and messages (the field,
the value, what is allowed), raised as `rsrl.InputError` (a `ValueError`): a table that is not
what rsrl wrote is its subclass `rsrl.VerifyError`.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pandas as pd

from rsrl.execution import derived
from rsrl.execution.registry import single
from rsrl.execution.runner import Settings, backend_problem, run_experiments
from rsrl.execution.store import read_table
from rsrl.execution.verify import verify_table
from rsrl.limits import (
    InputError,
    check_keys,
    check_name,
    check_output_folder,
    check_run_request,
)
from rsrl.model.config import FIELD_NAMES, PROTOCOL, check_run_size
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
    Bad input raises `rsrl.InputError` before anything is written, as the command line refuses
    it.
    """
    check_table(table)
    check_keys("parameter", parameters, LEARNER_PARAMETERS)
    check_run_size(seeds, episodes)
    check_run_request(root_seed=root_seed, jobs=jobs, backend=backend, scheduler=scheduler)
    problem = backend_problem(backend, scheduler)
    if problem is not None:
        raise InputError(problem, "backend")
    if name is not None:
        check_name("name", name)
    check_output_folder("data", Path(data))
    grid = map if isinstance(map, Grid) else load_map(map)
    learner = STUDY.base_config(grid.name, method).with_changes(rules=spec_of(rules), **parameters)
    check_run_size(seeds, episodes, learner.ep_rule)
    experiment = single(grid, learner, name)
    settings = Settings(
        seeds=int(seeds), episodes=int(episodes), root_seed=int(root_seed), jobs=int(jobs),
        out=Path(data), backend=backend, scheduler=scheduler, force=bool(force),
        progress=progress,
    )  # fmt: skip
    (path,) = run_experiments([experiment], settings)
    return _read(path, table)


LEARNER_PARAMETERS = tuple(name for name in FIELD_NAMES if name not in ("method", "rules"))
"""The learner parameters `run` takes as keywords (method and rules are arguments of their own)."""
TABLES = ("episodes", "runs", "curves")
"""What `load` and `run` give: the episode rows, the run table
(`rsrl.statistics.summaries.run_convergence` of them) or the learning curves
(`summaries.learning_curves`, 95 % bootstrap bands of 2000 replicates)."""


def load(path: str | Path, table: str = "episodes", *, verify: bool = True) -> pd.DataFrame:
    """The `table` (one of `TABLES`) of a results file, or of every ``*.parquet`` in a folder,
    as one. The run table and the curves are read from where they were stored when the results
    were written (computed then, or now if they are missing or out of date).

    Each table is verified first, as every reader verifies it
    (`rsrl.execution.verify.verify_table`): its bytes match the record written with it and it
    holds the experiment its file is named after, else `rsrl.VerifyError` names the file and
    what to run. ``verify=False`` reads a table as it is, damaged or not (its episode rows
    only: derived tables are made from verified tables alone).
    """
    check_table(table)
    if not verify and table != "episodes":
        raise InputError(f"verify = False reads episode rows only, not table = {table!r}", "verify")
    path = Path(path)
    if path.is_dir():
        files = sorted(path.glob("*.parquet"))
        if not files:
            raise FileNotFoundError(f"{path}: no results files (*.parquet)")
    elif path.is_file():
        files = [path]
    else:
        raise FileNotFoundError(f"{path}: no such file or folder")
    for file in files if verify else ():
        verify_table(file)
    frames = [_read(f, table) for f in files]
    return frames[0] if len(frames) == 1 else pd.concat(frames, ignore_index=True)


def check_table(table: str) -> None:
    """Refuse a `table` that is not one of `TABLES`."""
    if table not in TABLES:
        raise InputError(f"table = {table!r} is unknown; allowed: {', '.join(TABLES)}", "table")


def _read(path: Path, table: str) -> pd.DataFrame:
    if table == "episodes":
        return read_table(path)
    return derived.runs(path) if table == "runs" else derived.curves(path)


def default_jobs() -> int:
    """Every core this process may use."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
