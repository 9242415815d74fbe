"""Run experiments: plan units of work, compute what the cache lacks in parallel, write tables.

A unit is a chunk of `SEEDS_PER_UNIT` consecutive runs of one distinct configuration, so that
two cores stay busy on a figure (tens of units) while each unit is long enough to pay for its
dispatch. Identical configurations (Table I appears in several figures) share their units. Units
are cached as they finish (`rsrl.execution.cache`), so an interrupted run resumes where it stopped.
Each experiment's table is built a configuration at a time as its units arrive, into a temporary
file renamed into place once whole; a fresh table is left alone.

Backends: ``loky`` (local processes through joblib, the default) or ``dask`` (a task per unit
on the `distributed` cluster at ``scheduler``, or on a LocalCluster on 127.0.0.1 when none is
given).
Results do not depend on the backend or the number of jobs: run i always draws from
``SeedSequence(root_seed, spawn_key=(i,))``.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import os
import re
import sys
import warnings
from collections import Counter
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd
import pyarrow as pa
from joblib import Parallel, delayed, parallel_config
from tqdm import tqdm

from rsrl.execution import derived, results
from rsrl.execution.cache import Cache, unit_key
from rsrl.execution.registry import Configuration, Experiment
from rsrl.execution.runs import Chunk, Labels, episode_arrow, run_chunk
from rsrl.execution.store import read_metadata, write_tables
from rsrl.execution.units import Unit, compute
from rsrl.execution.verify import ALTERED, check_replaceable, recorded_digest, unverified
from rsrl.files import remove_stale_temporaries
from rsrl.model.rulespec import rules_identity
from rsrl.processes import bind_to_parent
from rsrl.provenance import provenance
from rsrl.statistics.summaries import Outcomes

SEEDS_PER_UNIT = 25
BACKENDS = ("loky", "dask")
CACHE_FOLDER = ".cache"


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


SCHEDULER_SCHEMES = ("tcp", "tls", "ws", "wss", "ucx", "inproc")
SCHEDULER_ADDRESS = re.compile(
    r"(?:(?P<scheme>[a-z]+)://)?(?P<host>[^\s:/]+|\[[0-9a-fA-F:]+\]):(?P<port>\d{1,5})"
)


def backend_problem(backend: str, scheduler: str | None) -> str | None:
    """Why `backend` with `scheduler` cannot run here (one line), or None when it can."""
    if backend != "dask":
        return None
    try:
        import dask.distributed  # noqa: F401
    except ImportError:
        return "--backend dask needs dask and distributed: pip install 'rsrl[dask]'"
    if scheduler is None:
        return None
    match = SCHEDULER_ADDRESS.fullmatch(scheduler)
    port = int(match["port"]) if match else 0
    if not match or not 0 < port < 65536 or (match["scheme"] or "tcp") not in SCHEDULER_SCHEMES:
        return (
            f"--scheduler = {scheduler!r} is not a scheduler address; allowed: "
            f"[SCHEME://]HOST:PORT with SCHEME one of {', '.join(SCHEDULER_SCHEMES)}, "
            "e.g. tcp://10.0.0.5:8786"
        )
    return None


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


def _workers_share_disk(settings: Settings) -> bool:
    """Local processes and a local Dask cluster write the cache themselves; remote ones don't."""
    return settings.backend == "loky" or settings.scheduler is None


