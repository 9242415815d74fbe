"""The paper as one client of the generic pipeline: `STUDY` is what it hands to the stages.

What is specific to *Reinforcement Learning for Robots Path Planning with Rule-based
Shallow-trial* lives here and nowhere else: its registries (`paper.toml`: Table I, the sweeps of
Figs. 2–5 and the claims C2–C5; `beyond.toml`: the study beyond it), its map families
(`maps/`), the requirements its maps must meet (`requirements`), Table I (`table1`), its pages
(`reports`) and the words of its index. The faces hand `STUDY` to the registry, the pages and
the bundle, which know nothing of map_a, map_b or the figures.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from rsrl.execution.registry import RegistryFile
from rsrl.paper.reports import PAPER_EXPERIMENTS, PAPER_REPORTS
from rsrl.publish.study import Study

TITLE = "Reinforcement Learning for Robots Path Planning with Rule-based Shallow-trial: recomputed"


def _table1_tables(files: Sequence[Any], frames: Mapping, *, n_boot: int, seed: int) -> Mapping:
    """Table I and its outcomes (`table1.bundle_tables`), imported when a bundle is written."""
    from rsrl.paper.table1 import bundle_tables

    return bundle_tables(files, frames, n_boot=n_boot, seed=seed)


STUDY = Study(
    name=__name__,
    title=TITLE,
    introduction=(
        "Each claim of the paper (C2–C5), and of the study beyond it (baselines, better rules, "
        "random map families), is tested on the runs under <code>data/</code>."
    ),
    registries=(
        RegistryFile.packaged(__name__, "paper.toml"),
        RegistryFile.packaged(__name__, "beyond.toml"),
    ),
    pages=PAPER_REPORTS,
    required=PAPER_EXPERIMENTS,
    claims_heading="The paper's claims and their verdicts",
    tables=_table1_tables,
    maps_figure="fig1_maps",
)
"""The paper and the study beyond it, as the generic pipeline takes them."""
