"""Derived tables: what every reader of a results table computes from its episodes, computed once.

Each results table ``DATA/NAME.parquet`` has, beside it under ``DATA/derived/``:

- ``NAME.runs.parquet``: the run table, `summaries.run_convergence` of the episodes;
- ``NAME.sensitivity.parquet``: the run table at each tolerance of
  `claims.SENSITIVITY_TOLERANCES` (column `tolerance`), what the claims' sensitivity reads;
- ``NAME.curves.parquet``: the learning curves, `summaries.learning_curves` at the default
  bootstrap (`inference.N_BOOTSTRAP` replicates, seed `CURVES_SEED`);
- ``NAME.claims.parquet``: the experiment's declared claims decided on its run table
  (`claims.claims_table`), written by the first reader that decides them (`decided_claims`)
  and keyed, beyond the two keys below, by the claims' definitions, the map families and the
  bootstrap's replicates and seed, so that the pages, the index and the exports decide each
  experiment's claims once;
- ``NAME.claims_sensitivity.parquet``: the same claims' verdicts at each tolerance
  (`claims.claims_sensitivity`), and ``NAME.summary.parquet``: the per-configuration summary
  (`summaries.config_summary`), kept the same way by their first reader (`decided_sensitivity`,
  `config_summary`);
- ``NAME.cost_optima.parquet``, ``NAME.improvements.parquet`` and ``NAME.effects.parquet``: the
  bootstrap analyses a page shows beside the verdicts (`claims.cost_optimum_table` of the
  needs-more claims, `comparisons.family_improvements`, `comparisons.paired_effects`), kept the
  same way under a key of their arguments (`cost_optima`, `family_improvements`,
  `paired_effects`), so that a page rendered again does not draw their thousands of replicates
  again.

They are written whole with a SHA-256 record beside them, like the results tables
(`rsrl.execution.store`), and carry the SHA-256 of the episode table they come from and the
`analysis_version`: a hash of the code (syntax trees: comments do not count) of the statistics
they call and everything those import (`rsrl.execution.sources`), so an edit of a definition
recomputes them and nothing else does. A derived table is used only if its bytes match its
record and both keys match; else it is computed again from the episodes and stored, by
whoever asks first.

The statistics are called one configuration at a time: every row of a run table or a curve is
a function of one configuration's runs, and the order of the configurations is the one the
same function gives on the first run of each (so the result is the function's own on the whole
table, `tests/test_derived.py`), in a few hundred MB for the largest study. The runner derives
what a table's readers need as it writes the table (`Deriver`), from the arrays in memory.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from functools import cache, partial
from itertools import pairwise
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from rsrl.execution import sources
from rsrl.execution.runs import as_read
from rsrl.execution.store import read_metadata, read_table, write_table
from rsrl.execution.verify import recorded_digest, unverified
from rsrl.provenance import provenance
from rsrl.statistics import claims, comparisons, endpoints, inference, summaries

FOLDER = "derived"
"""The folder, beside the results tables, of their derived tables."""
FORMAT = 1
"""Version of the derived files' layout: part of `analysis_version`."""
ANALYSIS_MODULES = (
    "rsrl.statistics.summaries",
    "rsrl.statistics.claims",
    "rsrl.statistics.comparisons",
)
"""The statistics the derived tables are computed by (and, through their imports, everything
those run): the roots of `analysis_version`."""
CURVES_SEED = 0
"""Seed of the stored curves' bootstrap (the pages' default)."""
RUNS, SENSITIVITY, CURVES, CLAIMS = "runs", "sensitivity", "curves", "claims"
CLAIMS_SENSITIVITY, SUMMARY = "claims_sensitivity", "summary"
COST_OPTIMA, IMPROVEMENTS, EFFECTS = "cost_optima", "improvements", "effects"
KINDS = (RUNS, SENSITIVITY, CURVES)
"""The kinds derived from the episodes (the claims are derived from the run table)."""


@cache
def analysis_version() -> str:
    """A hash of `FORMAT` and of the code of `ANALYSIS_MODULES` and all they import."""
    code = sources.code_digest(sources.module_files(ANALYSIS_MODULES))
    return hashlib.sha256(f"{FORMAT}:{code}".encode()).hexdigest()[:20]


