"""Parquet episode tables with key-value metadata, written atomically.

A file on disk is always whole: it is written to a temporary name in the same folder and then
renamed over the target, so an interrupted write leaves the old file (or none), never a part.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

METADATA_KEY = b"rsrl"
TEMPORARY_PREFIX, TEMPORARY_SUFFIX = ".rsrl-", ".tmp"
"""Temporary files are `.rsrl-PID-NAME.XXXX.tmp`: recognisable, and owned by a process."""


def atomic_write(path: Path, write: Callable[[Path], None]) -> Path:
    """Call `write(temporary_path)`, then rename the result to `path` (mode 0644)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    prefix = f"{TEMPORARY_PREFIX}{os.getpid()}-{path.name}."
    fd, temporary = tempfile.mkstemp(prefix=prefix, suffix=TEMPORARY_SUFFIX, dir=path.parent)
    os.close(fd)
    try:
        write(Path(temporary))
        os.chmod(temporary, 0o644)
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
    return path


def remove_stale_temporaries(folder: Path) -> None:
    """Delete rsrl's temporary files in `folder` whose writing process is gone (a killed run)."""
    if not Path(folder).is_dir():
        return
    for temporary in Path(folder).glob(f"{TEMPORARY_PREFIX}*{TEMPORARY_SUFFIX}"):
        pid = temporary.name[len(TEMPORARY_PREFIX) :].split("-", 1)[0]
        if pid.isdigit() and not _alive(int(pid)):
            temporary.unlink(missing_ok=True)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def write_table(frame: pd.DataFrame | pa.Table, path: Path, metadata: dict[str, Any]) -> Path:
    """Write `frame` to parquet at `path` with `metadata` (JSON) under the key ``rsrl``.

    The Arrow schema is not stored, so dictionary-encoded text columns read back as plain
    strings; the metadata goes into the file's key-value metadata.
    """
    table = (
        frame if isinstance(frame, pa.Table) else pa.Table.from_pandas(frame, preserve_index=False)
    )
    table = table.replace_schema_metadata(None)
    entry = {METADATA_KEY.decode(): json.dumps(metadata, sort_keys=True)}

    def write(temporary: Path) -> None:
        with pq.ParquetWriter(temporary, table.schema, store_schema=False) as writer:
            writer.write_table(table)
            writer.add_key_value_metadata(entry)

    return atomic_write(path, write)


def read_table(path: Path) -> pd.DataFrame:
    """The episode table stored at `path`."""
    return pd.read_parquet(path)


def read_metadata(path: Path) -> dict[str, Any]:
    """The ``rsrl`` metadata of the parquet file at `path` (empty if it has none)."""
    raw = pq.read_schema(path).metadata or {}
    return json.loads(raw[METADATA_KEY]) if METADATA_KEY in raw else {}
