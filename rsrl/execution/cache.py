"""The result cache: a unit of work (a chunk of seeds of one configuration) stored by key.

A unit's key is a hash of everything that determines its result: the map's cells, start and
goal, the learner parameters (with the source hash of user rules), the root seed, the number of
learning episodes, the engine version and the versions of numpy (the random streams) and numba
(the compiled loop), so a cache is never reused across a change that could alter the numbers.
The seeds of a chunk are part of its file name. Files are written atomically and carry a digest
of their arrays (per episode, and the per-run route lengths) and a label of what they hold, so
a damaged or misplaced file is detected, reported and recomputed.
"""

from __future__ import annotations

import hashlib
import json
import sys
import zipfile
from functools import cache
from importlib.metadata import version
from pathlib import Path

import numpy as np

from rsrl.execution.runs import OUTCOMES, RUN_OUTCOMES, Chunk
from rsrl.files import atomic_write
from rsrl.model.config import LearnerConfig
from rsrl.model.grid import Grid
from rsrl.model.learner import ENGINE_VERSION
from rsrl.model.rulespec import rules_identity


@cache
def _numba_version() -> str:
    """The installed compiler's version, read without importing it."""
    return version("numba")


def unit_key(grid: Grid, learner: LearnerConfig, root_seed: int, episodes: int) -> str:
    """The cache key of a configuration's runs (without the seeds)."""
    identity = {
        "obstacles": hashlib.sha256(np.packbits(grid.obstacles).tobytes()).hexdigest(),
        "shape": list(grid.obstacles.shape),
        "start": list(grid.start),
        "goal": list(grid.goal),
        "learner": learner.identity(),
        "rules": rules_identity(learner.rules),
        "root_seed": root_seed,
        "episodes": episodes,
        "engine": ENGINE_VERSION,
        "numpy": np.__version__,
        "numba": _numba_version(),
    }
    return hashlib.sha256(json.dumps(identity, sort_keys=True).encode()).hexdigest()[:20]


CACHE_FORMAT = 2
"""Version of the unit file layout; a file of another version is recomputed."""
ARRAYS = (*OUTCOMES, *RUN_OUTCOMES)
DTYPES = {
    "steps": "<i8", "returns": "<f8", "reached_goal": "|b1", "truncated": "|b1",
    "route_length": "<i8",
}  # fmt: skip
"""The stored dtype of each array."""
MAX_LABEL_BYTES = 1 << 16
"""Largest label (identity and digest) member read from a unit file."""


HEADER_READERS = {
    (1, 0): np.lib.format.read_array_header_1_0,
    (2, 0): np.lib.format.read_array_header_2_0,
}


class CacheError(ValueError):
    """A unit file that is damaged or not the unit asked for."""


def _digest(arrays: dict[str, np.ndarray]) -> str:
    digest = hashlib.sha256()
    for name in ARRAYS:
        digest.update(np.ascontiguousarray(arrays[name]).tobytes())
    return digest.hexdigest()


def unit_label(key: str, seeds: range, n_episodes: int, learner: LearnerConfig) -> str:
    """What a unit file must say it is: its key, seeds, episodes and parameters, as JSON."""
    label = {
        "format": CACHE_FORMAT,
        "key": key,
        "seeds": [seeds.start, seeds.stop],
        "episodes": n_episodes,
        "learner": learner.identity(),
    }
    return json.dumps(label, sort_keys=True)


