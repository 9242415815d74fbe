"""Whether numba may cache compiled code beside rsrl, so a read-only installation still runs.

numba's ``cache=True`` refuses to compile at all (at import) when it finds no writable place for
its cache: neither beside the source (a read-only installation) nor in the user's cache folder
(a read-only home). Then rsrl compiles without caching, a little slower to start, and says so.
"""

from __future__ import annotations

import sys
from collections.abc import Callable

import numba


def can_cache(probe: Callable[[], None]) -> bool:
    """True when numba can cache functions of `probe`'s source file; else a notice and False."""
    try:
        numba.njit(cache=True)(probe)
    except RuntimeError as error:  # numba: "cannot cache function ...: no locator available"
        print(
            f"rsrl: notice: compiled code will not be cached ({error}); each run compiles anew",
            file=sys.stderr,
        )
        return False
    return True
