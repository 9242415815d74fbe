"""The `rsrl` command's first step, taken before anything heavy is imported.

Starting a command can take a second (numpy, pandas and pyarrow; numba for a run). A Ctrl-C
or SIGTERM in that second would otherwise end in Python's own traceback, or silently; here it
is one line and exit status 130 or 143, as during the command. Once the command has returned,
its outcome is decided and its files are whole, so Ctrl-C is ignored while the interpreter
finishes (a worker pool being joined, say) and the exit status stays the command's; SIGTERM
then simply ends it.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
from types import FrameType
from typing import NoReturn

EXIT_INTERRUPTED, EXIT_TERMINATED = 130, 143
UNTOUCHED = "no file is half-written: rerun to resume"
BLAS_THREADS = {"OPENBLAS_NUM_THREADS": "1"}
"""Threads of numpy's BLAS in the command and the processes it starts, unless the user set them.

rsrl's matrix products are small (a learning curve's bootstrap multiplies 2,000 × 100 draw
counts by 100 × 600 episodes), and OpenBLAS's threads, which spin for a while after each
product, took CPU from the workers and the kernels: `rsrl run all` 98.8 → 92.1 s of CPU
(51.0 → 47.5 s), every page and table 72.2 → 67.7 s (40.3 → 38.2 s). The numbers are the
same bit for bit (fig2–fig5's derived tables, the report's CSVs and its figure files compared
byte for byte): OpenBLAS shares a product's rows and columns among its threads, not the sum
of one element. It is set here, before numpy is loaded, as OpenBLAS reads it only then."""


def main() -> int:
    """Entry point of the `rsrl` console script and of ``python -m rsrl``."""
    signal.signal(signal.SIGTERM, _terminated_while_starting)
    for name, value in BLAS_THREADS.items():
        os.environ.setdefault(name, value)
    try:
        from rsrl.cli import main as command

        return command()
    except KeyboardInterrupt:  # one that came before (or after) the command's own handling
        _leave(EXIT_INTERRUPTED, f"rsrl: interrupted; {UNTOUCHED}")
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _terminated_while_starting(signum: int, frame: FrameType | None) -> NoReturn:
    _leave(EXIT_TERMINATED, f"rsrl: stopped by SIGTERM; {UNTOUCHED}")


def _leave(status: int, message: str) -> NoReturn:
    print(message, file=sys.stderr)
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(OSError, ValueError):  # a closed pipe has nothing to lose
            stream.flush()
    # Not a return: an interrupt that passed through code run by exec() (a dataclass being
    # made, at import) would make the interpreter end itself by SIGINT after this line.
    os._exit(status)


if __name__ == "__main__":
    sys.exit(main())
