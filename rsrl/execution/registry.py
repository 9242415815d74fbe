"""The experiment registry: base parameters, sweeps and claims, read from TOML files.

A registry file has ``[base.MAP]`` tables (a map's base parameters), ``[[experiment]]``
entries, each with a `name`, a `title`, an optional `description` (Markdown, shown at the top of
its report) and `panels`, and ``[[claim]]`` entries (`rsrl.statistics.claims.claim_from_mapping`),
each naming the experiment whose runs decide it. A study ships its own files (`RegistryFile`;
the paper's are `rsrl/paper/paper.toml` and `beyond.toml`) and hands them in; nothing here
names one. A panel names a `map` (a bundled name, or a file relative to the registry file), may
`set` parameters on top of the map's base and `vary` parameters over lists of values (their
Cartesian product). A method without a trial phase (``qlearning``, ``heuristic-init``,
``optimistic-init``) implies ``ep_rule = 0`` unless ep_rule is set or varied.

Each configuration gets a stable id, ``EXPERIMENT/MAP/PARAM=VALUE[,PARAM=VALUE]``
(``EXPERIMENT/MAP/base`` when nothing varies), that appears as a column of the results.
A user's own file (``rsrl run --experiments FILE``) is read the same way, on top of the study's
files; a map without a ``[base.MAP]`` in any of them starts from `LearnerConfig`'s defaults, as
`rsrl run --map` does.
"""

from __future__ import annotations

import itertools
import tomllib
from collections import Counter
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, replace
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from rsrl.limits import InputError, check_name, read_text
from rsrl.model.config import (
    FIELD_NAMES,
    MAX_SEEDS,
    PARAMETER_DEFAULTS,
    RULE_PHASE_METHODS,
    ConfigError,
    LearnerConfig,
    check_count,
)
from rsrl.model.families import (
    MANIFEST,
    MapFamily,
    MapGenerationError,
    generate_maps,
    load_family,
    write_family,
)
from rsrl.model.grid import BUNDLED_MAPS, Grid, MapError, load_map
from rsrl.statistics.claims import ClaimError, ClaimSpec, claim_from_mapping

EXPERIMENT_KEYS = ("name", "title", "description", "seeds", "panels")
PANEL_KEYS = ("map", "family", "set", "vary")
FAMILY_FOLDER_KEY = "folder"
MAP_SOURCE = "--map"
"""The source of a one-configuration experiment of `rsrl run --map` or `rsrl.run` (`single`)."""


class RegistryError(InputError):
    """A registry entry that cannot be used; the message names the file and the entry."""


@dataclass(frozen=True)
class Configuration:
    """One curve of a figure: a map, learner parameters and what the sweep varied."""

    experiment: str
    config_id: str
    grid: Grid
    learner: LearnerConfig
    swept: tuple[tuple[str, Any], ...]
    seeds: int | None = None
    """The experiment's own number of runs (``seeds = N`` in its entry); None: the run's."""
    family: str | None = None
    """The map family the map was drawn from, when the panel named one."""


@dataclass(frozen=True)
class Experiment:
    """A named list of configurations (a paper figure, or a user's sweep)."""

    name: str
    title: str
    configurations: tuple[Configuration, ...]
    source: str
    description: str = ""
    claims: tuple[ClaimSpec, ...] = ()
    """The claims that this experiment's runs decide, in declaration order."""


def format_value(value: Any) -> str:
    """A parameter value as it appears in configuration ids."""
    return repr(value) if isinstance(value, float) else str(value)


@dataclass(frozen=True)
class RegistryFile:
    """A registry file that a study ships: its name in messages, its text, and the folder that
    its relative map and family paths are read against."""

    name: str
    text: str
    folder: Path

    @classmethod
    def packaged(cls, package: str, name: str) -> RegistryFile:
        """The file `name` shipped in the Python package `package`."""
        folder = resources.files(package)
        return cls(name, folder.joinpath(name).read_text(encoding="utf-8"), Path(str(folder)))


