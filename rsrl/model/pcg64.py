"""numpy's PCG64 stepped inside the compiled loop, so a draw costs no call through a pointer.

numba draws from a `numpy.random.Generator` by calling its bit generator's `next_double`
through a function pointer, which the compiler cannot inline: about 6.6 ns a draw, a third of
a learning step. For a Generator on PCG64 (what `rsrl.model.learner.run_generator` makes), the
compiled loop instead steps a copy of its state itself: the 128-bit linear congruential step
and XSL-RR output of numpy's PCG64, and the same conversion to a double (53 high bits), so the
draws are numpy's, bit for bit (a test compares 100,000 of them), at about 4.7 ns. The state
is copied out of the Generator before the loop (`compiled_source`) and back after it
(`give_back`), so draws before and after, in Python, continue the same stream. A Generator on
another bit generator is drawn from as numba does it.
"""

from __future__ import annotations

import numba
import numpy as np
from numba.core import types
from numba.extending import overload

MULTIPLIER_HIGH = np.uint64(0x2360ED051FC65DA4)
MULTIPLIER_LOW = np.uint64(0x4385DF649FCCF645)
"""numpy's PCG64 multiplier (PCG_DEFAULT_MULTIPLIER_128), in its high and low 64 bits."""
_LOW_32 = np.uint64(0xFFFFFFFF)
_MULTIPLIER_LOW_0, _MULTIPLIER_LOW_1 = MULTIPLIER_LOW & _LOW_32, MULTIPLIER_LOW >> np.uint64(32)
_S11, _S32, _S58, _S63, _S64 = (np.uint64(n) for n in (11, 32, 58, 63, 64))
_MASK_64 = (1 << 64) - 1
STATE_HIGH, STATE_LOW, INCREMENT_HIGH, INCREMENT_LOW = range(4)
"""The cells of a compiled source: the 128-bit state and increment, in 64-bit halves."""


def compiled_source(rng: np.random.Generator) -> np.ndarray | np.random.Generator:
    """What the compiled loop draws from: a copy of the state of `rng` when it runs on PCG64
    (uint64 [state high, state low, increment high, increment low]), else `rng` itself."""
    if type(rng.bit_generator) is not np.random.PCG64:
        return rng
    pcg = rng.bit_generator.state["state"]
    state, increment = pcg["state"], pcg["inc"]
    return np.array(
        [state >> 64, state & _MASK_64, increment >> 64, increment & _MASK_64], dtype=np.uint64
    )


def give_back(rng: np.random.Generator, source: np.ndarray | np.random.Generator) -> None:
    """Set the state of `rng` to where the compiled loop left its copy `source`."""
    if source is rng:
        return
    state = rng.bit_generator.state
    state["state"]["state"] = (int(source[STATE_HIGH]) << 64) | int(source[STATE_LOW])
    rng.bit_generator.state = state


@numba.njit(inline="always")  # compiled into the loops, and cached with them
def _next_uint64(pcg: np.ndarray) -> np.uint64:
    """Step the state in `pcg` (state <- state * multiplier + increment, modulo 2**128) and
    return the XSL-RR output of the new state, as numpy's PCG64 does."""
    high, low = pcg[STATE_HIGH], pcg[STATE_LOW]
    # The high word of the 64 x 64-bit product low * MULTIPLIER_LOW, from 32-bit halves.
    low_0, low_1 = low & _LOW_32, low >> _S32
    p00, p01 = low_0 * _MULTIPLIER_LOW_0, low_0 * _MULTIPLIER_LOW_1
    p10, p11 = low_1 * _MULTIPLIER_LOW_0, low_1 * _MULTIPLIER_LOW_1
    middle = (p00 >> _S32) + (p01 & _LOW_32) + (p10 & _LOW_32)
    product_high = p11 + (p01 >> _S32) + (p10 >> _S32) + (middle >> _S32)
    product_low = low * MULTIPLIER_LOW
    new_low = product_low + pcg[INCREMENT_LOW]
    carry = np.uint64(new_low < product_low)  # no branch: numba's SSA pass warns of one here
    new_high = (
        product_high + high * MULTIPLIER_LOW + low * MULTIPLIER_HIGH + pcg[INCREMENT_HIGH] + carry
    )
    pcg[STATE_HIGH], pcg[STATE_LOW] = new_high, new_low
    rotation = new_high >> _S58
    value = new_high ^ new_low
    return (value >> rotation) | (value << ((_S64 - rotation) & _S63))


def uniform(source: np.ndarray | np.random.Generator) -> float:
    """A draw in [0, 1) from `source` (`compiled_source`), as `Generator.random()` gives it;
    compiled inline in the loops, where it is called."""
    if isinstance(source, np.random.Generator):
        return source.random()
    return _pcg_uniform(source)


@numba.njit(inline="always")  # compiled into the loops, and cached with them
def _pcg_uniform(pcg: np.ndarray) -> float:
    return np.float64(_next_uint64(pcg) >> _S11) * (1.0 / 9007199254740992.0)


@overload(uniform, inline="always")
def _uniform_compiled(source):  # unannotated: numba matches it to the lambdas' signature
    """`uniform` in compiled code, chosen by the type of `source`."""
    if isinstance(source, types.Array):
        return lambda source: _pcg_uniform(source)
    return lambda source: source.random()