@dataclass(frozen=True)
class _Part:
    """One function of the episodes that a derived table is made of."""

    key: tuple[object, ...]
    """Parts of equal key are the same function: computed once for every kind that has it
    (the run table is the sensitivity's part at the default tolerance)."""
    compute: Callable[[summaries.Learning], pd.DataFrame]
    ordering: Callable[[pd.DataFrame], pd.DataFrame]
    """The same function where only the order of its configurations is wanted, at less cost
    (one bootstrap replicate instead of thousands; the run table at the default tolerance,
    since a tolerance changes a run's endpoints, not which row is whose)."""
    ordering_key: tuple[object, ...]
    """Parts of equal ordering key order their configurations alike: asked once."""


def _run_table(tolerance: float) -> _Part:
    at = partial(summaries.run_convergence, tolerance=tolerance)
    return _Part(
        ("run_convergence", tolerance), at, summaries.run_convergence, ("run_convergence",)
    )


def _parts(kind: str) -> dict[str, _Part]:
    """The functions of the episodes a derived table of `kind` is made of, by part name."""
    if kind == RUNS:
        return {RUNS: _run_table(endpoints.TOLERANCE)}
    if kind == SENSITIVITY:
        return {f"{t:g}": _run_table(t) for t in claims.SENSITIVITY_TOLERANCES}
    curves = partial(summaries.learning_curves, seed=CURVES_SEED)
    full, one = partial(curves, n_boot=inference.N_BOOTSTRAP), partial(curves, n_boot=1)
    return {CURVES: _Part(("learning_curves",), full, one, ("learning_curves",))}


def derived_path(table: Path, kind: str) -> Path:
    """Where the derived table `kind` of results table `table` lives."""
    table = Path(table)
    return table.parent / FOLDER / f"{table.stem}.{kind}.parquet"


BATCH_ROWS = 500_000
"""Episode rows the statistics are given at once: enough configurations that the calls are
few, few enough that their memory stays at a few hundred MB."""


@dataclass
class Deriver:
    """Derived tables of one results table, fed one configuration's episodes at a time.

    The episodes come as read (pandas), or as the runner builds them (Arrow) with their
    `summaries.Outcomes`, the arrays the runner holds: then only each run's first row is
    converted, once per batch, and no row is sorted (`summaries.learning_of_runs`). Each part
    is computed a batch of configurations at a time and its rows put in the order of
    configurations once, at the end.
    """

    kinds: tuple[str, ...]
    _results: dict[tuple[str, str], list[pd.DataFrame]] = field(default_factory=dict)
    _batch: list[pd.DataFrame | tuple[pa.Table, summaries.Outcomes]] = field(default_factory=list)
    _firsts: list[pd.DataFrame | pa.Table] = field(default_factory=list)

    def add(
        self, episodes: pd.DataFrame | pa.Table, outcomes: summaries.Outcomes | None = None
    ) -> None:
        """Take the episodes of one configuration (all its runs): a frame as read, or the Arrow
        table the runner builds with its `outcomes`."""
        if isinstance(episodes, pa.Table):
            if outcomes is None:
                raise ValueError("episodes built in Arrow come with their outcomes")
            n_runs, n_episodes = outcomes.steps.shape
            self._batch.append((episodes.take(np.arange(n_runs) * n_episodes), outcomes))
            seeds = episodes.column("seed")
            self._firsts.append(episodes.filter(pc.equal(seeds, seeds[0])))
        else:
            self._batch.append(episodes)
            self._firsts.append(episodes[episodes["seed"] == episodes["seed"].iloc[0]])
        if sum(_rows(piece) for piece in self._batch) >= BATCH_ROWS:
            self._compute()

    def _compute(self) -> None:
        """Every part on the configurations taken since the last call."""
        if not self._batch:
            return
        if isinstance(self._batch[0], tuple):
            runs = as_read(pa.concat_tables([first for first, _ in self._batch]))
            batch = summaries.learning_of_runs(runs, [outcomes for _, outcomes in self._batch])
        else:
            batch = summaries.learning(_frame(self._batch))  # sorted once
        self._batch = []
        done: dict[tuple[object, ...], pd.DataFrame] = {}
        for kind in self.kinds:
            for name, part in _parts(kind).items():
                if part.key not in done:
                    done[part.key] = part.compute(batch)
                self._results.setdefault((kind, name), []).append(done[part.key])

    def tables(self) -> dict[str, pd.DataFrame]:
        """Each kind's table, configurations in the order its functions give them."""
        if not self._firsts:
            raise ValueError("no configuration was given")
        self._compute()
        sample = _frame(self._firsts)
        orders: dict[tuple[object, ...], np.ndarray] = {}
        made = {}
        for kind in self.kinds:
            frames = []
            for name, part in _parts(kind).items():
                if part.ordering_key not in orders:
                    orders[part.ordering_key] = part.ordering(sample)["config_id"].unique()
                order = orders[part.ordering_key]
                rank = pd.Series(np.arange(len(order)), index=order)
                frame = pd.concat(self._results[kind, name], ignore_index=True)
                rows = np.argsort(rank.loc[frame["config_id"]].to_numpy(), kind="stable")
                frame = frame.take(rows).reset_index(drop=True)
                frames.append(frame.assign(tolerance=float(name)) if kind == SENSITIVITY else frame)
            made[kind] = pd.concat(frames, ignore_index=True)
        return made

    def store(self, table: Path, table_sha256: str) -> list[Path]:
        """Write every kind beside `table`, keyed by its SHA-256; the paths written."""
        return [_write(table, kind, frame, table_sha256) for kind, frame in self.tables().items()]


