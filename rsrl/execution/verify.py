"""Proof that a table on disk is the one rsrl wrote, and that tables read together agree.

When rsrl writes a table `NAME.parquet` it records the SHA-256 of the file's bytes beside it in
`.NAME.parquet.sha256` (`rsrl.execution.store.write_tables`, in the format of `sha256sum -c`). A
table counts as fresh, or as input of a report, only if its bytes still match that record: one
flipped bit anywhere, footer or data, is caught. Tables combined into one report must also come from
one protocol (root seed, learning episodes, and seeds unless an experiment declares its own) and be
the experiment they are named after.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from rsrl.execution.registry import Experiment
from rsrl.execution.store import read_metadata, record_path
from rsrl.files import file_digest

PROTOCOL = ("root_seed", "episodes")
"""Metadata that tables combined into one report must share (and seeds, unless an experiment
declares its own number of runs)."""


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


def recorded_digest(table: Path) -> str:
    """The SHA-256 of `table`'s bytes, refused (VerifyError) when it has a content record that
    they do not match; a table copied in without one is hashed as it is."""
    actual = file_digest(table)
    try:
        recorded = record_path(table).read_text(encoding="ascii").split(maxsplit=1)[0]
    except (OSError, UnicodeDecodeError, IndexError):
        return actual
    if recorded != actual:
        raise VerifyError(
            f"{table}: not the table rsrl wrote (its bytes differ from those recorded when it "
            f"was written); rerun `rsrl run {Path(table).stem}`"
        )
    return actual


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


def check_combinable(metadata: Mapping[Path, Mapping[str, Any]], own_seeds: set[Path]) -> None:
    """Refuse tables (path -> metadata) that were not made under one protocol, or that have no
    learning episodes to analyse. Tables of experiments that declare their own number of runs
    (`own_seeds`) may differ from the others in seeds."""
    first: tuple[Path, Mapping[str, Any]] | None = None
    shared: tuple[Path, Mapping[str, Any]] | None = None
    for path, meta in metadata.items():
        if meta.get("episodes") == 0:
            raise VerifyError(
                f"{path}: the runs have no learning episodes (--episodes 0); the analysis needs "
                f"at least 1: rerun `rsrl run {path.stem} --episodes N`"
            )
        first = first or (path, meta)
        fields = PROTOCOL
        if path not in own_seeds:
            shared = shared or (path, meta)
            fields = (*PROTOCOL, "seeds")
        for field in fields:
            other = shared if field == "seeds" else first
            if meta.get(field) != other[1].get(field):
                raise VerifyError(
                    f"{path} has {field} {meta.get(field)} but {other[0]} has "
                    f"{other[1].get(field)}; tables combined into one report must share "
                    f"{', '.join((*PROTOCOL, 'seeds'))}: rerun them with the same values"
                )


def check_report_inputs(data: Path, experiments: Sequence[Experiment]) -> None:
    """Verify the tables of `experiments` that a report reads, under `data`.

    Each table must match its content record (if it has one: a table copied in without it is
    read as it is), be the experiment named by its file and come
    from that experiment's definition (not a `--map` run saved under its name), and all of them
    must share one protocol.
    """
    metadata, own_seeds = {}, set()
    for experiment in experiments:
        name, source = experiment.name, experiment.source
        path = data / f"{name}.parquet"
        if record_path(path).exists():
            meta = check_verified(path, f"rerun `rsrl run {name}`")
        else:  # a table copied here without its record cannot be verified: read as it is
            try:
                meta = read_metadata(path)
            except Exception:  # unreadable: the report's own reading says so
                continue
        if meta.get("experiment") != name or meta.get("source") != source:
            raise VerifyError(
                f"{path} holds experiment {meta.get('experiment')!r} of "
                f"{meta.get('source')!r}, not {name!r} of {source}: rerun `rsrl run {name}` "
                f"(add --force to replace it)"
            )
        metadata[path] = meta
        if any(c.seeds is not None for c in experiment.configurations):
            own_seeds.add(path)
    check_combinable(metadata, own_seeds)
