"""Run configurations over seeds, in parallel with joblib, into parquet files."""

from __future__ import annotations

import itertools
from pathlib import Path

import pandas as pd
from joblib import Parallel, delayed

from rsrl.config import LearnerConfig
from rsrl.grid import Grid
from rsrl.provenance import provenance
from rsrl.runs import Labels, episode_table, run_seeds
from rsrl.store import write_table


def seed_chunks(n_seeds: int, n_chunks: int) -> list[range]:
    """`range(n_seeds)` cut into at most `n_chunks` contiguous, near-equal, non-empty pieces."""
    n_chunks = max(1, min(n_chunks, n_seeds))
    bounds = [n_seeds * k // n_chunks for k in range(n_chunks + 1)]
    return [range(lo, hi) for lo, hi in itertools.pairwise(bounds)]


def _chunk_table(
    grid: Grid, config: LearnerConfig, seeds: range, episodes: int, root_seed: int, labels: Labels
) -> pd.DataFrame:
    results = run_seeds(grid, config, seeds, episodes, root_seed)
    return episode_table(grid, config, seeds, results, labels)


def run_configuration(
    grid: Grid,
    config: LearnerConfig,
    seeds: int,
    episodes: int,
    root_seed: int,
    jobs: int,
    labels: Labels,
    out: Path,
) -> Path:
    """Run `seeds` runs of `config` on `grid` with `jobs` processes and write the table to `out`."""
    chunks = seed_chunks(seeds, jobs)
    if jobs == 1:
        tables = [_chunk_table(grid, config, c, episodes, root_seed, labels) for c in chunks]
    else:
        tables = Parallel(n_jobs=jobs)(
            delayed(_chunk_table)(grid, config, c, episodes, root_seed, labels) for c in chunks
        )
    frame = pd.concat(tables, ignore_index=True)
    metadata = {
        "configurations": {labels.config_id: {"map": grid.name, **config.to_dict()}},
        "maps": {grid.name: grid.text},
        "root_seed": root_seed,
        "seeds": seeds,
        "episodes": episodes,
        **provenance(),
    }
    return write_table(frame, out, metadata)
