"""A unit of work, the chunk of runs a worker computes, and what a worker does with it.

A worker process imports this module and what it needs (the engine, the cache), and nothing
that builds or analyses tables: no pandas, pyarrow or statistics, whose imports would cost each
worker about a second before its first unit.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from rsrl.execution.cache import Cache
from rsrl.execution.runs import Chunk, run_chunk
from rsrl.model.config import LearnerConfig
from rsrl.model.grid import Grid
from rsrl.processes import bind_to_parent


@dataclass(frozen=True)
class Unit:
    """A chunk of runs of one distinct configuration: the grain of work and of the cache."""

    key: str
    grid: Grid
    learner: LearnerConfig
    seeds: range


def compute(
    unit: Unit,
    episodes: int,
    root_seed: int,
    cache_root: Path | None,
    parent: int | None,
    import_path: Sequence[str] = (),
) -> tuple[str, range, Chunk | None]:
    """Compute a unit: (its key, its seeds, its chunk). A worker that shares the disk stores the
    chunk in the cache under `cache_root` and hands back None in its place.

    That reply is a few hundred bytes, one write of the pipe back to the main process, which
    the system makes whole or not at all. A chunk is hundreds of kilobytes, written in many
    pieces as the main process reads them; a worker killed between two (the OOM killer, say)
    left loky's reader waiting for the rest for ever, and the run hung instead of saying that
    a worker died. The main process reads the chunk from the cache.

    A local worker first binds itself to the main process `parent`, so that it dies with it,
    and takes the main process's `import_path`: a worker started by an earlier run (loky keeps
    its pool) would not see a folder of rules added to ``sys.path`` since.
    """
    if parent is not None:
        bind_to_parent(parent)
        sys.path[:] = [*import_path, *(entry for entry in sys.path if entry not in import_path)]
    chunk = run_chunk(unit.grid, unit.learner, unit.seeds, episodes, root_seed)
    if cache_root is None:
        return unit.key, unit.seeds, chunk
    Cache(cache_root).save(unit.key, chunk, unit.learner)
    return unit.key, unit.seeds, None
