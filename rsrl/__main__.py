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


def main() -> int:
    """Entry point of the `rsrl` console script and of ``python -m rsrl``."""
    signal.signal(signal.SIGTERM, _terminated_while_starting)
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