def _rows(piece: pd.DataFrame | tuple[pa.Table, summaries.Outcomes]) -> int:
    """Episode rows of a piece of a batch."""
    return piece[1].steps.size if isinstance(piece, tuple) else len(piece)


def _frame(pieces: list[pd.DataFrame | pa.Table]) -> pd.DataFrame:
    """Episode pieces of one kind (all read, or all built in Arrow) as one DataFrame."""
    if isinstance(pieces[0], pa.Table):
        return as_read(pa.concat_tables(pieces))
    return pd.concat(pieces, ignore_index=True)


def _write(table: Path, kind: str, frame: pd.DataFrame, table_sha256: str) -> Path:
    metadata = {
        "derived": kind,
        "table": Path(table).name,
        "table_sha256": table_sha256,
        "analysis_version": analysis_version(),
        **({"n_boot": inference.N_BOOTSTRAP, "seed": CURVES_SEED} if kind == CURVES else {}),
        **provenance(),
    }
    return write_table(frame, derived_path(table, kind), metadata)


def is_fresh(table: Path, kind: str, table_sha256: str) -> bool:
    """Whether the stored `kind` of `table` is whole, of these episodes and this analysis."""
    path = derived_path(table, kind)
    if not path.is_file() or unverified(path) is not None:
        return False
    try:
        metadata = read_metadata(path)
    except (OSError, pa.ArrowException):
        return False
    return (
        metadata.get("table_sha256") == table_sha256
        and metadata.get("analysis_version") == analysis_version()
    )


def configurations(table: Path) -> Iterator[pd.DataFrame]:
    """The episode rows of `table`, one configuration at a time, read a row group at a time (rsrl
    writes a table one configuration after the other); a table whose configurations are not
    contiguous (not written by rsrl) is given whole, as one."""
    ids = pq.ParquetFile(table, read_dictionary=["config_id"]).read(columns=["config_id"])
    codes = ids.unify_dictionaries().column(0).combine_chunks().indices
    codes = codes.to_numpy(zero_copy_only=False)
    starts = np.flatnonzero(np.diff(codes, prepend=-1) != 0)
    if len(np.unique(codes[starts])) < len(starts):
        yield read_table(table)
        return
    handle = pq.ParquetFile(table)
    pending: list[pd.DataFrame] = []
    for group in range(handle.num_row_groups):
        rows = handle.read_row_group(group).to_pandas()
        ids = rows["config_id"].to_numpy()
        cuts = [0, *np.flatnonzero(ids[1:] != ids[:-1]) + 1, len(rows)]
        for low, high in pairwise(cuts):
            piece = rows.iloc[low:high]
            if pending and pending[0]["config_id"].iloc[0] != piece["config_id"].iloc[0]:
                yield pd.concat(pending, ignore_index=True)
                pending = []
            pending.append(piece)
    if pending:
        yield pd.concat(pending, ignore_index=True)


