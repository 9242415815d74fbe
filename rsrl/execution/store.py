"""Parquet episode tables with key-value metadata, written atomically and recorded.

A file on disk is always whole: it is written to a temporary name in the same folder and then
renamed over the target, so an interrupted write leaves the old file (or none), never a part.
A table's bytes are hashed as it is written and the SHA-256 recorded beside it in
`.NAME.sha256` (`sha256sum` format), which `rsrl.execution.verify` checks before trusting the table.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from rsrl.files import atomic_write, file_digest

METADATA_KEY = b"rsrl"
COMPRESSION = "zstd"
"""Parquet's codec for every table rsrl writes. On an episode table, against parquet's default
(snappy): a third less time to write, half the bytes, a fifth more time to read; tables are
written far more often than their episode rows are read, now that pages read derived tables."""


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
                    writer = pq.ParquetWriter(
                        temporary, table.schema, store_schema=False, compression=COMPRESSION,
                        write_statistics=_with_statistics(table.schema),
                    )  # fmt: skip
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


def _with_statistics(schema: pa.Schema) -> list[str]:
    """The columns whose row groups carry min/max statistics: all but text. Those of text
    columns cost a sixth of an episode table's write; rsrl finds a configuration's row group by
    reading the config_id column alone, which is dictionary-encoded and small."""
    text = (pa.types.is_dictionary, pa.types.is_string, pa.types.is_large_string)
    return [field.name for field in schema if not any(is_text(field.type) for is_text in text)]


def record_path(table: Path) -> Path:
    """Where the content record of `table` lives: a hidden file beside it."""
    table = Path(table)
    return table.parent / f".{table.name}.sha256"


def read_table(path: Path) -> pd.DataFrame:
    """The episode table stored at `path`."""
    return pd.read_parquet(path)


def read_metadata(path: Path) -> dict[str, Any]:
    """The ``rsrl`` metadata of the parquet file at `path` (empty if it has none)."""
    raw = pq.read_schema(path).metadata or {}
    return json.loads(raw[METADATA_KEY]) if METADATA_KEY in raw else {}
