"""The cache key changes with everything that can change a unit's numbers, and only with that."""

from __future__ import annotations

import numpy as np

from rsrl.execution import cache
from rsrl.execution.cache import unit_key
from rsrl.model.config import LearnerConfig
from rsrl.model.grid import load_map


def key(**changes: object) -> str:
    return unit_key(load_map("map_a"), LearnerConfig().with_changes(**changes), 0, 600)


def test_the_key_is_stable_and_depends_on_the_parameters():
    assert key() == key()
    assert len(key()) == 20
    assert key(alpha=0.5) != key()
    assert unit_key(load_map("map_a"), LearnerConfig(), 1, 600) != key()
    assert unit_key(load_map("map_b"), LearnerConfig(), 0, 600) != key()


def test_the_key_depends_on_numpy_and_numba_versions(monkeypatch):
    before = key()
    monkeypatch.setattr(np, "__version__", "0.0.0-other")
    with_other_numpy = key()
    monkeypatch.setattr(cache, "_numba_version", lambda: "0.0.0-other")  # as installed
    with_other_numba = key()
    assert len({before, with_other_numpy, with_other_numba}) == 3
    monkeypatch.undo()
    assert key() == before
