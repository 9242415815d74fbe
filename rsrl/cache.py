"""The result cache: a unit of work (a chunk of seeds of one configuration) stored by key.

A unit's key is a hash of everything that determines its result: the map's cells, start and
goal, the learner parameters (with the source hash of user rules), the root seed, the number of
learning episodes, the engine version and the versions of numpy (the random streams) and numba
(the compiled loop), so a cache is never reused across a change that could alter the numbers.
The seeds of a chunk are part of its file name. Files are written atomically and carry a digest
of their arrays (per episode, and the per-run route lengths), so a damaged file is detected,
reported and recomputed.
"""

from __future__ import annotations

import hashlib
import json
import sys
import zipfile
from pathlib import Path

import numba
import numpy as np

from rsrl.config import LearnerConfig
from rsrl.engine import ENGINE_VERSION
from rsrl.grid import Grid
from rsrl.rulespec import rules_identity
from rsrl.runs import OUTCOMES, RUN_OUTCOMES, Chunk
from rsrl.store import atomic_write


def unit_key(grid: Grid, learner: LearnerConfig, root_seed: int, episodes: int) -> str:
    """The cache key of a configuration's runs (without the seeds)."""
    identity = {
        "obstacles": hashlib.sha256(np.packbits(grid.obstacles).tobytes()).hexdigest(),
        "shape": list(grid.obstacles.shape),
        "start": list(grid.start),
        "goal": list(grid.goal),
        "learner": learner.to_dict(),
        "rules": rules_identity(learner.rules),
        "root_seed": root_seed,
        "episodes": episodes,
        "engine": ENGINE_VERSION,
        "numpy": np.__version__,
        "numba": numba.__version__,
    }
    return hashlib.sha256(json.dumps(identity, sort_keys=True).encode()).hexdigest()[:20]


ARRAYS = (*OUTCOMES, *RUN_OUTCOMES)


def _digest(arrays: dict[str, np.ndarray]) -> str:
    digest = hashlib.sha256()
    for name in ARRAYS:
        digest.update(np.ascontiguousarray(arrays[name]).tobytes())
    return digest.hexdigest()


class Cache:
    """Chunks on disk under `root/KEY/FIRST-END.npz`."""

    def __init__(self, root: Path) -> None:
        self.root = Path(root)

    def path(self, key: str, seeds: range) -> Path:
        return self.root / key / f"{seeds.start}-{seeds.stop}.npz"

    def save(self, key: str, chunk: Chunk) -> Path:
        arrays = {name: getattr(chunk, name) for name in ARRAYS}

        def write(temporary: Path) -> None:
            with temporary.open("wb") as handle:
                np.savez(handle, digest=np.array(_digest(arrays)), **arrays)

        return atomic_write(self.path(key, chunk.seeds), write)

    def load(self, key: str, seeds: range, episodes: int) -> Chunk | None:
        """The stored chunk, or None if absent; a damaged file is reported and removed."""
        path = self.path(key, seeds)
        if not path.exists():
            return None
        try:
            with np.load(path) as stored:
                arrays = {name: stored[name] for name in ARRAYS}
                digest = str(stored["digest"])
            shape_ok = all(arrays[n].shape == (len(seeds), episodes) for n in OUTCOMES) and all(
                arrays[n].shape == (len(seeds),) for n in RUN_OUTCOMES
            )
            if not shape_ok or digest != _digest(arrays):
                raise ValueError("digest or shape mismatch")
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as error:
            print(f"rsrl: cache file {path} is damaged ({error}); recomputing", file=sys.stderr)
            path.unlink(missing_ok=True)
            return None
        return Chunk(seeds=seeds, **arrays)
