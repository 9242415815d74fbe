"""Run experiments: plan units of work, compute what the cache lacks in parallel, write tables.

A unit is a chunk of `SEEDS_PER_UNIT` consecutive runs of one distinct configuration, so that
two cores stay busy on a figure (tens of units) while each unit is long enough to pay for its
dispatch. Identical configurations (Table I appears in several figures) share their units. Units
are cached as they finish (`rsrl.cache`), so an interrupted run resumes where it stopped; each
experiment's table is written whole once all its units exist, and left alone if it is fresh.

Backends: ``loky`` (local processes, the default) or ``dask`` (joblib's dask backend, on a
`distributed` cluster at ``scheduler``, or a LocalCluster on 127.0.0.1 when none is given).
Results do not depend on the backend or the number of jobs: run i always draws from
``SeedSequence(root_seed, spawn_key=(i,))``.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import sys
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import pandas as pd
import pyarrow as pa
from joblib import Parallel, delayed, parallel_config
from tqdm import tqdm

from rsrl.cache import Cache, unit_key
from rsrl.config import LearnerConfig
from rsrl.experiments.registry import Configuration, Experiment
from rsrl.grid import Grid
from rsrl.provenance import provenance
from rsrl.rulespec import rules_identity
from rsrl.runs import Chunk, Labels, episode_arrow, run_chunk
from rsrl.store import read_metadata, remove_stale_temporaries, write_table

SEEDS_PER_UNIT = 25
BACKENDS = ("loky", "dask")
CACHE_FOLDER = ".cache"


@dataclass(frozen=True)
class Unit:
    """A chunk of runs of one distinct configuration: the grain of work and of the cache."""

    key: str
    grid: Grid
    learner: LearnerConfig
    seeds: range


@dataclass(frozen=True)
class Settings:
    """How to run: sizes, seed, parallelism, where to write, whether to recompute."""

    seeds: int
    episodes: int
    root_seed: int
    jobs: int
    out: Path
    backend: str = "loky"
    scheduler: str | None = None
    force: bool = False
    progress: bool | None = None
    override_seeds: bool = False
    """Use `seeds` even for experiments that declare their own number of runs."""

    def seeds_of(self, configuration: Configuration) -> int:
        """How many runs `configuration` gets: its experiment's own, unless overridden."""
        if configuration.seeds is None or self.override_seeds:
            return self.seeds
        return configuration.seeds


def seed_chunks(n_seeds: int, size: int = SEEDS_PER_UNIT) -> list[range]:
    """`range(n_seeds)` in consecutive chunks of `size` (the last may be shorter)."""
    return [range(lo, min(lo + size, n_seeds)) for lo in range(0, n_seeds, size)]


def plan(configurations: Sequence[Configuration], settings: Settings) -> list[Unit]:
    """The distinct units behind `configurations`, each once."""
    units: dict[tuple[str, int], Unit] = {}
    for configuration in configurations:
        key = _key(configuration, settings)
        for seeds in seed_chunks(settings.seeds_of(configuration)):
            units.setdefault(
                (key, seeds.start), Unit(key, configuration.grid, configuration.learner, seeds)
            )
    return list(units.values())


def _key(configuration: Configuration, settings: Settings) -> str:
    return unit_key(
        configuration.grid, configuration.learner, settings.root_seed, settings.episodes
    )


def _compute(
    unit: Unit, episodes: int, root_seed: int, cache_root: Path | None
) -> tuple[Unit, Chunk]:
    """Compute a unit; a worker that shares the disk stores it too (`cache_root`)."""
    chunk = run_chunk(unit.grid, unit.learner, unit.seeds, episodes, root_seed)
    if cache_root is not None:
        Cache(cache_root).save(unit.key, chunk)
    return unit, chunk


def _workers_share_disk(settings: Settings) -> bool:
    """Local processes and a local Dask cluster write the cache themselves; remote ones don't."""
    return settings.backend == "loky" or settings.scheduler is None


def run_experiments(
    experiments: Sequence[Experiment],
    settings: Settings,
    on_written: Callable[[Path], None] | None = None,
) -> list[Path]:
    """Compute every missing unit of `experiments` and write `out/<experiment>.parquet` each.

    A table is written as soon as all its units exist, so the main process writes earlier
    experiments' tables while the workers compute later ones; a fresh table is left alone.
    `on_written(path)` is called for each table actually (re)written.
    """
    cache = Cache(settings.out / CACHE_FOLDER)
    for folder in (settings.out, *cache.root.glob("*/")):
        remove_stale_temporaries(folder)
    configurations = [c for e in experiments for c in e.configurations]
    units = plan(configurations, settings)
    if settings.force:
        pending = units
    else:
        pending = [u for u in units if not cache.path(u.key, u.seeds).exists()]
    show = sys.stderr.isatty() if settings.progress is None else settings.progress
    total_runs = sum(len(u.seeds) for u in units)
    waiting = {(u.key, u.seeds.start) for u in pending}
    missing = {e.name: {(u.key, u.seeds.start) for u in plan(e.configurations, settings)} & waiting
               for e in experiments}  # fmt: skip
    computed: dict[tuple[str, int], Chunk] = {}
    paths: dict[str, Path] = {}

    def write_complete_tables() -> None:
        # Written as soon as their units are in, while the workers go on with the rest.
        for experiment in experiments:
            if experiment.name not in paths and not missing[experiment.name]:
                path, written = _write_experiment(experiment, settings, cache, computed)
                paths[experiment.name] = path
                if written and on_written is not None:
                    on_written(path)

    with tqdm(total=total_runs, unit="run", disable=not show, desc="rsrl run") as bar:
        bar.update(total_runs - sum(len(u.seeds) for u in pending))
        write_complete_tables()
        shared = _workers_share_disk(settings)
        for unit, chunk in _execute(pending, settings, cache.root if shared else None):
            if not shared:
                cache.save(unit.key, chunk)
            computed[unit.key, unit.seeds.start] = chunk
            bar.update(len(unit.seeds))
            for names in missing.values():
                names.discard((unit.key, unit.seeds.start))
            write_complete_tables()
    return [paths[e.name] for e in experiments]


