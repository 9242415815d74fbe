"""The `rsrl` command's first step, taken before anything heavy is imported.

Starting takes about a second (numpy, pyarrow, scipy, numba). A Ctrl-C in that second would
otherwise end in Python's own traceback; here it is one line and exit status 130, as a Ctrl-C
during the command is. Once the command has returned, its outcome is decided and its files are
whole, so Ctrl-C is ignored while the interpreter finishes (a worker pool being joined, say)
and the exit status stays the command's.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys

EXIT_INTERRUPTED = 130


def main() -> int:
    """Entry point of the `rsrl` console script and of ``python -m rsrl``."""
    try:
        from rsrl.cli import main as command

        return command()
    except KeyboardInterrupt:  # one that came before (or after) the command's own handling
        print("rsrl: interrupted; no file is half-written: rerun to resume", file=sys.stderr)
        for stream in (sys.stdout, sys.stderr):
            with contextlib.suppress(OSError, ValueError):  # a closed pipe has nothing to lose
                stream.flush()
        # Not a return: an interrupt that passed through code run by exec() (a dataclass being
        # made, at import) would make the interpreter end itself by SIGINT after this line.
        os._exit(EXIT_INTERRUPTED)
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)


if __name__ == "__main__":
    sys.exit(main())
