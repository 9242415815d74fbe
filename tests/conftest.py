"""Shared fixtures: tiny maps small enough to reason about by hand."""

from __future__ import annotations

import numpy as np
import pytest

from rsrl.model.grid import Grid, parse_map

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
