"""One experiment's table with its definition, as a sweep report shows it.

`decide` is what every reader of an experiment's claims computes (the index's tables, the
bundle, the export): its claims decided on its run table, and their sensitivity, both read
from the table's derived tables (`rsrl.execution.derived`), not from its episodes. The table
is `DATA/<experiment>.parquet`; its title, description and claims come from the registry (a
study's files plus a user's) when the experiment is defined there, else from the table's own
metadata (a run of `rsrl run --map` or of a registry file not given).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from rsrl.execution import derived
from rsrl.execution.registry import Experiment
from rsrl.execution.verify import verify_table
from rsrl.statistics.claims import ClaimSpec


@dataclass(frozen=True)
class Sweep:
    """An experiment's table (`path`) with its run table, metadata, title, description and
    declared claims; its learning curves on demand (`curves`)."""

    name: str
    path: Path
    runs: pd.DataFrame
    metadata: dict[str, Any]
    title: str
    description: str
    claims: tuple[ClaimSpec, ...]

    def curves(self, n_boot: int, seed: int) -> pd.DataFrame:
        """The learning curves (`derived.curves`: stored at the default bootstrap)."""
        return derived.curves(self.path, n_boot=n_boot, seed=seed)


def load_sweep(experiment: str, data: Path, registry: Mapping[str, Experiment]) -> Sweep:
    """The sweep `experiment` from its table under `data` (verified: `verify_table`) and its
    definition in `registry`."""
    path = Path(data) / f"{experiment}.parquet"
    if not path.is_file():
        raise FileNotFoundError(f"{data}: no {path.name}; run `rsrl run {experiment}` first")
    metadata = dict(verify_table(path, experiment, registry).metadata)
    runs = derived.runs(path)
    stored = set(runs["experiment"].unique())
    if stored != {experiment}:
        raise ValueError(f"{path} holds experiment {sorted(stored)}, not {experiment!r}")
    defined = registry.get(experiment)
    if defined is None:
        title, description, claims = metadata.get("title", experiment), "", ()
    else:
        title, description, claims = defined.title, defined.description, defined.claims
    return Sweep(experiment, path, runs, metadata, title, description, claims)


SENSITIVITY_KEYS = ["experiment", "claim", "map", "endpoint", "count"]
"""The leading columns of a sensitivity table, also those of an empty one."""


@dataclass(frozen=True)
class Decided:
    """One experiment's run table, its declared claims decided, and their sensitivity."""

    runs: pd.DataFrame
    claims: pd.DataFrame
    sensitivity: pd.DataFrame | None
    """The claims under each convergence tolerance; None for an experiment without claims or
    on a map family (whose claims would be decided again at every tolerance, map by map)."""


def on_family(experiment: Experiment | None) -> bool:
    """Whether `experiment` runs on a family of maps."""
    return experiment is not None and any(c.family for c in experiment.configurations)


def has_sensitivity(experiment: Experiment | None) -> bool:
    """Whether `experiment`'s claims are decided under each tolerance too: when it declares
    claims and is not on a map family (whose claims would be decided again at every tolerance,
    map by map)."""
    return experiment is not None and bool(experiment.claims) and not on_family(experiment)


def families_of(experiment: Experiment | None) -> dict[str, str]:
    """The family of each of `experiment`'s maps that belongs to one (map -> family)."""
    if experiment is None:
        return {}
    return {c.grid.name: c.family for c in experiment.configurations if c.family}


def derived_kinds(experiment: Experiment | None) -> tuple[str, ...]:
    """The derived tables `experiment`'s readers need: its run table; the run tables of the
    claims' sensitivity when that is decided (`has_sensitivity`); the learning curves, except
    on map families (dozens of maps, drawn a few at a time: their curves are computed when
    first read)."""
    kinds = [derived.RUNS]
    if has_sensitivity(experiment):
        kinds.append(derived.SENSITIVITY)
    if not on_family(experiment):
        kinds.append(derived.CURVES)
    return tuple(kinds)


def decide(experiment: Experiment | None, table: Path, *, n_boot: int, seed: int) -> Decided:
    """`experiment`'s claims decided on the run table of its results `table` (Holm within the
    experiment; on its map families, family rows that decide and per-map rows that describe);
    an experiment the registry does not define (None: a ``--map`` run's table) declares none."""
    runs = derived.runs(table)
    declared = experiment.claims if experiment is not None else ()
    decided = derived.decided_claims(
        table, declared, families_of(experiment), n_boot=n_boot, seed=seed
    )
    sensitivity = (
        derived.decided_sensitivity(table, declared, n_boot=n_boot, seed=seed)
        if has_sensitivity(experiment)
        else None
    )
    return Decided(runs, decided, sensitivity)


def concat_sensitivity(tables: Sequence[pd.DataFrame | None]) -> pd.DataFrame:
    """The sensitivity tables of several experiments as one (with its columns when empty)."""
    present = [table for table in tables if table is not None]
    return (
        pd.concat(present, ignore_index=True) if present else pd.DataFrame(columns=SENSITIVITY_KEYS)
    )