def bases_of(files: Iterable[RegistryFile]) -> dict[str, LearnerConfig]:
    """The ``[base.MAP]`` configurations of `files`; a later file's base of a map wins."""
    bases: dict[str, LearnerConfig] = {}
    for file in files:
        try:
            tables = tomllib.loads(file.text).get("base", {})
        except tomllib.TOMLDecodeError as error:
            raise RegistryError(f"{file.name}: not valid TOML ({error})") from None
        if not isinstance(tables, Mapping):
            raise RegistryError(f"{file.name}: 'base' must be tables [base.MAP]")
        for name, params in tables.items():
            bases[name] = _learner(file.name, f"base.{name}", params)
    return bases


def base_config(
    map_name: str, method: str = "rsrl", bases: Mapping[str, LearnerConfig] | None = None
) -> LearnerConfig:
    """A map's base parameters among `bases` (else `LearnerConfig`'s defaults), for `method`."""
    base = (bases or {}).get(map_name, LearnerConfig())
    if method in RULE_PHASE_METHODS:
        return base.with_changes(method=method)
    return base.with_changes(method=method, ep_rule=0)


def load_registry(
    extra: Iterable[Path] = (), builtin: Sequence[RegistryFile] = ()
) -> dict[str, Experiment]:
    """The experiments of a study's `builtin` files plus those of each user file in `extra`.

    Each file starts from the bases of the built-in files before it (a user's file: from all of
    them), and its own ``[base.MAP]`` tables override those for its experiments.
    """
    experiments: dict[str, Experiment] = {}
    for index, file in enumerate(builtin):
        inherited = bases_of(builtin[:index])
        experiments |= read_registry(file.text, file.name, file.folder, inherited)
    inherited = bases_of(builtin)
    for path in extra:
        path = Path(path)
        try:
            text = read_text(path, "experiments file")
        except InputError as error:
            raise RegistryError(str(error)) from None
        read = read_registry(text, str(path), path.parent, inherited)
        for name, experiment in read.items():
            if name in experiments:
                raise RegistryError(
                    f"{path}: experiment {name!r} is already defined in {experiments[name].source}"
                )
            experiments[name] = experiment
        _check_map_names(str(path), [c for e in experiments.values() for c in e.configurations])
    return experiments


