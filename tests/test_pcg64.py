"""The compiled loop's own PCG64: numpy's draws and state, bit for bit, and other bit
generators drawn from as numba does."""

from __future__ import annotations

import numba
import numpy as np
import pytest

from rsrl.model import engine
from rsrl.model.config import LearnerConfig
from rsrl.model.engine import rule_walk_lengths, run_fast
from rsrl.model.grid import load_map
from rsrl.model.learner import run_generator
from rsrl.model.pcg64 import compiled_source, give_back, uniform
from rsrl.model.reference import run_reference
from rsrl.model.rules import PAPER_RULES


@numba.njit
def _draws(source, n):
    out = np.empty(n)
    for i in range(n):
        out[i] = uniform(source)
    return out


@pytest.mark.parametrize("seed", [0, 7, 2**63 + 5])
def test_compiled_draws_and_the_state_given_back_are_numpys(seed):
    ours, theirs = run_generator(seed, 3), run_generator(seed, 3)
    theirs.random(5)
    ours.random(5)  # drawn in Python before the loop: the copy starts after them
    source = compiled_source(ours)
    assert source.dtype == np.uint64 and source.shape == (4,)
    np.testing.assert_array_equal(_draws(source, 100_000), theirs.random(100_000))
    give_back(ours, source)
    assert ours.bit_generator.state == theirs.bit_generator.state
    assert ours.random() == theirs.random() and ours.integers(10**9) == theirs.integers(10**9)


def test_a_state_with_carries_in_every_word_steps_as_numpys():
    rng = np.random.Generator(np.random.PCG64())
    state = rng.bit_generator.state
    state["state"]["state"] = 2**128 - 1  # every addition and product carries
    state["state"]["inc"] = 2**128 - 1
    rng.bit_generator.state = state
    expected = np.random.Generator(np.random.PCG64())
    expected.bit_generator.state = state
    np.testing.assert_array_equal(_draws(compiled_source(rng), 1000), expected.random(1000))


def test_other_bit_generators_are_drawn_from_as_numba_does():
    rng = np.random.Generator(np.random.MT19937(11))
    assert compiled_source(rng) is rng
    np.testing.assert_array_equal(
        _draws(compiled_source(rng), 1000), np.random.Generator(np.random.MT19937(11)).random(1000)
    )
    grid, config = load_map("map_a"), LearnerConfig(ep_rule=3)
    fast = run_fast(grid, config, 10, np.random.Generator(np.random.Philox(4)))
    reference = run_reference(grid, config, 10, np.random.Generator(np.random.Philox(4)))
    np.testing.assert_array_equal(fast.steps, reference.steps)
    np.testing.assert_array_equal(fast.q, reference.q)


def test_the_engine_leaves_the_generator_where_the_reference_does():
    grid, config = load_map("map_b"), LearnerConfig(ep_rule=5)
    fast_rng, reference_rng = run_generator(2, 0), run_generator(2, 0)
    run_fast(grid, config, 8, fast_rng)
    run_reference(grid, config, 8, reference_rng)
    assert fast_rng.bit_generator.state == reference_rng.bit_generator.state
    compiled, python = run_generator(2, 1), run_generator(2, 1)
    lengths = rule_walk_lengths(grid, compiled, 20)
    cap = 100 * grid.shortest_path
    np.testing.assert_array_equal(lengths, engine._python_walks(grid, python, 20, cap, PAPER_RULES))
    assert compiled.bit_generator.state == python.bit_generator.state
