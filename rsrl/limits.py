"""Bounds on what rsrl accepts from a user: files it reads, arguments, and the work it will do.

Every file the command line reads (a map, an experiments file) is opened without blocking, must
be a regular file (not a FIFO, device or folder) of at most `MAX_INPUT_BYTES`, and must be UTF-8
text; anything else is refused by name before a byte more than the limit is read. Memory limits
come from a measured figure, `PEAK_BYTES_PER_ROW` (benchmarks/bench_limits.py), not a guess.
"""

from __future__ import annotations

import os
import stat
from collections.abc import Sequence
from pathlib import Path

MAX_INPUT_BYTES = 1 << 20
"""Largest map or experiments file read (1 MiB: a 1000×1000 map, or tens of thousands of
configurations)."""
MAX_WALKS = 100_000
"""Most rule-only walks `rsrl maps` draws per map (the statistics need 1000)."""
PEAK_BYTES_PER_ROW = 128
"""Peak resident memory per episode row of one configuration while its table is written: 105
bytes per row measured by benchmarks/bench_limits.py (slope from 4 to 16 million rows; 110 at
16 million: cached outcome arrays, Arrow columns, parquet encoding), rounded up for slack.
Tables are written one configuration at a time, so this bounds a whole experiment's table."""
MEMORY_SHARE = 0.5
"""Share of the machine's physical memory one table may take at its peak."""


class InputError(ValueError):
    """A file or argument refused before use; the message names it and what is allowed."""


def read_text(path: Path, what: str, limit: int = MAX_INPUT_BYTES) -> str:
    """The UTF-8 text of the regular file at `path` (`what` names it in errors), at most `limit`.

    Opened with O_NONBLOCK so a FIFO cannot hang the caller; the size is checked on the open
    file, and at most `limit + 1` bytes are ever read (a file may grow after the check).
    """
    path = Path(path)
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:
        raise InputError(f"{path}: no such {what}") from None
    except OSError as error:
        raise InputError(f"{path}: cannot read the {what} ({error.strerror})") from None
    mode = os.fstat(fd).st_mode
    if not stat.S_ISREG(mode):
        os.close(fd)
        raise InputError(f"{path}: the {what} is {_kind(mode)}; allowed: a regular file")
    with os.fdopen(fd, "rb") as handle:
        try:
            raw = handle.read(limit + 1)
        except OSError as error:
            raise InputError(f"{path}: cannot read the {what} ({error.strerror})") from None
    if len(raw) > limit:
        raise InputError(f"{path}: the {what} is larger than allowed ({limit:,} bytes)")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as error:
        before = raw[: error.start]
        line, column = before.count(b"\n") + 1, len(before) - (before.rfind(b"\n") + 1) + 1
        raise InputError(
            f"{path}:{line}:{column}: not text (byte {raw[error.start]:#04x}); the {what} must be "
            "UTF-8"
        ) from None


def _kind(mode: int) -> str:
    kinds = {
        stat.S_ISDIR: "a folder",
        stat.S_ISFIFO: "a FIFO (named pipe)",
        stat.S_ISCHR: "a character device",
        stat.S_ISBLK: "a block device",
        stat.S_ISSOCK: "a socket",
    }
    return next((name for test, name in kinds.items() if test(mode)), "not a regular file")


def check_arguments(argv: Sequence[str]) -> None:
    """Refuse command-line arguments that are not valid UTF-8 (names, paths, values)."""
    for position, argument in enumerate(argv, start=1):
        try:
            argument.encode("utf-8")
        except UnicodeEncodeError:
            shown = os.fsencode(argument).decode("utf-8", "backslashreplace")
            raise InputError(
                f"argument {position} ({shown}) is not valid UTF-8; allowed: UTF-8 text"
            ) from None


def physical_memory() -> int:
    """Bytes of physical memory of this machine (0 when the system does not say)."""
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        return 0


def max_table_rows(memory: int | None = None) -> int:
    """Most rows one configuration's table may have on a machine with `memory` bytes."""
    memory = physical_memory() if memory is None else memory
    return int(max(memory, 1 << 30) * MEMORY_SHARE) // PEAK_BYTES_PER_ROW