def refresh(table: Path, kinds: Iterable[str] = KINDS) -> list[Path]:
    """Compute and store the `kinds` of `table` that are not fresh (and any other stored one
    gone stale with them, read in the same pass); the paths written."""
    digest = recorded_digest(table)
    stale = [kind for kind in kinds if not is_fresh(table, kind, digest)]
    if not stale:
        return []
    stale += [
        kind
        for kind in KINDS
        if kind not in stale
        and derived_path(table, kind).exists()
        and not is_fresh(table, kind, digest)
    ]
    deriver = Deriver(tuple(stale))
    for episodes in configurations(table):
        deriver.add(episodes)
    return deriver.store(table, digest)


def _read(table: Path, kind: str) -> pd.DataFrame:
    refresh(table, (kind,))
    return read_table(derived_path(table, kind))


def runs(table: Path) -> pd.DataFrame:
    """The run table of results table `table` (`summaries.run_convergence` of its episodes)."""
    return _read(table, RUNS)


def runs_by_tolerance(table: Path) -> dict[float, pd.DataFrame]:
    """The run table of `table` at each tolerance of `claims.SENSITIVITY_TOLERANCES`."""
    frame = _read(table, SENSITIVITY)
    return {
        tolerance: group.drop(columns="tolerance").reset_index(drop=True)
        for tolerance, group in frame.groupby("tolerance", sort=False)
    }


def curves(
    table: Path, *, n_boot: int = inference.N_BOOTSTRAP, seed: int = CURVES_SEED
) -> pd.DataFrame:
    """The learning curves of `table` (`summaries.learning_curves`); stored ones at the default
    bootstrap, others computed from the episodes and not stored."""
    if (n_boot, seed) == (inference.N_BOOTSTRAP, CURVES_SEED):
        return _read(table, CURVES)
    return summaries.learning_curves(read_table(table), n_boot=n_boot, seed=seed)


def claims_key(
    table_sha256: str,
    declared: Sequence[claims.ClaimSpec],
    families: Mapping[str, str],
    *,
    n_boot: int,
    seed: int,
) -> str:
    """What decided claims are a function of: the episodes (their table's SHA-256), the
    analysis, the claims' definitions, the maps' families and the bootstrap."""
    parts = {
        "table_sha256": table_sha256,
        "analysis_version": analysis_version(),
        "claims": [repr(claim) for claim in declared],
        "families": sorted(families.items()),
        "n_boot": n_boot,
        "seed": seed,
    }
    return hashlib.sha256(json.dumps(parts, sort_keys=True).encode()).hexdigest()[:20]


def decided_claims(
    table: Path,
    declared: Sequence[claims.ClaimSpec],
    families: Mapping[str, str] | None = None,
    *,
    n_boot: int,
    seed: int,
) -> pd.DataFrame:
    """`claims.claims_table` of `table`'s run table: read from ``NAME.claims.parquet`` when it
    was stored under the same `claims_key`, else decided now and stored (none declared: an
    empty table, not stored)."""
    runs_table = runs(table)
    families = dict(families or {})
    if not declared:
        return claims.claims_table(runs_table, declared, n_boot=n_boot, seed=seed)
    key = claims_key(recorded_digest(table), declared, families, n_boot=n_boot, seed=seed)
    return _kept(
        table, CLAIMS, key,
        partial(claims.claims_table, runs_table, declared, n_boot=n_boot, seed=seed,
                families=families),
    )  # fmt: skip


def decided_sensitivity(
    table: Path, declared: Sequence[claims.ClaimSpec], *, n_boot: int, seed: int
) -> pd.DataFrame:
    """`claims.claims_sensitivity` of `table` (its claims' verdicts at each tolerance): read
    from ``NAME.claims_sensitivity.parquet`` when stored under the same key, else decided now
    and stored."""
    key = claims_key(recorded_digest(table), declared, {}, n_boot=n_boot, seed=seed)
    return _kept(
        table, CLAIMS_SENSITIVITY, key,
        lambda: claims.claims_sensitivity(
            runs_by_tolerance(table), declared, n_boot=n_boot, seed=seed
        ),
    )  # fmt: skip


def config_summary(table: Path, *, n_boot: int, seed: int) -> pd.DataFrame:
    """`summaries.config_summary` of `table`'s run table: read from ``NAME.summary.parquet``
    when stored for the same episodes, analysis and bootstrap, else computed now and stored."""
    return _kept(
        table, SUMMARY, _key(table, n_boot=n_boot, seed=seed),
        lambda: summaries.config_summary(runs(table), n_boot=n_boot, seed=seed),
    )  # fmt: skip