def run_experiments(
    experiments: Sequence[Experiment],
    settings: Settings,
    on_written: Callable[[Path], None] | None = None,
) -> list[Path]:
    """Compute every missing unit of `experiments` and write `out/<experiment>.parquet` each.

    Tables are written one configuration at a time, each as soon as its units are in, while
    the workers compute the rest: the main process's share (building the table, its derived
    tables, compressing) runs alongside the runs instead of after them. Tables whose units are
    all cached come first; a fresh table is left alone. `on_written(path)` is called for each
    table actually (re)written. Before any work, a table of another experiment definition in a
    target's place is refused unless `settings.force`.
    """
    if not settings.force:
        for experiment in experiments:
            check_replaceable(_table_path(experiment, settings), experiment.name, experiment.source)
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
    units_of = {e.name: {(u.key, u.seeds.start) for u in plan(e.configurations, settings)}
                for e in experiments}  # fmt: skip
    readers = Counter(unit for needs in units_of.values() for unit in needs)
    waiting = {(u.key, u.seeds.start) for u in pending}
    complete_first = sorted(experiments, key=lambda e: bool(units_of[e.name] & waiting))
    paths: dict[str, Path] = {}
    workers = min(settings.jobs, len(pending))
    # Workers that share the disk store their units; this process stores the rest (its own,
    # when it computes them itself, and those of workers elsewhere).
    in_process = settings.backend == "loky" and workers <= 1
    stored = _workers_share_disk(settings) and not in_process
    with (
        tqdm(total=total_runs, unit="run", disable=not show, desc="rsrl run") as bar,
        contextlib.closing(
            # Resolved: a worker loky kept from an earlier run has that run's working folder.
            _execute(pending, settings, cache.root.resolve() if stored else None, workers)
        ) as stream,
    ):
        bar.update(total_runs - sum(len(u.seeds) for u in pending))
        by_id = {(u.key, u.seeds.start): u for u in pending}
        arrivals = _Arrivals(stream, waiting, by_id, None if stored else cache, bar)
        for experiment in complete_first:
            path, written = _write_experiment(experiment, settings, cache, arrivals)
            paths[experiment.name] = path
            if written and on_written is not None:
                on_written(path)
            for unit in units_of[experiment.name]:  # let go of what no later table needs
                readers[unit] -= 1
                if readers[unit] == 0:
                    arrivals.computed.pop(unit, None)
        arrivals.wait_for(set(waiting))  # units of fresh tables whose cache was missing
    return [paths[e.name] for e in experiments]


@dataclass
class _Arrivals:
    """The units the workers finish, in the order they finish, taken when a table needs them.

    A table being written asks for the units of its next configuration (`wait_for`); meanwhile
    the backend keeps the workers busy with the units after it.
    """

    stream: Iterator[tuple[str, range, Chunk | None]]
    waiting: set[tuple[str, int]]
    """Units pending and not yet arrived, by (unit key, first seed)."""
    pending: dict[tuple[str, int], Unit]
    """The units given to the backend, by (unit key, first seed)."""
    saving: Cache | None
    """Where this process stores the units it is handed (None: their workers stored them)."""
    bar: tqdm
    computed: dict[tuple[str, int], Chunk] = field(default_factory=dict)
    """Chunks handed over, not stored by their workers; the others are read from the cache."""

    def wait_for(self, needed: set[tuple[str, int]]) -> None:
        """Take arriving units until none of `needed` is still waiting."""
        while needed & self.waiting:
            arrived = next(self.stream, None)
            if arrived is None:
                raise RuntimeError("the backend returned fewer units than it was given")
            key, seeds, chunk = arrived
            if chunk is not None:
                if self.saving is not None:
                    self.saving.save(key, chunk, self.pending[key, seeds.start].learner)
                self.computed[key, seeds.start] = chunk
            self.waiting.discard((key, seeds.start))
            self.bar.update(len(seeds))


def _execute(
    units: Sequence[Unit], settings: Settings, cache_root: Path | None, workers: int
) -> Iterator[tuple[str, range, Chunk | None]]:
    local = settings.backend == "loky" or settings.scheduler is None
    common = {"episodes": settings.episodes, "root_seed": settings.root_seed,
              "cache_root": cache_root, "parent": os.getpid() if local else None,
              "import_path": tuple(sys.path) if local else ()}  # fmt: skip
    if settings.backend == "dask":
        yield from _on_dask(units, common, settings.scheduler, workers)
    elif workers <= 1:
        yield from (compute(u, **common) for u in units)
    else:
        tasks = (delayed(compute)(u, **common) for u in units)
        with parallel_config(backend="loky", n_jobs=workers), warnings.catch_warnings():
            # A stopped run abandons its queue of units; joblib's warning about them is not news.
            warnings.filterwarnings("ignore", message=r"\d+ tasks ", category=UserWarning)
            # One unit a batch: each reply is then one unit's few dozen bytes, one whole write
            # of the pipe (`units.compute`); a unit is long enough to pay for its dispatch.
            yield from Parallel(n_jobs=workers, batch_size=1, return_as="generator_unordered")(
                tasks
            )


