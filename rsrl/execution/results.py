"""One experiment's table with its definition, as a sweep report shows it.

The table is `DATA/<experiment>.parquet`; its title, description and claims come from the
registry (a study's files plus a user's) when the experiment is defined there, else from the
table's own metadata (a run of `rsrl run --map` or of a registry file not given).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from rsrl.execution.registry import Experiment
from rsrl.execution.store import read_metadata, read_table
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

    def heading(self) -> str:
        """Markdown: the title, the description, and what the table holds."""
        maps = ", ".join(dict.fromkeys(self.episodes["map"]))
        size = (
            f"{self.episodes['config_id'].nunique()} configurations on {maps}, "
            f"{self.metadata.get('seeds', '?')} runs each, {self.metadata.get('episodes', '?')} "
            f"learning episodes per run (root seed {self.metadata.get('root_seed', '?')})."
        )
        return "\n\n".join(part for part in (f"# {self.title}", self.description, size) if part)


def load_sweep(experiment: str, data: Path, registry: Mapping[str, Experiment]) -> Sweep:
    """The sweep `experiment` from its table under `data` and its definition in `registry`."""
    path = Path(data) / f"{experiment}.parquet"
    if not path.is_file():
        raise FileNotFoundError(f"{data}: no {path.name}; run `rsrl run {experiment}` first")
    metadata = read_metadata(path)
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
