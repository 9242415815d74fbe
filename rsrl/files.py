"""Files written whole: a temporary name in the same folder, then a rename over the target.

An interrupted write leaves the old file (or none), never a part. Temporary files carry the
writing process's number, so a later run can tell a dead writer's leftovers from a live one's
work. Every stage that writes a file (result tables, map families, pages, the bundle) writes it
through here.
"""

from __future__ import annotations

import hashlib
import os
import re
import tempfile
from collections.abc import Callable
from pathlib import Path

from rsrl.processes import alive_since

TEMPORARY_PREFIX, TEMPORARY_SUFFIX = ".rsrl-", ".tmp"
"""Temporary files are `.rsrl-PID-NAME.XXXX.tmp`: recognisable, and owned by a process."""


def atomic_write(path: Path, write: Callable[[Path], None]) -> Path:
    """Call `write(temporary_path)`, then rename the result to `path` (mode 0644).

    An OSError (a full disk, a refused folder) is raised naming `path`, and leaves no temporary.
    """
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        prefix = f"{TEMPORARY_PREFIX}{os.getpid()}-{path.name}."
        fd, temporary = tempfile.mkstemp(prefix=prefix, suffix=TEMPORARY_SUFFIX, dir=path.parent)
    except OSError as error:
        raise _naming(error, path) from error
    os.close(fd)
    try:
        write(Path(temporary))
        os.chmod(temporary, 0o644)
        os.replace(temporary, path)
    except OSError as error:
        Path(temporary).unlink(missing_ok=True)
        raise _naming(error, path) from error
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
    return path


def _naming(error: OSError, path: Path) -> OSError:
    """`error` with `path` as its file name when it names none (pyarrow's errors do not)."""
    if error.filename is not None:
        return error
    reason = error.strerror or str(error)
    inner = re.search(r"\[errno (\d+)\]", reason)  # pyarrow: "... Detail: [errno 28] ..."
    code = int(inner[1]) if inner else error.errno
    return OSError(code or 0, os.strerror(code) if code else reason, str(path))


def remove_stale_temporaries(folder: Path) -> None:
    """Delete rsrl's temporary files in `folder` whose writing process is gone (a killed run).

    The writer is named by its process number; a process that took that number after the file
    was last written is not the writer."""
    if not Path(folder).is_dir():
        return
    for temporary in Path(folder).glob(f"{TEMPORARY_PREFIX}*{TEMPORARY_SUFFIX}"):
        pid = temporary.name[len(TEMPORARY_PREFIX) :].split("-", 1)[0]
        try:
            written = temporary.stat().st_mtime
        except FileNotFoundError:  # its writer renamed or removed it meanwhile
            continue
        if pid.isdigit() and not alive_since(int(pid), written):
            temporary.unlink(missing_ok=True)


def file_digest(path: Path) -> str:
    """SHA-256 of the bytes of the file at `path`, read in blocks of 1 MiB."""
    digest = hashlib.sha256()
    with Path(path).open("rb") as handle:
        while block := handle.read(1 << 20):
            digest.update(block)
    return digest.hexdigest()
