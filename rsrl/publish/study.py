"""A study: what plugs into the generic pipeline — its registries, pages, index text and tables.

The generic stages name no study. A study (the paper is one: `rsrl.paper.STUDY`) declares its
registry files, its pages in the index's order, what its index says, the experiments its
tables need, and any tables of its own for the bundle; the faces (`rsrl.cli`, `rsrl.api`) hand
it to the registry, the pages and the bundle. A study is named by an import path (a module that
holds ``STUDY``, or ``module:NAME``), which is how a notebook executed for one of its pages
finds it again. A user's own experiments (a registry file given with ``--experiments``) join a
study's as extra registry files.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

from rsrl.execution.registry import (
    Experiment,
    RegistryFile,
    base_config,
    bases_of,
    load_registry,
)
from rsrl.model.config import LearnerConfig

NOTEBOOKS = Path(__file__).resolve().parent / "notebooks"
"""The notebooks the publishing stage ships (package data): a real folder, not a resource
reader, because a kernel runs each notebook with its folder as the working directory."""
SWEEP_NOTEBOOK = NOTEBOOKS / "sweep.ipynb"
"""The generic notebook that renders any experiment as a page."""


@dataclass(frozen=True)
class Report:
    """A page: `notebook` (a file) executed with `parameters`, reading `experiments`' tables."""

    name: str
    title: str
    notebook: Path
    experiments: tuple[str, ...]
    parameters: Mapping[str, Any] = field(default_factory=dict)


def sweep_report(experiment: str, title: str, name: str | None = None) -> Report:
    """The generic sweep notebook on `experiment`, as page `name` (default: the experiment's)."""
    return Report(
        name or experiment, title, SWEEP_NOTEBOOK, (experiment,), {"experiment": experiment}
    )


ExtraTables = Callable[..., Mapping[str, Any]]
"""``tables(files, frames, n_boot=, seed=)``: a study's own bundle tables (name -> Table), from
the bundle's data files and their episode frames by experiment."""


@dataclass(frozen=True)
class Study:
    """What a study hands to the generic stages; every field is declared by the study."""

    name: str
    """Its import path (`load_study` finds the study again from it)."""
    title: str
    """The heading of its index page."""
    introduction: str
    """The index's first paragraph (HTML): what is being checked, in the study's words."""
    registries: tuple[RegistryFile, ...]
    """Its registry files, read in order before a user's; the first ones' ``[base.MAP]``
    tables are the base parameters of those maps everywhere."""
    pages: Mapping[str, Report]
    """Its pages by name, in the order the index lists them."""
    required: tuple[str, ...] = ()
    """The experiments whose tables `rsrl report` needs before it writes the index."""
    claims_heading: str = "Claims and their verdicts"
    """The heading of the bundle's `claims.md`."""
    tables: ExtraTables | None = None
    """Its own tables for the bundle, beside the generic ones (None: none)."""
    maps_figure: str | None = None
    """The file stem of the bundle's figure of every map the bundle's data use (None: none)."""

    def registry(self, extra: Iterable[Path] = ()) -> dict[str, Experiment]:
        """The study's experiments plus those of each user registry file in `extra`."""
        return load_registry(extra, self.registries)

    @cached_property
    def bases(self) -> dict[str, LearnerConfig]:
        """The base parameters its registry files give each map."""
        return bases_of(self.registries)

    def base_config(self, map_name: str, method: str = "rsrl") -> LearnerConfig:
        """`map_name`'s base parameters in this study (the defaults for any other map)."""
        return base_config(map_name, method, self.bases)

    def defines(self, experiment: Experiment) -> bool:
        """Whether `experiment` comes from one of the study's own registry files."""
        return experiment.source in {file.name for file in self.registries}


def load_study(name: str) -> Study:
    """The study at import path `name` (``module`` holding ``STUDY``, or ``module:NAME``)."""
    module, _, attribute = name.partition(":")
    study = getattr(importlib.import_module(module), attribute or "STUDY", None)
    if not isinstance(study, Study):
        raise ValueError(f"{name}: not a study (a module holding STUDY, or module:NAME)")
    return study