def read_registry(
    text: str,
    source: str,
    base_dir: Path | None,
    inherited: Mapping[str, LearnerConfig] | None = None,
) -> dict[str, Experiment]:
    """Parse and validate one registry file's text into experiments by name; maps without a
    ``[base.MAP]`` of the file's own start from `inherited` (else `LearnerConfig`'s defaults)."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise RegistryError(f"{source}: not valid TOML ({error})") from None
    _only_keys(source, "the file", data, ("base", "experiment", "claim", "map_family"))
    families = _families(source, data.get("map_family", []), base_dir)
    bases = dict(inherited or {})
    base_tables = data.get("base", {})
    if not isinstance(base_tables, Mapping):
        raise RegistryError(f"{source}: 'base' must be tables [base.MAP]")
    for name, params in base_tables.items():
        bases[name] = _learner(source, f"base.{name}", params)
    entries = data.get("experiment", [])
    if not isinstance(entries, list):
        raise RegistryError(f"{source}: 'experiment' must be an array of tables [[experiment]]")
    experiments: dict[str, Experiment] = {}
    for index, entry in enumerate(entries, start=1):
        where = f"experiment {index}"
        if not isinstance(entry, Mapping):
            raise RegistryError(f"{source}: {where} is not a table")
        _only_keys(source, where, entry, EXPERIMENT_KEYS)
        name = entry.get("name")
        try:  # a name is also a file name (OUT/<name>.parquet): the one rule of every name
            check_name("name", name)
        except InputError as error:
            raise RegistryError(f"{source}: {where}: {error}") from None
        if name in experiments:
            raise RegistryError(f"{source}: experiment {name!r} is defined twice")
        panels = entry.get("panels")
        if not isinstance(panels, list) or not panels:
            raise RegistryError(f"{source}: experiment {name!r} needs a non-empty list of panels")
        configurations: list[Configuration] = []
        for number, panel in enumerate(panels, start=1):
            configurations.extend(
                _panel(
                    source,
                    f"experiment {name!r} panel {number}",
                    name,
                    panel,
                    bases,
                    base_dir,
                    families,
                )
            )
        own_seeds = entry.get("seeds")
        if own_seeds is not None:
            try:
                check_count("seeds", own_seeds, minimum=1, maximum=MAX_SEEDS)
            except ConfigError as error:
                raise RegistryError(f"{source}: experiment {name!r}: {error}") from None
            configurations = [replace(c, seeds=own_seeds) for c in configurations]
        _check_map_names(source, configurations)
        _check_distinct(source, name, configurations)
        experiments[name] = Experiment(
            name=name,
            title=str(entry.get("title", name)),
            configurations=tuple(configurations),
            source=source,
            description=str(entry.get("description", "")),
        )
    return _with_claims(source, data.get("claim", []), experiments)


def _with_claims(
    source: str, entries: Any, experiments: dict[str, Experiment]
) -> dict[str, Experiment]:
    """`experiments` with the file's ``[[claim]]`` entries attached to the experiment each names."""
    if not isinstance(entries, list) or not all(isinstance(e, Mapping) for e in entries):
        raise RegistryError(f"{source}: 'claim' must be an array of tables [[claim]]")
    for entry in entries:
        try:
            claim = claim_from_mapping(entry, source)
        except ClaimError as error:
            raise RegistryError(str(error)) from None
        experiment = experiments.get(claim.experiment)
        if experiment is None:
            raise RegistryError(
                f"{source}: claim {claim.id!r} names experiment {claim.experiment!r}, "
                f"which this file does not define; defined: {', '.join(experiments) or 'none'}"
            )
        swept = {name for c in experiment.configurations for name, _ in c.swept}
        if claim.parameter not in swept:
            raise RegistryError(
                f"{source}: claim {claim.id!r} is about {claim.parameter!r}, which experiment "
                f"{experiment.name!r} does not vary; it varies: "
                f"{', '.join(sorted(swept)) or 'nothing'}"
            )
        for name, value in getattr(claim, "where", ()):
            found = sorted(
                {format_value(getattr(c.learner, name)) for c in experiment.configurations}
            )
            if format_value(value) not in found:
                raise RegistryError(
                    f"{source}: claim {claim.id!r}: where.{name} = {value!r} matches no "
                    f"configuration of experiment {experiment.name!r}; it has: {', '.join(found)}"
                )
        experiments[claim.experiment] = replace(experiment, claims=(*experiment.claims, claim))
    return experiments


def _panel(
    source: str,
    where: str,
    experiment: str,
    panel: Any,
    bases: Mapping[str, LearnerConfig],
    base_dir: Path | None,
    families: Mapping[str, list[Grid]],
) -> list[Configuration]:
    """The configurations of one panel: each map (one, or each of a family) × each combination."""
    if not isinstance(panel, Mapping):
        raise RegistryError(f"{source}: {where} is not a table")
    _only_keys(source, where, panel, PANEL_KEYS)
    grids = _panel_maps(source, where, panel, base_dir, families)
    fixed, vary = panel.get("set", {}), panel.get("vary", {})
    for key, table in (("set", fixed), ("vary", vary)):
        if not isinstance(table, Mapping):
            raise RegistryError(f"{source}: {where}: '{key}' must be a table of parameters")
    for key in (*fixed, *vary):
        if key not in FIELD_NAMES:
            raise RegistryError(
                f"{source}: {where}: unknown parameter {key!r}; allowed: {', '.join(FIELD_NAMES)}"
            )
    for key, values in vary.items():
        if not isinstance(values, list) or not values:
            raise RegistryError(f"{source}: {where}: vary.{key} must be a non-empty list")
    names = list(vary)
    configurations = []
    for grid in grids:
        base = bases.get(grid.name, LearnerConfig())
        for values in itertools.product(*(vary[n] for n in names)):
            swept = tuple(zip(names, values, strict=True))
            changes = {**fixed, **dict(swept)}
            method = changes.get("method", base.method)
            if method not in RULE_PHASE_METHODS and "ep_rule" not in changes:
                changes["ep_rule"] = 0
            given = ",".join(f"{n}={v!r}" for n, v in swept) or "base"
            try:
                learner = base.with_changes(**changes)
            except ConfigError as error:
                raise RegistryError(f"{source}: {where} ({given}): {error}") from None
            # Ids and labels from the values as configured (1 and 1.0 are one alpha, 1.0).
            swept = tuple((n, getattr(learner, n)) for n in names)
            label = ",".join(f"{n}={format_value(v)}" for n, v in swept) or "base"
            configurations.append(
                Configuration(
                    experiment=experiment,
                    config_id=f"{experiment}/{grid.name}/{label}",
                    grid=grid,
                    learner=learner,
                    swept=swept,
                    family=panel.get("family"),
                )
            )
    return configurations


