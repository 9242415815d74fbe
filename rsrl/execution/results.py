"""One experiment's table with its definition, as a sweep report shows it.

`decide` is what every reader of an experiment's claims computes from its episodes (the
index's tables, the bundle, the export): its run table, its claims decided, their sensitivity.
The table is `DATA/<experiment>.parquet`; its title, description and claims come from the
registry (a study's files plus a user's) when the experiment is defined there, else from the
table's own metadata (a run of `rsrl run --map` or of a registry file not given).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from rsrl.execution.registry import Experiment
from rsrl.execution.store import read_table
from rsrl.execution.verify import verify_table
from rsrl.statistics import claims, summaries
from rsrl.statistics.claims import ClaimSpec


@dataclass(frozen=True)
class Sweep:
    """An experiment's episode table, metadata, title, description and declared claims."""

    name: str
    episodes: pd.DataFrame
    metadata: dict[str, Any]
    title: str
    description: str
    claims: tuple[ClaimSpec, ...]


def load_sweep(experiment: str, data: Path, registry: Mapping[str, Experiment]) -> Sweep:
    """The sweep `experiment` from its table under `data` (verified: `verify_table`) and its
    definition in `registry`."""
    path = Path(data) / f"{experiment}.parquet"
    if not path.is_file():
        raise FileNotFoundError(f"{data}: no {path.name}; run `rsrl run {experiment}` first")
    metadata = dict(verify_table(path, experiment, registry).metadata)
    episodes = read_table(path)
    stored = set(episodes["experiment"].unique())
    if stored != {experiment}:
        raise ValueError(f"{path} holds experiment {sorted(stored)}, not {experiment!r}")
    defined = registry.get(experiment)
    if defined is None:
        title, description, claims = metadata.get("title", experiment), "", ()
    else:
        title, description, claims = defined.title, defined.description, defined.claims
    return Sweep(experiment, episodes, metadata, title, description, claims)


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


def decide(
    experiment: Experiment | None, episodes: pd.DataFrame, *, n_boot: int, seed: int
) -> Decided:
    """`experiment`'s claims decided on its `episodes` (Holm within the experiment); an
    experiment the registry does not define (None: a ``--map`` run's table) declares none."""
    runs = summaries.run_convergence(episodes)
    declared = experiment.claims if experiment is not None else ()
    decided = claims.claims_table(runs, declared, n_boot=n_boot, seed=seed)
    on_family = experiment is not None and any(c.family for c in experiment.configurations)
    sensitivity = (
        claims.claims_sensitivity(episodes, declared, n_boot=n_boot, seed=seed)
        if declared and not on_family
        else None
    )
    return Decided(runs, decided, sensitivity)


def concat_sensitivity(tables: Sequence[pd.DataFrame | None]) -> pd.DataFrame:
    """The sensitivity tables of several experiments as one (with its columns when empty)."""
    present = [table for table in tables if table is not None]
    return (
        pd.concat(present, ignore_index=True) if present else pd.DataFrame(columns=SENSITIVITY_KEYS)
    )