def cost_optima(
    table: Path, declared: Sequence[claims.ClaimSpec], *, n_boot: int, seed: int
) -> pd.DataFrame:
    """`claims.cost_optimum_table` of each needs-more claim of `declared` on `table`'s run
    table, one after the other, the claim's id in a first column `claim`: read from
    ``NAME.cost_optima.parquet`` when stored under the same key, else computed now and stored."""
    chosen = [claim for claim in declared if isinstance(claim, claims.NeedsMoreClaim)]
    if not chosen:
        raise ValueError(f"{Path(table).name}: no needs-more claim is declared for it")

    def compute() -> pd.DataFrame:
        table_runs = runs(table)
        frames = []
        for claim in chosen:
            frame = claims.cost_optimum_table(table_runs, claim, n_boot=n_boot, seed=seed)
            frame.insert(0, "claim", claim.id)
            frames.append(frame)
        return pd.concat(frames, ignore_index=True)

    key = _key(table, claims=[repr(claim) for claim in chosen], n_boot=n_boot, seed=seed)
    return _kept(table, COST_OPTIMA, key, compute)


def family_improvements(
    table: Path,
    compared: Sequence[tuple[str, object, object]],
    families: Mapping[str, str],
    *,
    n_boot: int,
    seed: int,
) -> pd.DataFrame:
    """`comparisons.family_improvements` of `table`'s run table: read from
    ``NAME.improvements.parquet`` when stored under the same key (the comparisons, the maps'
    families in their order, the bootstrap), else computed now and stored. A table keeps one:
    ask for all the comparisons of an experiment at once."""
    compared = [tuple(comparison) for comparison in compared]
    families = dict(families)
    key = _key(table, compared=compared, families=list(families.items()), n_boot=n_boot, seed=seed)
    return _kept(
        table, IMPROVEMENTS, key,
        lambda: comparisons.family_improvements(
            runs(table), compared, families, n_boot=n_boot, seed=seed
        ),
    )  # fmt: skip


def paired_effects(
    table: Path,
    parameter: str,
    treatment: object,
    control: object,
    *,
    by: str,
    families: Mapping[str, str] | None = None,
    n_boot: int,
    seed: int,
) -> pd.DataFrame:
    """`comparisons.paired_effects` of `table`'s run table, maps grouped by their family in
    `families` (None: each map its own group): read from ``NAME.effects.parquet`` when stored
    under the same key, else computed now and stored."""
    families = None if families is None else dict(families)
    key = _key(
        table, parameter=parameter, treatment=treatment, control=control, by=by,
        families=None if families is None else list(families.items()), n_boot=n_boot, seed=seed,
    )  # fmt: skip
    return _kept(
        table, EFFECTS, key,
        lambda: comparisons.paired_effects(
            runs(table), parameter, treatment, control, by=by,
            group_of=None if families is None else families.get, n_boot=n_boot, seed=seed,
        ),
    )  # fmt: skip


def _key(table: Path, **arguments: object) -> str:
    """What a kept table is a function of: the episodes (their table's SHA-256), the analysis
    and `arguments` (JSON; a value it cannot hold by its `repr`)."""
    parts = {"table_sha256": recorded_digest(table), "analysis_version": analysis_version(),
             **arguments}  # fmt: skip
    text = json.dumps(parts, sort_keys=True, default=repr)
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def _kept(table: Path, kind: str, key: str, compute: Callable[[], pd.DataFrame]) -> pd.DataFrame:
    """The derived table `kind` of `table` as stored under `key` (its bytes verified against
    their record), else `compute()`, stored under `key` for the next reader."""
    path = derived_path(table, kind)
    if path.is_file() and unverified(path) is None:
        try:
            metadata = read_metadata(path)
            if metadata.get("key") == key:
                return read_table(path).astype(metadata["dtypes"])
        except (OSError, KeyError, TypeError, ValueError, pa.ArrowException):
            pass  # damaged or of another layout: computed again below
    computed = compute()
    metadata = {
        "derived": kind,
        "table": Path(table).name,
        "key": key,
        "dtypes": {str(name): str(dtype) for name, dtype in computed.dtypes.items()},
        **provenance(),
    }
    write_table(computed, path, metadata)
    return computed