def _panel_maps(
    source: str,
    where: str,
    panel: Mapping[str, Any],
    base_dir: Path | None,
    families: Mapping[str, list[Grid]],
) -> list[Grid]:
    """The panel's maps: its `map`, or every map of its `family`."""
    if ("map" in panel) == ("family" in panel):
        raise RegistryError(
            f"{source}: {where} needs a map (one of {', '.join(BUNDLED_MAPS)} or a file) or a "
            "family (a [[map_family]] name), not both"
        )
    if "family" in panel:
        name = panel["family"]
        if name not in families:
            raise RegistryError(
                f"{source}: {where}: family {name!r} is not declared; declared: "
                f"{', '.join(families) or 'none'}"
            )
        return families[name]
    map_spec = panel["map"]
    if not isinstance(map_spec, str):
        raise RegistryError(f"{source}: {where}: map must be a name or a file")
    if map_spec not in BUNDLED_MAPS and base_dir is not None:
        map_spec = str(base_dir / map_spec)
    try:
        return [load_map(map_spec)]
    except MapError as error:
        raise RegistryError(f"{source}: {where}: {error}") from None


def _families(source: str, entries: Any, base_dir: Path | None) -> dict[str, list[Grid]]:
    """The maps of each ``[[map_family]]``: read from its `folder` if that holds this family,
    else generated (and written to the folder, when one is named)."""
    if not isinstance(entries, list) or not all(isinstance(e, Mapping) for e in entries):
        raise RegistryError(f"{source}: 'map_family' must be an array of tables [[map_family]]")
    families: dict[str, list[Grid]] = {}
    for entry in entries:
        declared = {k: v for k, v in entry.items() if k != FAMILY_FOLDER_KEY}
        try:
            spec = MapFamily.from_mapping(declared, source)
        except MapGenerationError as error:
            raise RegistryError(str(error)) from None
        if spec.name in families:
            raise RegistryError(f"{source}: map_family {spec.name!r} is declared twice")
        folder = entry.get(FAMILY_FOLDER_KEY)
        if folder is not None:
            folder = Path(folder) if base_dir is None else base_dir / folder
        families[spec.name] = _family_maps(source, spec, folder)
    return families


def _family_maps(source: str, spec: MapFamily, folder: Path | None) -> list[Grid]:
    if folder is not None and (folder / MANIFEST).is_file():
        try:
            stored, grids = load_family(folder)
        except MapGenerationError as error:
            raise RegistryError(f"{source}: map_family {spec.name!r}: {error}") from None
        if stored != spec:
            raise RegistryError(
                f"{source}: map_family {spec.name!r}: {folder} holds another family "
                f"({stored.to_mapping()}); remove the folder to generate this one"
            )
        return grids
    try:
        maps = generate_maps(spec)
    except MapGenerationError as error:
        raise RegistryError(f"{source}: map_family {spec.name!r}: {error}") from None
    if folder is not None:
        write_family(spec, maps, folder)
    return [m.grid for m in maps]


