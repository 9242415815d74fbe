"""Shared fixtures: tiny maps small enough to reason about by hand, and the small sweeps
the runner, reliability and fault tests run on a room of their own."""

from __future__ import annotations

import fcntl
import os
import signal
import tempfile
from pathlib import Path

import numpy as np
import pytest

from rsrl.execution.registry import select
from rsrl.execution.runner import Settings, run_experiments
from rsrl.model.grid import Grid, parse_map
from rsrl.paper import STUDY

# A suite started in the background by a shell (`make test &`) inherits SIGINT ignored, and
# so would every command it starts: the interrupt tests send SIGINT as a terminal's Ctrl-C does,
# to processes that take it the default way. Set here, the Python handler reaches each worker's
# tests, and its children start with the default disposition (a handler is reset at exec).
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

# The memo of parsed modules (`rsrl.execution.sources.memo_folder`) goes to a folder of the
# suite's own, not to the user's cache; it is keyed by content, so runs may share it.
os.environ.setdefault("RSRL_CACHE", str(Path(tempfile.gettempdir()) / f"rsrl-tests-{os.getuid()}"))

TINY_MAPS = {
    # A 1x2 strip: the start is a dead end whose only move enters the goal.
    "strip": "SG\n",
    # A corridor with a pocket above its middle cell.
    "corridor": "#.##\nS..G\n",
    # Open space in the middle of a 5x5 room.
    "room": ".....\n.....\nS....\n.....\n....G\n",
    # Walls and a detour.
    "detour": "S....#....\n..##.#.##.\n...#......\n.#...##.#.\n....#....G\n",
}


@pytest.fixture(params=sorted(TINY_MAPS))
def tiny_grid(request: pytest.FixtureRequest) -> Grid:
    return parse_map(TINY_MAPS[request.param], source=f"{request.param}.txt")


class ScriptedRng:
    """A stand-in generator whose `random()` returns a script, to hand-compute a run."""

    def __init__(self, values: list[float]) -> None:
        self.values = list(values)

    def random(self) -> float:
        if not self.values:
            raise AssertionError("the run drew more numbers than scripted")
        return self.values.pop(0)


def generator(seed: int = 0) -> np.random.Generator:
    return np.random.default_rng(seed)


ROOM = "S......\n.##.#..\n.#...#.\n...#..G\n"
"""A 7×4 room with walls, the map (`room.txt`) of the small sweeps written by `write_sweep`."""


def write_sweep(folder: Path, registry: str) -> Path:
    """`folder/sweep.toml` holding the registry text `registry`, beside the room it runs on."""
    (folder / "room.txt").write_text(ROOM)
    path = folder / "sweep.toml"
    path.write_text(registry)
    return path


@pytest.fixture(scope="session")
def paper_data(tmp_path_factory: pytest.TempPathFactory, worker_id: str) -> Path:
    """Every experiment of the paper's study at a tiny protocol (4 runs of 30 learning episodes,
    the families' own seed counts overridden), computed once per test run: the first of the
    xdist workers to ask computes it under a lock, in the folder they share, and the others
    wait for it. Read it; a test that writes copies it first."""
    shared = tmp_path_factory.getbasetemp()
    if worker_id != "master":  # each worker's base folder sits in the run's common one
        shared = shared.parent
    data, done = shared / "paper_data", shared / "paper_data.done"
    with (shared / "paper_data.lock").open("w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not done.exists():
            settings = Settings(seeds=4, episodes=30, root_seed=0, jobs=2, out=data,
                                override_seeds=True)  # fmt: skip
            run_experiments(select(STUDY.registry(), ["all"]), settings)
            done.touch()
    return data