def _execute(
    units: Sequence[Unit], settings: Settings, cache_root: Path | None
) -> Iterator[tuple[Unit, Chunk]]:
    arguments = (settings.episodes, settings.root_seed, cache_root)
    tasks = (delayed(_compute)(u, *arguments) for u in units)
    if settings.backend == "loky" and (settings.jobs == 1 or len(units) <= 1):
        yield from (_compute(u, *arguments) for u in units)
        return
    with _backend(settings):
        yield from Parallel(n_jobs=settings.jobs, return_as="generator_unordered")(tasks)


@contextlib.contextmanager
def _backend(settings: Settings) -> Iterator[None]:
    if settings.backend == "loky":
        with parallel_config(backend="loky", n_jobs=settings.jobs):
            yield
        return
    from dask.distributed import Client, LocalCluster

    with contextlib.ExitStack() as stack:
        if settings.scheduler is None:
            cluster = stack.enter_context(
                LocalCluster(
                    n_workers=settings.jobs,
                    threads_per_worker=1,
                    processes=True,
                    host="127.0.0.1",
                    dashboard_address=None,
                )
            )
            address = cluster.scheduler_address
        else:
            address = settings.scheduler
        stack.enter_context(Client(address))
        with parallel_config(backend="dask"):
            yield


def _load_chunks(
    configuration: Configuration,
    settings: Settings,
    cache: Cache,
    computed: dict[tuple[str, int], Chunk],
) -> Chunk:
    """All runs of `configuration`: from this run's results, else from the cache."""
    key = _key(configuration, settings)
    n_episodes = configuration.learner.ep_rule + settings.episodes
    chunks = []
    for seeds in seed_chunks(settings.seeds_of(configuration)):
        chunk = computed.get((key, seeds.start)) or cache.load(key, seeds, n_episodes)
        if chunk is None:  # damaged since it was written: recompute it now
            chunk = run_chunk(
                configuration.grid, configuration.learner, seeds, settings.episodes,
                settings.root_seed,
            )  # fmt: skip
            cache.save(key, chunk)
        chunks.append(chunk)
    return Chunk.join(chunks)


def _write_experiment(
    experiment: Experiment,
    settings: Settings,
    cache: Cache,
    computed: dict[tuple[str, int], Chunk],
) -> tuple[Path, bool]:
    """The experiment's table, and whether it was written (False: it was fresh)."""
    path = settings.out / f"{experiment.name}.parquet"
    metadata = _metadata(experiment, settings)
    if not settings.force and path.exists() and _is_fresh(path, metadata["table_key"]):
        return path, False
    tables = [
        episode_arrow(
            c.grid,
            c.learner,
            _load_chunks(c, settings, cache, computed),
            Labels(c.experiment, c.config_id),
        )
        for c in experiment.configurations
    ]
    return write_table(pa.concat_tables(tables), path, metadata | provenance()), True


def _is_fresh(path: Path, table_key: str) -> bool:
    try:
        return read_metadata(path).get("table_key") == table_key
    except Exception:  # an unreadable table is not fresh: it is rewritten
        return False


def _metadata(experiment: Experiment, settings: Settings) -> dict[str, object]:
    configurations = {
        c.config_id: {
            "map": c.grid.name,
            "swept": dict(c.swept),
            "unit_key": _key(c, settings),
            "rules_identity": rules_identity(c.learner.rules),
            **c.learner.to_dict(),
        }
        for c in experiment.configurations
    }
    maps = {c.grid.name: c.grid.text for c in experiment.configurations}
    seeds = settings.seeds_of(experiment.configurations[0])
    identity = {"configurations": configurations, "seeds": seeds}
    table_key = hashlib.sha256(json.dumps(identity, sort_keys=True).encode()).hexdigest()[:20]
    return {
        "experiment": experiment.name,
        "title": experiment.title,
        "source": experiment.source,
        "configurations": configurations,
        "maps": maps,
        "root_seed": settings.root_seed,
        "seeds": seeds,
        "episodes": settings.episodes,
        "shortest_paths": {c.grid.name: c.grid.shortest_path for c in experiment.configurations},
        "table_key": table_key,
    }


def total_steps(paths: Sequence[Path]) -> int:
    """Environment steps recorded in the tables at `paths`."""
    return sum(int(pd.read_parquet(p, columns=["steps"])["steps"].sum()) for p in paths)