def _check_distinct(source: str, name: str, configurations: Sequence[Configuration]) -> None:
    """Refuse an experiment that holds one configuration twice: under one id, or one learner on
    one map under two ids (its runs would be computed once and shown as two curves)."""
    ids = Counter(c.config_id for c in configurations)
    duplicate = next((i for i, n in ids.items() if n > 1), None)
    if duplicate is not None:
        raise RegistryError(f"{source}: experiment {name!r} has configuration {duplicate!r} twice")
    seen: dict[tuple[Any, ...], str] = {}
    for c in configurations:
        cells = (c.grid.obstacles.tobytes(), c.grid.obstacles.shape, c.grid.start, c.grid.goal)
        identity = (*cells, c.learner)
        other = seen.setdefault(identity, c.config_id)
        if other != c.config_id:
            raise RegistryError(
                f"{source}: experiment {name!r}: {other!r} and {c.config_id!r} are one "
                "configuration (the same map and parameters); keep one of them"
            )


def _check_map_names(source: str, configurations: Iterable[Configuration]) -> None:
    """Refuse two different maps under one name: tables and analysis key maps by name.

    `source` is the file just read, in which the second of the two must be.
    """
    seen: dict[str, Grid] = {}
    for c in configurations:
        other = seen.setdefault(c.grid.name, c.grid)
        same_cells = np.array_equal(other.obstacles, c.grid.obstacles)  # line ends aside
        if not same_cells or (other.start, other.goal) != (c.grid.start, c.grid.goal):
            raise RegistryError(
                f"{source}: two different maps are named {c.grid.name!r}; rename one file"
            )


def _learner(source: str, where: str, params: Any) -> LearnerConfig:
    if not isinstance(params, Mapping):
        raise RegistryError(f"{source}: [{where}] is not a table")
    for key in params:
        if key not in FIELD_NAMES:
            raise RegistryError(
                f"{source}: [{where}]: unknown parameter {key!r}; allowed: {', '.join(FIELD_NAMES)}"
            )
    try:
        return LearnerConfig(**params)
    except ConfigError as error:
        raise RegistryError(f"{source}: [{where}]: {error}") from None


def _only_keys(source: str, where: str, table: Mapping[str, Any], allowed: Iterable[str]) -> None:
    allowed = tuple(allowed)
    for key in table:
        if key not in allowed:
            raise RegistryError(
                f"{source}: {where}: unknown key {key!r}; allowed: {', '.join(allowed)}"
            )


def select(experiments: Mapping[str, Experiment], names: Iterable[str]) -> list[Experiment]:
    """The experiments named (``all`` for every one), in the order given, without repeats."""
    chosen: list[str] = []
    for name in names:
        expanded = list(experiments) if name == "all" else [name]
        for item in expanded:
            if item not in experiments:
                raise RegistryError(
                    f"unknown experiment {item!r}; allowed: {', '.join([*experiments, 'all'])}"
                )
            if item not in chosen:
                chosen.append(item)
    return [experiments[name] for name in chosen]


def single(grid: Grid, learner: LearnerConfig, name: str | None = None) -> Experiment:
    """One configuration as an experiment, as `rsrl run --map` and `rsrl.run` make it.

    Named ``MAP_METHOD`` (``MAP_METHOD_LEARNER`` for a learner other than Q-learning) unless
    `name` is given; its configuration id is ``NAME/MAP/METHOD``.
    """
    if name is None:
        other = "" if learner.learner == PARAMETER_DEFAULTS["learner"] else f"_{learner.learner}"
        name = f"{grid.name}_{learner.method}{other}"
    check_name("name", name)
    config_id = f"{name}/{grid.name}/{learner.method}"
    configuration = Configuration(name, config_id, grid, learner, ())
    return Experiment(name, name, (configuration,), MAP_SOURCE)