def _on_dask(
    units: Sequence[Unit], common: dict, scheduler: str | None, workers: int
) -> Iterator[tuple[str, range, Chunk | None]]:
    """The units computed on the Dask cluster at `scheduler`, or on a LocalCluster of `workers`
    processes (on 127.0.0.1) when none is given; in the order they finish.

    Each unit is a task of its own, submitted by this process's client: a worker runs
    `compute` and nothing else, so it never opens a client of its own (whose clean-up, when a
    stopped run closes the cluster under it, would print a traceback).
    """
    from dask.distributed import Client, LocalCluster, as_completed

    with contextlib.ExitStack() as stack:
        if scheduler is None:
            cluster = stack.enter_context(
                LocalCluster(
                    n_workers=max(workers, 1),
                    threads_per_worker=1,
                    processes=True,
                    host="127.0.0.1",
                    dashboard_address=":0",  # any free port: never "8787 in use"
                    silence_logs=logging.CRITICAL,  # failures are reported by rsrl in one line
                )
            )
            address = cluster.scheduler_address
        else:
            address = scheduler
        client = stack.enter_context(Client(address))
        if scheduler is None:  # bind the local workers now, before their first unit
            client.run(bind_to_parent, os.getpid())
        finished = as_completed(client.map(compute, list(units), pure=False, **common))
        for future in finished:
            yield future.result()


def _load_chunks(
    configuration: Configuration, settings: Settings, cache: Cache, arrivals: _Arrivals
) -> Chunk:
    """All runs of `configuration`: from this run's results once they arrive, else the cache."""
    key = _key(configuration, settings)
    n_episodes = configuration.learner.ep_rule + settings.episodes
    seed_ranges = seed_chunks(settings.seeds_of(configuration))
    arrivals.wait_for({(key, seeds.start) for seeds in seed_ranges})
    chunks = []
    for seeds in seed_ranges:
        chunk = arrivals.computed.get((key, seeds.start)) or cache.load(
            key, seeds, n_episodes, configuration.learner
        )
        if chunk is None:  # damaged since it was written: recompute it now
            chunk = run_chunk(
                configuration.grid, configuration.learner, seeds, settings.episodes,
                settings.root_seed,
            )  # fmt: skip
            cache.save(key, chunk, configuration.learner)
        chunks.append(chunk)
    return Chunk.join(chunks)


def _table_path(experiment: Experiment, settings: Settings) -> Path:
    return settings.out / f"{experiment.name}.parquet"


def _write_experiment(
    experiment: Experiment,
    settings: Settings,
    cache: Cache,
    arrivals: _Arrivals,
) -> tuple[Path, bool]:
    """The experiment's table, and whether it was written (False: it was fresh); written one
    configuration in memory at a time, each as soon as its units arrive."""
    path = _table_path(experiment, settings)
    metadata = _metadata(experiment, settings)
    # Runs without learning episodes have nothing to analyse (the reports refuse them).
    kinds = results.derived_kinds(experiment) if settings.episodes > 0 else ()
    if not settings.force and _is_fresh(path, metadata["table_key"]):
        derived.refresh(path, kinds)
        return path, False
    deriver = derived.Deriver(kinds)

    def tables() -> Iterator[pa.Table]:
        for c in experiment.configurations:
            chunk = _load_chunks(c, settings, cache, arrivals)
            table = episode_arrow(c.grid, c.learner, chunk, Labels(c.experiment, c.config_id))
            if kinds:
                held = Outcomes(chunk.steps, chunk.returns, chunk.reached_goal, c.learner.ep_rule)
                deriver.add(table, held)
            yield table

    write_tables(tables(), path, metadata | provenance())
    if kinds:
        deriver.store(path, recorded_digest(path))
    return path, True


def _is_fresh(path: Path, table_key: str) -> bool:
    """True when `path` is the table of `table_key` and its bytes are verified as written."""
    if not path.exists():
        return False
    try:
        same = read_metadata(path).get("table_key") == table_key
    except Exception as error:  # an unreadable table is not fresh: it is rewritten
        print(f"rsrl: {path} is unreadable ({error}); rewriting it", file=sys.stderr)
        return False
    reason = unverified(path)
    if reason is not None and (same or reason == ALTERED):
        print(f"rsrl: {path} is not the table rsrl wrote ({reason}); rewriting it", file=sys.stderr)
    return same and reason is None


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
