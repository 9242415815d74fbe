"""Proof that a table on disk is the one rsrl wrote, and that tables read together agree.

When rsrl writes a table `NAME.parquet` it records the SHA-256 of the file's bytes beside it in
`.NAME.parquet.sha256` (`rsrl.execution.store.write_tables`, in the format of `sha256sum -c`).
Every reader of a result table (a report, an export, the paper bundle, `rsrl.load`, a sweep
page) goes through `verify_table`: the bytes must match that record (one flipped bit anywhere,
footer or data, is caught; a table without its record, or with another file's, is not trusted),
the table must hold the experiment it is read as, and, where a registry defines that
experiment, it must hold that definition's configurations. A table counts as fresh for `rsrl
run` only if its bytes match too. Tables combined into one report must also come from one
protocol (root seed, learning episodes, and seeds unless an experiment declares its own).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rsrl.execution.registry import MAP_SOURCE, Experiment
from rsrl.execution.store import read_metadata, record_path
from rsrl.files import file_digest
from rsrl.limits import InputError
from rsrl.model.config import FIELD_NAMES

PROTOCOL = ("root_seed", "episodes")
"""Metadata that tables combined into one report must share (and seeds, unless an experiment
declares its own number of runs)."""


class VerifyError(InputError):
    """A table that is not what was written, not the experiment it is read as, or tables that
    cannot be combined; the message names the file and what to do."""


@dataclass(frozen=True)
class Verified:
    """A table proven to be what rsrl wrote: its path, the SHA-256 of its bytes, its metadata."""

    path: Path
    sha256: str
    metadata: Mapping[str, Any]

    @property
    def name(self) -> str:
        return self.path.stem

    def describe(self) -> str:
        """How an output names it as its source: file name and hash."""
        return f"{self.path.name} (sha256 {self.sha256})"


ALTERED = "its bytes differ from those recorded when it was written"
"""Why a table that rsrl wrote, and recorded, no longer verifies: damaged or altered since."""


def unverified(table: Path) -> str | None:
    """Why `table` does not match its content record, or None when it does."""
    return _mismatch(Path(table))[0]


def _mismatch(table: Path) -> tuple[str | None, str]:
    """(why `table` does not match its record or None, the SHA-256 of its bytes or '')."""
    record = record_path(table)
    try:
        recorded, named = record.read_text(encoding="ascii").split(maxsplit=1)
    except (OSError, UnicodeDecodeError, ValueError):
        return f"it has no content record {record.name}", ""
    if named.strip().lstrip("*") != table.name:
        return f"its record {record.name} is that of {named.strip()!r}", ""
    try:
        actual = file_digest(table)
    except OSError as error:
        return f"it cannot be read ({error.strerror})", ""
    if actual != recorded:
        return ALTERED, actual
    return None, actual


def remedy(name: str, metadata: Mapping[str, Any] | None = None) -> str:
    """What to run to write table `name` anew (a `--map` run is rerun with its map)."""
    maps = list((metadata or {}).get("maps", {}))
    if (metadata or {}).get("source") == MAP_SOURCE and len(maps) == 1:
        return f"rerun `rsrl run --map {maps[0]} --name {name} --force`"
    return f"rerun `rsrl run {name} --force`"


def verify_table(
    path: Path, experiment: str | None = None, registry: Mapping[str, Experiment] | None = None
) -> Verified:
    """The table at `path`, proven: its bytes match its content record, it holds `experiment`
    (default: the name of its file) and, when `registry` defines that experiment, comes from
    the same kind of definition (`--map` or a registry file) with its configurations (ids, maps
    and parameters). Else `VerifyError`,
    one line naming the file and what to run."""
    path = Path(path)
    name = path.stem if experiment is None else experiment
    if not path.is_file():
        raise VerifyError(f"{path}: no such table; run `rsrl run {name}` first")
    reason, digest = _mismatch(path)
    if reason is not None:
        raise VerifyError(f"{path}: not the table rsrl wrote ({reason}); {remedy(name)}")
    try:
        meta = read_metadata(path)
    except Exception as error:  # bytes as recorded but not parquet: not written by rsrl
        raise VerifyError(f"{path}: not readable parquet ({error}); {remedy(name)}") from None
    held = meta.get("experiment")
    defined = (registry or {}).get(name)
    if held != name or (defined is not None and not _same_kind(meta.get("source"), defined)):
        shown = f"experiment {held!r} of {meta.get('source')!r}" if meta else "no rsrl metadata"
        wanted = f"{name!r}" + (f" of {defined.source}" if defined is not None else "")
        raise VerifyError(f"{path} holds {shown}, not {wanted}: {remedy(name, meta)}")
    if defined is not None:
        problem = _configurations_differ(meta, defined)
        if problem is not None:
            raise VerifyError(
                f"{path}: {problem} than {name!r} of {defined.source} defines: {remedy(name)}"
            )
    return Verified(path, digest, meta)


def _same_kind(source: object, experiment: Experiment) -> bool:
    """Whether a table made from `source` can be `experiment`'s: a `--map` run for a `--map`
    experiment, a registry file's for a registry file's. Which file is not compared (one file
    is named relative to wherever a command ran); the configurations decide."""
    return (source == MAP_SOURCE) == (experiment.source == MAP_SOURCE)


def _configurations_differ(meta: Mapping[str, Any], experiment: Experiment) -> str | None:
    """How the configurations stored in `meta` differ from `experiment`'s, or None."""
    stored = meta.get("configurations", {})
    ids = [c.config_id for c in experiment.configurations]
    if sorted(stored) != sorted(ids):
        missing = sorted(set(ids) - set(stored)) or sorted(set(stored) - set(ids))
        return f"it holds other configurations ({missing[0]!r} differs)"
    for c in experiment.configurations:
        held = stored[c.config_id]
        parameters = {k: held.get(k) for k in FIELD_NAMES}
        if held.get("map") != c.grid.name or parameters != c.learner.to_dict():
            return f"configuration {c.config_id!r} has other parameters"
        stored_map = meta.get("maps", {}).get(c.grid.name)
        if stored_map is None or _lines(stored_map) != _lines(c.grid.text):
            return f"map {c.grid.name!r} has other cells"
    return None


