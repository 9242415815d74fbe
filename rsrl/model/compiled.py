"""Whether numba may cache the code it compiles: the one switch every compiled module uses.

numba's ``cache=True`` refuses to compile at all when it finds no writable place for its cache:
neither beside the source (a read-only installation) nor in the user's cache folder (a read-only
home). Then rsrl compiles without caching, a little slower to start, and says so once.
"""

from __future__ import annotations

import sys

import numba


def _cache_probe() -> None:
    """Stands for rsrl's compiled functions when asking whether numba can cache them."""


def _can_cache() -> bool:
    """Whether numba can cache compiled code of this installation (printing a notice if not)."""
    try:
        numba.njit(cache=True)(_cache_probe)
    except RuntimeError as error:  # numba: "cannot cache function ...: no locator available"
        print(
            f"rsrl: notice: compiled code will not be cached ({error}); each run compiles anew",
            file=sys.stderr,
        )
        return False
    return True


CACHE = _can_cache()
"""The ``cache`` argument of every ``numba.njit`` in rsrl."""
