"""Proof that a table on disk is the one rsrl wrote, and that tables read together agree.

When rsrl writes a table `NAME.parquet` it records the SHA-256 of the file's bytes beside it in
`.NAME.parquet.sha256` (`rsrl.store.write_tables`, in the format of `sha256sum -c`). A table
counts as fresh, or as input of a report, only if its bytes still match that record: one
flipped bit anywhere, footer or data, is caught. Tables combined into one report must also come from
the same protocol (root seed, seeds, learning episodes) and be the experiment they are named
after.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from rsrl.store import file_digest, read_metadata, record_path

PROTOCOL = ("root_seed", "seeds", "episodes")
"""Metadata that tables combined into one report must share."""


class VerifyError(ValueError):
    """A table that is not what was written, or tables that cannot be combined."""


def unverified(table: Path) -> str | None:
    """Why `table` does not match its content record, or None when it does."""
    record = record_path(table)
    try:
        recorded = record.read_text(encoding="ascii").split(maxsplit=1)[0]
    except (OSError, UnicodeDecodeError, IndexError):
        return f"it has no content record {record.name}"
    try:
        actual = file_digest(table)
    except OSError as error:
        return f"it cannot be read ({error.strerror})"
    if actual != recorded:
        return "its bytes differ from those recorded when it was written"
    return None


def check_verified(table: Path, remedy: str) -> dict[str, Any]:
    """The metadata of `table` once its bytes are verified; else VerifyError saying `remedy`."""
    reason = unverified(table)
    if reason is not None:
        raise VerifyError(f"{table}: not the table rsrl wrote ({reason}); {remedy}")
    return read_metadata(table)


def check_replaceable(path: Path, experiment: str, source: str) -> None:
    """Refuse to replace `path` when it holds a table of another experiment definition.

    A table may be replaced by a run of the same experiment from the same source (another
    number of seeds, say). A table that cannot be read is damaged and may be replaced.
    """
    if not path.exists():
        return
    try:
        meta = read_metadata(path)
    except Exception:  # damaged: the runner reports it and writes it anew
        return
    held = (meta.get("experiment"), meta.get("source"))
    if held != (experiment, source):
        what = f"experiment {held[0]!r} of {held[1]!r}" if meta else "a table not made by rsrl"
        raise VerifyError(
            f"{path} holds {what}; this run of {experiment!r} from {source!r} would replace it: "
            "give another --name or --out, or --force to replace it"
        )


def check_combinable(metadata: Mapping[Path, Mapping[str, Any]]) -> None:
    """Refuse tables (path -> metadata) that were not made under one protocol, or that have no
    learning episodes to analyse."""
    first: tuple[Path, Mapping[str, Any]] | None = None
    for path, meta in metadata.items():
        if meta.get("episodes") == 0:
            raise VerifyError(
                f"{path}: the runs have no learning episodes (--episodes 0); the analysis needs "
                f"at least 1: rerun `rsrl run {path.stem} --episodes N`"
            )
        if first is None:
            first = path, meta
            continue
        for field in PROTOCOL:
            if meta.get(field) != first[1].get(field):
                raise VerifyError(
                    f"{path} has {field} {meta.get(field)} but {first[0]} has "
                    f"{first[1].get(field)}; tables combined into one report must share "
                    f"{', '.join(PROTOCOL)}: rerun them with the same values"
                )


def check_report_inputs(data: Path, experiments: Mapping[str, str]) -> None:
    """Verify the tables a report reads: `experiments` maps each name to its expected source.

    Each table must match its content record, be the experiment named by its file and come
    from the expected definition (not a `--map` run saved under that name), and all of them
    must share one protocol.
    """
    metadata = {}
    for name, source in experiments.items():
        path = data / f"{name}.parquet"
        meta = check_verified(path, f"rerun `rsrl run {name}`")
        if meta.get("experiment") != name or meta.get("source") != source:
            raise VerifyError(
                f"{path} holds experiment {meta.get('experiment')!r} of "
                f"{meta.get('source')!r}, not {name!r} of {source}: rerun `rsrl run {name}` "
                f"(add --force to replace it)"
            )
        metadata[path] = meta
    check_combinable(metadata)