def recorded_digest(table: Path) -> str:
    """The SHA-256 of `table`'s bytes, once they match its content record (else VerifyError)."""
    reason, digest = _mismatch(Path(table))
    if reason is not None:
        raise VerifyError(
            f"{table}: not the table rsrl wrote ({reason}); {remedy(Path(table).stem)}"
        )
    return digest


def _lines(text: str) -> list[str]:
    """A map's rows, whatever its line ends (a file may have been saved with ``\r\n`` since)."""
    return text.splitlines()


def verify_tables(
    data: Path, names: Sequence[str], registry: Mapping[str, Experiment] | None = None
) -> list[Verified]:
    """`verify_table` of ``data/NAME.parquet`` for each of `names`, in order."""
    return [verify_table(Path(data) / f"{name}.parquet", name, registry) for name in names]


def holds_tables(folder: Path) -> Path | None:
    """A result table directly in `folder` (a parquet file with its content record beside it),
    or None: an output folder that holds one is the results folder, not an output's."""
    for record in sorted(Path(folder).glob(".*.parquet.sha256")):
        table = record.with_name(record.name[1 : -len(".sha256")])
        if table.is_file():
            return table
    return None


def check_replaceable(path: Path, experiment: str, source: str) -> None:
    """Refuse to replace `path` when it holds a table of another experiment definition.

    A table may be replaced by a run of the same experiment from the same source (another
    number of seeds, say). A table that cannot be read is damaged and may be replaced, and so
    may a table rsrl wrote whose bytes differ from its record: what its damaged metadata says
    it holds is not evidence of another definition.
    """
    if not path.exists():
        return
    try:
        meta = read_metadata(path)
    except Exception:  # damaged: the runner reports it and writes it anew
        return
    held = (meta.get("experiment"), meta.get("source"))
    if held != (experiment, source) and unverified(path) != ALTERED:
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


def check_report_inputs(
    data: Path, names: Sequence[str], registry: Mapping[str, Experiment]
) -> list[Verified]:
    """Verify the tables `names` under `data` that a report reads together (`verify_table`),
    and that they share one protocol; the tables, verified."""
    verified = verify_tables(data, names, registry)
    own_seeds = {
        v.path
        for v in verified
        if v.name in registry and any(c.seeds is not None for c in registry[v.name].configurations)
    }
    check_combinable({v.path: v.metadata for v in verified}, own_seeds)
    return verified
