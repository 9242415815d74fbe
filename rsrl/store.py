"""Parquet episode tables with key-value metadata, written atomically and recorded.

A file on disk is always whole: it is written to a temporary name in the same folder and then
renamed over the target, so an interrupted write leaves the old file (or none), never a part.
A table's bytes are hashed as it is written and the SHA-256 recorded beside it in
`.NAME.sha256` (`sha256sum` format), which `rsrl.verify` checks before trusting the table.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import tempfile
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from rsrl.processes import alive_since

METADATA_KEY = b"rsrl"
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


def write_table(frame: pd.DataFrame | pa.Table, path: Path, metadata: dict[str, Any]) -> Path:
    """Write `frame` to parquet at `path` with `metadata` (JSON) under the key ``rsrl``.

    The Arrow schema is not stored, so dictionary-encoded text columns read back as plain
    strings; the metadata goes into the file's key-value metadata.
    """
    table = (
        frame if isinstance(frame, pa.Table) else pa.Table.from_pandas(frame, preserve_index=False)
    )
    return write_tables([table], path, metadata)


def write_tables(tables: Iterable[pa.Table], path: Path, metadata: dict[str, Any]) -> Path:
    """`write_table` of the tables one after the other, streamed: one in memory at a time.

    The tables must share a schema; at least one is needed. The file's SHA-256 is recorded in
    `record_path(path)` once the file is in place.
    """
    entry = {METADATA_KEY.decode(): json.dumps(metadata, sort_keys=True)}
    digest: list[str] = []

    def write(temporary: Path) -> None:
        writer = None
        try:
            for table in tables:
                table = table.replace_schema_metadata(None)
                if writer is None:
                    writer = pq.ParquetWriter(temporary, table.schema, store_schema=False)
                writer.write_table(table)
            if writer is None:
                raise ValueError(f"{path}: no table to write")
            writer.add_key_value_metadata(entry)
        finally:
            if writer is not None:
                writer.close()
        digest.append(file_digest(temporary))

    atomic_write(path, write)
    line = f"{digest[0]}  {Path(path).name}\n"
    atomic_write(record_path(path), lambda temporary: temporary.write_text(line))
    return path


def record_path(table: Path) -> Path:
    """Where the content record of `table` lives: a hidden file beside it."""
    table = Path(table)
    return table.parent / f".{table.name}.sha256"


def file_digest(path: Path) -> str:
    """SHA-256 of the bytes of the file at `path`, read in blocks of 1 MiB."""
    digest = hashlib.sha256()
    with Path(path).open("rb") as handle:
        while block := handle.read(1 << 20):
            digest.update(block)
    return digest.hexdigest()


def read_table(path: Path) -> pd.DataFrame:
    """The episode table stored at `path`."""
    return pd.read_parquet(path)


def read_metadata(path: Path) -> dict[str, Any]:
    """The ``rsrl`` metadata of the parquet file at `path` (empty if it has none)."""
    raw = pq.read_schema(path).metadata or {}
    return json.loads(raw[METADATA_KEY]) if METADATA_KEY in raw else {}
