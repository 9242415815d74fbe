"""Bounds on what rsrl accepts from a user: files it reads, arguments, and the work it will do.

Every file the command line reads (a map, an experiments file) is opened without blocking, must
be a regular file (not a FIFO, device or folder) of at most `MAX_INPUT_BYTES`, and must be UTF-8
text; anything else is refused by name before a byte more than the limit is read. Memory limits
come from a measured figure, `PEAK_BYTES_PER_ROW` (benchmarks/bench_limits.py), not a guess.

The checks both faces share live here, light enough for the command line's start: the one name
rule (`check_name`), whole numbers and numbers (numpy scalars are numbers: `check_whole`,
`check_number`), choices, and the arguments of a run (`check_run_request`). Each refusal is an
`InputError` whose message names the field, the value and what is allowed; the Python API raises
it as it is, the command line prints it as one line and exits with status 2.
"""

from __future__ import annotations

import math
import numbers
import os
import re
import stat
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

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


BACKENDS = ("loky", "dask")
"""Where a run's units are computed: local processes (joblib's loky) or a Dask cluster."""
NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}")
"""A name of an experiment, a results table or a page: also a file name (DATA/<name>.parquet)."""
NAME_RULE = (
    "ASCII letters, digits, '_', '-' or '.', starting with a letter or digit, at most 64 "
    "characters, not 'all'"
)
"""`NAME` in words, as every refusal of a name says it."""
RESERVED_NAMES = ("all",)
"""Names the command line gives a meaning of their own (``rsrl run all``)."""


class InputError(ValueError):
    """Bad input refused before use: a file, an argument or a value of the Python API.

    The message names the field (or file), the value and what is allowed; `field` is the
    parameter's name when the refusal is about one (the command line shows it as its flag).
    Every refusal of bad input by rsrl is an `InputError` (its subclasses name where it was
    found: `rsrl.model.config.ConfigError`, `rsrl.execution.registry.RegistryError`,
    `rsrl.execution.verify.VerifyError`, ...).
    """

    def __init__(self, message: str, field: str | None = None) -> None:
        super().__init__(message)
        self.field = field


def is_whole(value: Any) -> bool:
    """Whether `value` is a whole number: an int or a numpy integer, not a bool."""
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


def is_number(value: Any) -> bool:
    """Whether `value` is a real number: an int, a float or a numpy one, not a bool."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def check_whole(field: str, value: Any, minimum: int, maximum: int | None = None) -> int:
    """`value` as an int, or an `InputError` naming `field` and ``minimum .. maximum``."""
    if not is_whole(value):
        raise InputError(f"{field} = {value!r} is not a whole number", field)
    if value < minimum or (maximum is not None and value > maximum):
        allowed = (
            f"{field} >= {minimum}" if maximum is None else f"{minimum} <= {field} <= {maximum:,}"
        )
        raise InputError(f"{field} = {value} is out of range; allowed: {allowed}", field)
    return int(value)


def check_number(field: str, value: Any) -> float:
    """`value` as a finite float, or an `InputError` naming `field`."""
    if not is_number(value) or not math.isfinite(value):
        raise InputError(f"{field} = {value!r} is not a finite number", field)
    return float(value)


def check_choice(field: str, value: Any, allowed: Iterable[str]) -> str:
    """`value` when it is one of `allowed`, else an `InputError` listing them."""
    allowed = tuple(allowed)
    if not isinstance(value, str) or value not in allowed:
        raise InputError(f"{field} = {value!r} is unknown; allowed: {', '.join(allowed)}", field)
    return value


def check_name(field: str, value: Any) -> str:
    """`value` when it is a plain name (`NAME`, not reserved), else an `InputError` saying the
    rule: the one check of every name a command or the API is given."""
    if not isinstance(value, str) or not NAME.fullmatch(value) or value in RESERVED_NAMES:
        raise InputError(f"{field} = {value!r} is not a name; allowed: {NAME_RULE}", field)
    return value


def check_keys(field: str, given: Iterable[str], allowed: Sequence[str]) -> None:
    """Refuse a key of `given` that is not one of `allowed` (a misspelt parameter)."""
    for key in given:
        if key not in allowed:
            raise InputError(f"unknown {field} {key!r}; allowed: {', '.join(allowed)}", key)


def check_run_request(*, root_seed: Any, jobs: Any, backend: Any, scheduler: Any) -> None:
    """Refuse the arguments of a run that the command line and `rsrl.run` both take (the
    counts of seeds and episodes are `rsrl.model.config.check_run_size`'s)."""
    check_whole("root_seed", root_seed, 0)
    check_whole("jobs", jobs, 1)
    check_choice("backend", backend, BACKENDS)
    if scheduler is not None:
        if backend != "dask":
            raise InputError(
                f"scheduler = {scheduler!r} with backend {backend!r}; allowed: a scheduler "
                "with backend 'dask' only",
                "scheduler",
            )
        if not isinstance(scheduler, str):
            raise InputError(f"scheduler = {scheduler!r} is not an address", "scheduler")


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


def check_output_folder(field: str, folder: Path, protected: Iterable[Path] = ()) -> None:
    """Refuse an output folder before any work: a file, a gone link's target, one that cannot be
    created or written, or the same as or inside one of the `protected` folders (the results
    folder, the package's own inputs), whose files a writer would replace."""
    folder = Path(folder)
    if folder.is_symlink() and not folder.exists():
        raise InputError(
            f"{field} = {folder}: a symbolic link to {os.readlink(folder)}, which is gone", field
        )
    existing = folder
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise InputError(f"{field} = {folder}: {existing} is not a folder", field)
    if not os.access(existing, os.W_OK | os.X_OK):
        raise InputError(f"{field} = {folder}: {existing} is not writable", field)
    resolved = folder.resolve()
    for inputs in protected:
        if resolved.is_relative_to(Path(inputs).resolve()):
            raise InputError(
                f"{field} = {folder}: inside {inputs}, whose files rsrl reads; allowed: a "
                "folder of its own",
                field,
            )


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