class Cache:
    """Chunks on disk under `root/KEY/FIRST-END.npz`, each proving what it holds.

    A unit file carries its label (`unit_label`) and a digest of its arrays. Loading checks the
    file's size and every array header before reading an array, so a damaged header cannot
    make it allocate more than the unit needs, then the digest and the label: a file copied or
    renamed into another unit's place is rejected like a damaged one.
    """

    def __init__(self, root: Path) -> None:
        self.root = Path(root)

    def path(self, key: str, seeds: range) -> Path:
        return self.root / key / f"{seeds.start}-{seeds.stop}.npz"

    def save(self, key: str, chunk: Chunk, learner: LearnerConfig) -> Path:
        arrays = {name: getattr(chunk, name) for name in ARRAYS}
        n_episodes = chunk.steps.shape[1]
        label = unit_label(key, chunk.seeds, n_episodes, learner)

        def write(temporary: Path) -> None:
            with temporary.open("wb") as handle:
                np.savez(handle, digest=np.array(_digest(arrays)), label=np.array(label), **arrays)

        return atomic_write(self.path(key, chunk.seeds), write)

    def load(self, key: str, seeds: range, n_episodes: int, learner: LearnerConfig) -> Chunk | None:
        """The stored chunk, or None if absent; a damaged or misplaced file is reported, removed."""
        path = self.path(key, seeds)
        if not path.exists():
            return None
        try:
            arrays, label, digest = _read_unit(path, len(seeds), n_episodes)
            if digest != _digest(arrays):
                raise CacheError("its arrays do not match their digest")
            if label != unit_label(key, seeds, n_episodes, learner):
                raise CacheError(f"it holds another unit ({_describe(label)})")
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as error:
            print(f"rsrl: cache file {path} is damaged ({error}); recomputing", file=sys.stderr)
            path.unlink(missing_ok=True)
            return None
        return Chunk(seeds=seeds, **arrays)


def _read_unit(path: Path, runs: int, episodes: int) -> tuple[dict[str, np.ndarray], str, str]:
    """The arrays, label and digest of a unit file, reading no more than such a unit holds."""
    shapes = {name: (runs, episodes) for name in OUTCOMES} | {n: (runs,) for n in RUN_OUTCOMES}
    expected = {name: np.dtype(DTYPES[name]) for name in ARRAYS}
    limit = sum(int(np.prod(shapes[n])) * d.itemsize for n, d in expected.items())
    limit += 4 * MAX_LABEL_BYTES
    if path.stat().st_size > limit:
        raise CacheError(f"{path.stat().st_size:,} bytes where a unit takes at most {limit:,}")
    with zipfile.ZipFile(path) as archive:
        arrays = {n: _read_member(archive, n, shapes[n], d) for n, d in expected.items()}
        label = str(_read_member(archive, "label", (), None))
        digest = str(_read_member(archive, "digest", (), None))
    return arrays, label, digest


def _read_member(
    archive: zipfile.ZipFile, name: str, shape: tuple[int, ...], dtype: np.dtype | None
) -> np.ndarray:
    """Member `name`.npy, refused unless its header says `shape` and `dtype` (text if None)."""
    info = archive.getinfo(f"{name}.npy")
    with archive.open(info) as handle:
        version = np.lib.format.read_magic(handle)
        if version not in HEADER_READERS:
            raise CacheError(f"{name} has an unknown array format {version}")
        stored_shape, fortran, stored_dtype = HEADER_READERS[version](handle)
        if tuple(stored_shape) != shape or fortran:
            raise CacheError(f"{name} has shape {tuple(stored_shape)}; expected {shape}")
        text = dtype is None and stored_dtype.kind == "U"
        if not text and stored_dtype != dtype:
            raise CacheError(f"{name} has dtype {stored_dtype}; expected {dtype}")
        if text and stored_dtype.itemsize > MAX_LABEL_BYTES:
            raise CacheError(f"{name} is {stored_dtype.itemsize:,} bytes long")
        # The data follow the header just read: numpy's read_array would open the member and
        # parse its header a second time, half of reading a unit.
        array = np.empty(shape, dtype=stored_dtype)
        data = handle.read(array.nbytes)
        if len(data) != array.nbytes:
            raise CacheError(f"{name} holds {len(data):,} bytes of its {array.nbytes:,}")
        array.reshape(-1).view(np.uint8)[:] = np.frombuffer(data, dtype=np.uint8)
        return array


def _describe(label: str) -> str:
    try:
        stored = json.loads(label)
        low, high = stored["seeds"]
        return f"key {stored['key']}, seeds {low}-{high}"
    except (ValueError, KeyError, TypeError):
        return "an unreadable label"
