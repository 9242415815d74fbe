"""Censored paired comparisons, trend tests, multiplicity and verdicts (docs/statistics.md).

Times are per-run endpoints such as a convergence episode: a smaller time is better. A censored
run carries its censoring time (`rsrl.statistics.endpoints.survival_data`): its event, if any, comes
later. Pairs are run i of one configuration against run i of another (common random numbers).

Every interval takes an explicit `seed` (an int, turned into ``SeedSequence(seed)``) or a
`numpy.random.Generator`; nothing touches global random state.
"""

from __future__ import annotations

import operator
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Literal

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike

WIN, LOSS, TIE, UNDECIDABLE = "win", "loss", "tie", "undecidable"
"""The outcome of a pair, from the first configuration's side."""
REPRODUCED, CONTRADICTED, INCONCLUSIVE = "reproduced", "contradicted", "inconclusive"
"""The three verdicts on a claim."""
ALPHA = 0.05
"""Familywise error rate of the verdicts."""
N_BOOTSTRAP = 2000
"""Bootstrap replicates per interval."""
CONFIDENCE = 0.95
"""Level of every confidence interval."""

Seed = int | np.random.Generator
SignAlternative = Literal["greater", "less", "two-sided"]
TrendAlternative = Literal["decreasing", "increasing"]


def generator(seed: Seed) -> np.random.Generator:
    """`seed` itself when it is a Generator, else ``default_rng(SeedSequence(seed))``."""
    if isinstance(seed, np.random.Generator):
        return seed
    return np.random.default_rng(np.random.SeedSequence(seed))


def percentile_interval(
    replicates: ArrayLike, confidence: float = CONFIDENCE
) -> tuple[np.ndarray, np.ndarray]:
    """The two-sided `confidence` percentile interval over axis 0 of bootstrap `replicates`.

    The q-percentile is the order statistic x_(k), k = ceil(n·q) (n·q rounded to 9 decimals
    first, against float error): always an observed replicate, so an infinite one stays inf.
    """
    if not 0 < confidence < 1:
        raise ValueError(f"confidence = {confidence} must lie in (0, 1)")
    ordered = np.sort(np.asarray(replicates, dtype=float), axis=0)
    n = len(ordered)
    tail = (1 - confidence) / 2
    k = np.ceil(np.round(n * np.array([tail, 1 - tail]), 9)).astype(np.int64) - 1
    return ordered[max(k[0], 0)], ordered[min(k[1], n - 1)]


def hierarchical_mean(
    groups: Sequence[ArrayLike],
    *,
    seed: Seed,
    n_boot: int = N_BOOTSTRAP,
    confidence: float = CONFIDENCE,
) -> tuple[float, float, float]:
    """(estimate, low, high): the pooled mean of values held in groups (e.g. pair scores per
    map), with a two-stage percentile bootstrap.

    Each replicate draws as many groups as there are, with replacement, then within each drawn
    group as many values as it has, with replacement, and pools them: the interval carries
    both the variation between groups and the variation within them, so one group still gives
    an interval of nonzero width when its values differ.
    """
    values = [np.asarray(g, dtype=float).reshape(-1) for g in groups]
    if not values or any(len(v) == 0 for v in values):
        raise ValueError("hierarchical_mean needs at least one group, each with a value")
    if n_boot < 1:
        raise ValueError(f"n_boot = {n_boot} must be at least 1")
    sizes = np.array([len(v) for v in values])
    width = sizes.max()
    padded = np.zeros((len(values), width))
    for row, v in zip(padded, values, strict=True):
        row[: len(v)] = v
    rng = generator(seed)
    picks = rng.integers(0, len(values), size=(n_boot, len(values)))
    drawn = sizes[picks]
    # Value j of drawn group g: floor(u * size), as an index into the groups' padded rows.
    within = (rng.random((n_boot, len(values), width)) * drawn[..., None]).astype(np.int64)
    within += picks[..., None] * width
    sampled = padded.ravel().take(within)
    sampled *= np.arange(width) < drawn[..., None]  # a drawn group's first `size` draws count
    replicates = sampled.sum(axis=(1, 2)) / drawn.sum(axis=1)
    low, high = percentile_interval(replicates, confidence)
    estimate = float(sum(v.sum() for v in values) / sizes.sum())
    return estimate, float(low), float(high)


# --- paired outcomes and the sign test ---------------------------------------------------------


def paired_outcomes(
    t_a: ArrayLike, censored_a: ArrayLike, t_b: ArrayLike, censored_b: ArrayLike
) -> np.ndarray:
    """Per pair i, whether a's event comes before b's: WIN, LOSS, TIE or UNDECIDABLE.

    - both observed: WIN when t_a < t_b, LOSS when t_a > t_b, TIE when equal;
    - one censored at c, the other observed at t: when t ≤ c the observed run is known to be
      first (a WIN for it, a LOSS for the censored one); when t > c nobody knows: UNDECIDABLE;
    - both censored: UNDECIDABLE.

    Inputs have shape (pairs,); the result is an array of those strings, same shape.
    """
    t_a, censored_a = _survival(t_a, censored_a, "a")
    t_b, censored_b = _survival(t_b, censored_b, "b")
    if t_a.shape != t_b.shape:
        raise ValueError(f"a and b must have the same number of pairs; got {len(t_a)}, {len(t_b)}")
    observed = ~censored_a & ~censored_b
    a_first = np.where(observed, t_a < t_b, ~censored_a & censored_b & (t_a <= t_b))
    b_first = np.where(observed, t_b < t_a, censored_a & ~censored_b & (t_b <= t_a))
    tie = observed & (t_a == t_b)
    return np.select([a_first, b_first, tie], [WIN, LOSS, TIE], UNDECIDABLE).astype("<U11")


@dataclass(frozen=True)
class OutcomeCounts:
    """How many pairs were wins, losses, ties and undecidable."""

    wins: int
    losses: int
    ties: int
    undecidable: int


def count_outcomes(outcomes: ArrayLike) -> OutcomeCounts:
    """The counts of each outcome in an array from `paired_outcomes`."""
    outcomes = np.asarray(outcomes)
    unknown = set(np.unique(outcomes)) - {WIN, LOSS, TIE, UNDECIDABLE}
    if unknown:
        raise ValueError(
            f"unknown outcomes {sorted(unknown)}; allowed: {WIN}, {LOSS}, {TIE}, {UNDECIDABLE}"
        )
    return OutcomeCounts(*(int(np.sum(outcomes == o)) for o in (WIN, LOSS, TIE, UNDECIDABLE)))


def pair_scores(outcomes: ArrayLike) -> np.ndarray:
    """Each pair's score for its first configuration: 1 a win, 0 a loss, ½ a tie or an
    undecidable pair (the data cannot order it, so it counts for neither side).

    The mean score over pairs is the probability of improvement with unknowns split evenly;
    leaving undecidable pairs out instead would let the censoring decide which pairs count.
    """
    outcomes = np.asarray(outcomes)
    count_outcomes(outcomes)  # refuses unknown labels
    return np.select([outcomes == WIN, outcomes == LOSS], [1.0, 0.0], 0.5)


@dataclass(frozen=True)
class SignTest:
    """An exact binomial sign test on the decidable, untied pairs."""

    wins: int
    losses: int
    alternative: str
    statistic: float
    """Share of wins among wins + losses (NaN when there are none)."""
    p_value: float


def sign_test(wins: int, losses: int, alternative: SignAlternative = "greater") -> SignTest:
    """Sign test of P(win) = 1/2 against `alternative` ("greater": a wins more often).

    Ties and undecidable pairs carry no sign and are left out before calling. With no
    wins or losses at all there is no evidence either way: statistic NaN, p-value 1.
    """
    if alternative not in ("greater", "less", "two-sided"):
        raise ValueError(f"alternative = {alternative!r}; allowed: greater, less, two-sided")
    if min(wins, losses) < 0:
        raise ValueError(f"wins = {wins} and losses = {losses} must not be negative")
    n = wins + losses
    if n == 0:
        return SignTest(wins, losses, alternative, np.nan, 1.0)
    return SignTest(
        wins,
        losses,
        alternative,
        wins / n,
        _binomial_p(operator.index(wins), operator.index(n), alternative),
    )


@lru_cache(maxsize=65536)
def _binomial_p(wins: int, n: int, alternative: SignAlternative) -> float:
    """scipy's exact binomial test of `wins` in `n` at 1/2, kept: a study's thousands of sign
    tests ask again and again for the same few counts (a run table has at most its runs)."""
    from scipy import stats as scipy_stats  # imported when a claim is decided, not at start

    return float(scipy_stats.binomtest(wins, n, 0.5, alternative=alternative).pvalue)


# --- Kaplan–Meier and the restricted mean ------------------------------------------------------


def kaplan_meier(times: ArrayLike, censored: ArrayLike) -> pd.DataFrame:
    """The Kaplan–Meier estimate of P(T > t): one row per distinct observed time, ascending.

    Columns: `time`, `at_risk` (runs whose time is ≥ it), `events` and `censored` (runs that
    end there observed or censored), `survival` (the estimate just after `time`). A run
    censored at a time where others have their event still counts as at risk there.
    """
    times, censored = _survival(times, censored, "times")
    unique, at_risk, events = _risk_table(times, censored, _every_run_once(len(times)))
    counts = np.bincount(np.searchsorted(unique, times), minlength=len(unique))
    return pd.DataFrame(
        {
            "time": unique,
            "at_risk": at_risk[0].astype(np.int64),
            "events": events[0].astype(np.int64),
            "censored": counts - events[0].astype(np.int64),
            "survival": _survival_curve(at_risk, events)[0],
        }
    )


def restricted_mean(times: ArrayLike, censored: ArrayLike, horizon: float) -> float:
    """Restricted mean time: the area under the Kaplan–Meier curve from 0 to `horizon`.

    The mean of min(T, horizon), estimated with censoring taken into account. `horizon` may not
    lie beyond the last observed time while the curve is still above 0 (the curve is unknown
    there); the common censoring time of all runs is the natural choice.
    """
    times, censored = _survival(times, censored, "times")
    if len(times) == 0:
        raise ValueError("restricted_mean needs at least one run")
    unique, at_risk, events = _risk_table(times, censored, _every_run_once(len(times)))
    survival = _survival_curve(at_risk, events)
    if horizon > unique[-1] and survival[0, -1] > 0:
        raise ValueError(
            f"horizon = {horizon:g} lies beyond the last observed time {unique[-1]:g}, where "
            f"survival is still {survival[0, -1]:.3g}; allowed: 0 < horizon ≤ {unique[-1]:g}"
        )
    return float(_area(unique, survival, horizon)[0])


def common_horizon(times: Sequence[ArrayLike], censored: Sequence[ArrayLike]) -> float:
    """The horizon of restricted means that compare several arms: the earliest censoring time
    over all of them, or, when no run is censored, the largest time of any arm.

    Every arm's Kaplan–Meier curve is known up to it (docs/statistics.md, "Restricted mean
    time"); beyond the earliest censoring time at least one curve is not.
    """
    arms = [
        _survival(t, c, f"arm {k}") for k, (t, c) in enumerate(zip(times, censored, strict=True))
    ]
    if not arms or any(len(t) == 0 for t, _ in arms):
        raise ValueError("common_horizon needs at least one arm, each with at least one run")
    ends = np.concatenate([t[c] for t, c in arms])
    return float(ends.min()) if len(ends) else float(max(t.max() for t, _ in arms))


def any_event_before(
    times: Sequence[ArrayLike], censored: Sequence[ArrayLike], horizon: float
) -> bool:
    """Whether some arm has an event strictly before `horizon`: else every restricted mean up to
    it equals the horizon itself and their difference, 0, estimates nothing."""
    return any(
        bool(np.any(~np.asarray(c, bool) & (np.asarray(t, float) < horizon)))
        for t, c in zip(times, censored, strict=True)
    )


@dataclass(frozen=True)
class RMSTDifference:
    """Restricted mean time of a minus that of b, with a paired bootstrap interval."""

    horizon: float
    pairs: int
    rmst_a: float
    rmst_b: float
    estimate: float
    """rmst_a − rmst_b: negative when a reaches its event earlier on average."""
    ci_low: float
    ci_high: float
    confidence: float


def paired_rmst_difference(
    t_a: ArrayLike,
    censored_a: ArrayLike,
    t_b: ArrayLike,
    censored_b: ArrayLike,
    horizon: float,
    *,
    seed: Seed,
    n_boot: int = N_BOOTSTRAP,
    confidence: float = CONFIDENCE,
) -> RMSTDifference:
    """`restricted_mean` of a minus b up to `horizon`, with a percentile bootstrap CI.

    Each replicate draws pair indices with replacement and uses them for both a and b, so the
    interval keeps the pairing. Inputs have shape (pairs,). In a replicate whose curve ends
    above 0 before `horizon`, the curve is carried at its last value.
    """
    t_a, censored_a = _survival(t_a, censored_a, "a")
    t_b, censored_b = _survival(t_b, censored_b, "b")
    if t_a.shape != t_b.shape or len(t_a) == 0:
        raise ValueError(
            f"a and b need the same, nonzero number of pairs; got {len(t_a)}, {len(t_b)}"
        )
    if n_boot < 1:
        raise ValueError(f"n_boot = {n_boot} must be at least 1")
    rmst_a, rmst_b = (
        restricted_mean(t, c, horizon) for t, c in ((t_a, censored_a), (t_b, censored_b))
    )
    n = len(t_a)
    draws = _resampling(seed, n, n_boot)
    replicates = draws.rmst(t_a, censored_a, horizon) - draws.rmst(t_b, censored_b, horizon)
    low, high = percentile_interval(replicates, confidence)
    return RMSTDifference(
        horizon=float(horizon),
        pairs=n,
        rmst_a=rmst_a,
        rmst_b=rmst_b,
        estimate=rmst_a - rmst_b,
        ci_low=float(low),
        ci_high=float(high),
        confidence=confidence,
    )


TIE_TOLERANCE = 1e-9
"""Restricted means within this relative distance of the smallest count as tied with it."""


@dataclass(frozen=True)
class CheapestColumn:
    """Which column of paired times has the smallest restricted mean, and how sure that is."""

    rmst: np.ndarray
    """Restricted mean time of each column, shape (columns,)."""
    best: int | None
    """Index of the smallest; None when two or more share it (the data do not choose)."""
    shares: np.ndarray
    """Share of bootstrap replicates in which each column is the only smallest, shape
    (columns,); the rest of the replicates are `undetermined`."""
    undetermined: float
    """Share of replicates whose smallest restricted mean is shared by two or more columns
    (e.g. every run censored, or no event before the horizon): they choose nothing."""


def _unique_smallest(rmst: np.ndarray) -> np.ndarray:
    """Per row of restricted means (replicates × columns), the index of the smallest, or −1
    when another column is tied with it (`TIE_TOLERANCE`)."""
    smallest = rmst.min(axis=1, keepdims=True)
    tied = np.abs(rmst - smallest) <= TIE_TOLERANCE * np.abs(smallest)
    return np.where(tied.sum(axis=1) == 1, np.argmin(rmst, axis=1), -1)


def cheapest_column(
    times: ArrayLike,
    censored: ArrayLike,
    horizon: float,
    *,
    seed: Seed,
    n_boot: int = N_BOOTSTRAP,
) -> CheapestColumn:
    """The column with the smallest `restricted_mean` up to `horizon`, with its bootstrap share.

    `times` and `censored` have shape (runs, columns), a row per seed and a column per
    configuration (e.g. per Ep_rule, times counted with the shallow trials). Each replicate
    resamples whole rows, keeping the pairing, and finds its cheapest column; a replicate
    whose smallest value is tied between columns chooses none (`undetermined`), and so does
    the estimate itself (`best` is None).
    """
    times, censored = np.asarray(times, dtype=float), np.asarray(censored)
    if times.ndim != 2 or times.shape != censored.shape or 0 in times.shape:
        raise ValueError(
            f"times and censored must be (runs, columns) of one, nonempty shape; got "
            f"{times.shape} and {censored.shape}"
        )
    if n_boot < 1:
        raise ValueError(f"n_boot = {n_boot} must be at least 1")
    columns = [_survival(times[:, j], censored[:, j], f"column {j}") for j in range(times.shape[1])]
    rmst = np.array([restricted_mean(t, c, horizon) for t, c in columns])
    draws = _resampling(seed, len(times), n_boot)
    replicates = np.column_stack([draws.rmst(t, c, horizon) for t, c in columns])
    choice = _unique_smallest(replicates)
    chosen = choice[choice >= 0]
    shares = np.bincount(chosen, minlength=times.shape[1]) / n_boot
    best = int(_unique_smallest(rmst[None, :])[0])
    return CheapestColumn(
        rmst=rmst,
        best=None if best < 0 else best,
        shares=shares,
        undetermined=float(np.mean(choice < 0)),
    )


@dataclass(frozen=True)
class PairedComparison:
    """Everything the claims table reports on one paired comparison of a against b."""

    counts: OutcomeCounts
    faster: SignTest
    """One-sided sign test that a's event comes first more often ("greater")."""
    slower: SignTest
    """The opposite one-sided test ("less")."""
    rmst: RMSTDifference


def paired_comparison(
    t_a: ArrayLike,
    censored_a: ArrayLike,
    t_b: ArrayLike,
    censored_b: ArrayLike,
    horizon: float,
    *,
    seed: Seed,
    n_boot: int = N_BOOTSTRAP,
    confidence: float = CONFIDENCE,
) -> PairedComparison:
    """`paired_outcomes` counted, the sign test in both directions and
    `paired_rmst_difference`, for a claim "a is faster than b" and its opposite."""
    counts = count_outcomes(paired_outcomes(t_a, censored_a, t_b, censored_b))
    return PairedComparison(
        counts=counts,
        faster=sign_test(counts.wins, counts.losses, "greater"),
        slower=sign_test(counts.wins, counts.losses, "less"),
        rmst=paired_rmst_difference(
            t_a,
            censored_a,
            t_b,
            censored_b,
            horizon,
            seed=seed,
            n_boot=n_boot,
            confidence=confidence,
        ),
    )


def _every_run_once(n: int) -> np.ndarray:
    """The one "resample" that takes every run once."""
    return np.arange(n)[None, :]


def _risk_table(
    times: np.ndarray, censored: np.ndarray, samples: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(distinct times, at-risk counts, event counts) of each sample of run indices.

    `samples` has shape (B, n): row b lists the runs of sample b (repeats allowed); the counts
    have shape (B, distinct times).
    """
    unique, slot = np.unique(times, return_inverse=True)
    n_samples, width = len(samples), len(unique)
    cells = (slot[samples] + width * np.arange(n_samples)[:, None]).ravel()
    size = n_samples * width
    ending = np.bincount(cells, minlength=size).reshape(n_samples, width).astype(float)
    events = np.bincount(cells, weights=~censored[samples].ravel(), minlength=size)
    at_risk = np.cumsum(ending[:, ::-1], axis=1)[:, ::-1]
    return unique, at_risk, events.reshape(n_samples, width)


def _survival_curve(at_risk: np.ndarray, events: np.ndarray) -> np.ndarray:
    """Product-limit survival after each distinct time; no one at risk leaves it unchanged."""
    hazard = np.divide(events, at_risk, out=np.zeros_like(events), where=at_risk > 0)
    return np.cumprod(1 - hazard, axis=1)


def _area(unique: np.ndarray, survival: np.ndarray, horizon: float) -> np.ndarray:
    """∫₀^horizon S(t) dt of step curves (B, J) that are 1 before `unique[0]`."""
    if not horizon > 0:
        raise ValueError(f"horizon = {horizon} must be positive")
    edges = np.minimum(np.concatenate(([0.0], unique, [horizon])), horizon)
    levels = np.concatenate((np.ones((len(survival), 1)), survival), axis=1)
    return levels @ np.diff(edges)


def _resampled_rmst(
    times: np.ndarray, censored: np.ndarray, samples: np.ndarray, horizon: float
) -> np.ndarray:
    """The restricted mean of each sample of run indices (row of `samples`): `_risk_table` and
    `_survival_curve` of them all, compiled (`rsrl.statistics.resampled_survival`)."""
    from rsrl.statistics.resampled_survival import resampled_survival

    unique, slot = np.unique(times, return_inverse=True)
    event = (~censored).astype(np.float64)
    survival = resampled_survival(slot, event, np.ascontiguousarray(samples), len(unique))
    return _area(unique, survival, horizon)


@dataclass(frozen=True)
class _Resampling:
    """Bootstrap resamples of runs (rows of run indices), applied to arms of runs."""

    indices: np.ndarray
    kept_as: tuple[int, int, int] | None
    """(seed, runs, replicates) when the resamples come from a number seed: then an arm's
    restricted means are a function of the arm and the horizon, and are kept (`_kept_rmst`)."""

    def rmst(self, times: np.ndarray, censored: np.ndarray, horizon: float) -> np.ndarray:
        """The restricted mean up to `horizon` of each resample of the arm (times, censored)."""
        if self.kept_as is None:
            return _resampled_rmst(times, censored, self.indices, horizon)
        return _kept_rmst(times.tobytes(), censored.tobytes(), float(horizon), self.kept_as)


def resampled_indices(seed: Seed, n: int, n_boot: int) -> np.ndarray:
    """`n_boot` resamples of `n` runs from `seed`: an (n_boot, n) array of run indices drawn
    with replacement, ``generator(seed).integers(0, n, size=(n_boot, n))``.

    From a number seed they are the same in every call, so they are kept (read-only) for the
    calls after: every configuration of a table, every endpoint of a claim, is resampled by
    the same draws, and drawing them was a third of a median's bootstrap. From a Generator (a
    stream, which each call advances), or any other seed `generator` takes, they are drawn
    anew."""
    number = _whole_number(seed)
    if number is None:
        return generator(seed).integers(0, n, size=(n_boot, n))
    return _kept_indices(number, n, n_boot)


def _whole_number(seed: Seed) -> int | None:
    """`seed` as an int when it is a whole number (a Python or numpy integer), else None."""
    if isinstance(seed, np.random.Generator):
        return None
    try:
        return operator.index(seed)
    except TypeError:
        return None


def resample_counts(seed: Seed, n: int, n_boot: int) -> np.ndarray:
    """How often each of `n` runs is drawn in each of `resampled_indices`' resamples: an
    (n_boot, n) array of counts, kept (read-only) like the indices for a number seed."""
    number = _whole_number(seed)
    if number is None:
        return _counts(generator(seed).integers(0, n, size=(n_boot, n)))
    return _kept_counts(number, n, n_boot)


def _counts(indices: np.ndarray) -> np.ndarray:
    n_boot, n = indices.shape
    offsets = indices + n * np.arange(n_boot)[:, None]
    return np.bincount(offsets.ravel(), minlength=n_boot * n).reshape(n_boot, n)


@lru_cache(maxsize=8)
def _kept_counts(seed: int, n: int, n_boot: int) -> np.ndarray:
    counts = _counts(_kept_indices(seed, n, n_boot))
    counts.flags.writeable = False
    return counts


def _resampling(seed: Seed, n: int, n_boot: int) -> _Resampling:
    """`resampled_indices`, with the restricted means of arms resampled by them kept for the
    calls after (a family's claims compare one arm with several, under several endpoints) when
    they come from a number seed."""
    indices = resampled_indices(seed, n, n_boot)
    number = _whole_number(seed)
    return _Resampling(indices, None if number is None else (number, n, n_boot))


@lru_cache(maxsize=8)
def _kept_indices(seed: int, n: int, n_boot: int) -> np.ndarray:
    indices = generator(seed).integers(0, n, size=(n_boot, n))
    indices.flags.writeable = False
    return indices


@lru_cache(maxsize=1024)
def _kept_rmst(
    times: bytes, censored: bytes, horizon: float, kept_as: tuple[int, int, int]
) -> np.ndarray:
    """`_resampled_rmst` of the arm whose times and censoring flags are these bytes (float64,
    bool), resampled by `_kept_indices(*kept_as)`; read-only, as it is shared."""
    arm = np.frombuffer(times, dtype=np.float64), np.frombuffer(censored, dtype=bool)
    means = _resampled_rmst(*arm, _kept_indices(*kept_as), horizon)
    means.flags.writeable = False
    return means


def _survival(times: ArrayLike, censored: ArrayLike, name: str) -> tuple[np.ndarray, np.ndarray]:
    """Validated (times, censored): 1-D, same length, finite non-negative times, booleans."""
    times, censored = np.asarray(times, dtype=float), np.asarray(censored)
    if times.ndim != 1 or times.shape != censored.shape or censored.dtype != bool:
        raise ValueError(
            f"{name}: times and censored must be 1-D of the same length, censored booleans; "
            f"got shapes {times.shape}, {censored.shape} and dtype {censored.dtype}"
        )
    bad = ~np.isfinite(times) | (times < 0)
    if np.any(bad):
        where = int(np.flatnonzero(bad)[0])
        raise ValueError(
            f"{name}: time[{where}] = {times[where]}; allowed: finite and ≥ 0 (a censored run "
            "carries its censoring time)"
        )
    return times, censored


# --- trend --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class TrendTest:
    """Page's test for an ordered trend across the columns of paired data."""

    alternative: str
    statistic: float
    """Page's L over the informative rows (NaN when fewer than two)."""
    p_value: float
    method: str
    """"exact" or "asymptotic" (scipy's choice by size), "none" without informative rows."""
    rows: int
    """Informative rows: those whose values are not all equal."""
    tied_rows: int
    """Rows left out because all their values are equal (they rank nothing)."""


def page_trend(
    matrix: ArrayLike,
    alternative: TrendAlternative = "decreasing",
    censored: ArrayLike | None = None,
) -> TrendTest:
    """Page's L test that values fall ("decreasing") or rise along the columns, row by row.

    `matrix` has shape (seeds, sweep values): row i holds run i's time under each value, columns
    in increasing order of the swept value, at least 3. Without `censored` the values are
    ranked within each row as they are (+inf after every finite value, equal values sharing
    their mean rank). With `censored` (booleans, same shape) a censored value is a censoring
    time and each row is scored by `censored_ranks`: two runs that the data cannot order (both
    censored, or one observed after the other's censoring) count as a tie, as the sign test
    leaves such pairs out. Rows that rank nothing (all tied) are left out; with fewer than two
    rows left there is no evidence: p-value 1. Ties make the p-value conservative (scipy's null
    distribution assumes none).
    """
    from scipy import stats as scipy_stats  # imported when a claim is decided, not at start

    if alternative not in ("decreasing", "increasing"):
        raise ValueError(f"alternative = {alternative!r}; allowed: decreasing, increasing")
    matrix = np.asarray(matrix, dtype=float)
    if matrix.ndim != 2 or matrix.shape[1] < 3:
        raise ValueError(f"matrix must be (seeds, ≥ 3 sweep values); got shape {matrix.shape}")
    if censored is None:
        if np.any(np.isnan(matrix)) or np.any(matrix == -np.inf):
            raise ValueError("matrix holds NaN or -inf; allowed: values, +inf ranked last")
        ranks = scipy_stats.rankdata(matrix, axis=1)
    else:
        ranks = censored_ranks(matrix, censored)
    columns = matrix.shape[1]
    informative = np.any(ranks != (columns + 1) / 2, axis=1)
    rows = int(informative.sum())
    if rows < 2:
        return TrendTest(alternative, np.nan, 1.0, "none", rows, len(matrix) - rows)
    predicted = np.arange(columns, 0, -1) if alternative == "decreasing" else None
    result = scipy_stats.page_trend_test(ranks[informative], ranked=True, predicted_ranks=predicted)
    return TrendTest(
        alternative,
        float(result.statistic),
        float(result.pvalue),
        str(result.method),
        rows,
        len(matrix) - rows,
    )


def censored_ranks(times: ArrayLike, censored: ArrayLike) -> np.ndarray:
    """Censoring-aware mean ranks within each row of (seeds, columns) times.

    Column j of row i gets ``(k + 1)/2 + ½ Σ_l s(j, l)`` with s = +1 when j's event comes after
    l's, −1 when before, 0 when tied or undecidable (`paired_outcomes`). Without censoring this
    is the ordinary mean rank (ties sharing theirs); a censored run ranks after every run
    observed by its censoring time and level with the rest.
    """
    times, censored = np.asarray(times, dtype=float), np.asarray(censored)
    if times.ndim != 2 or times.shape != censored.shape or censored.dtype != bool:
        raise ValueError(
            f"times and censored must be (seeds, columns) of one shape, censored booleans; got "
            f"{times.shape}, {censored.shape} and dtype {censored.dtype}"
        )
    k = times.shape[1]
    later = np.zeros(times.shape)
    for j in range(k):
        for other in range(k):
            if other != j:
                outcome = paired_outcomes(
                    times[:, j], censored[:, j], times[:, other], censored[:, other]
                )
                later[:, j] += (outcome == LOSS).astype(float) - (outcome == WIN)
    return (k + 1) / 2 + later / 2


# --- multiplicity and verdicts -----------------------------------------------------------------


def holm(p_values: ArrayLike) -> np.ndarray:
    """Holm–Bonferroni adjusted p-values, in the input order.

    Sorted ascending, the k-th smallest of m becomes (m − k + 1)·p, made non-decreasing along
    the order and capped at 1; rejecting where the adjusted value is ≤ α controls the chance of
    any false rejection at α.
    """
    p = np.asarray(p_values, dtype=float)
    if p.ndim != 1 or np.any(~((p >= 0) & (p <= 1))):
        raise ValueError(f"p_values must be a 1-D array of values in [0, 1]; got {p}")
    order = np.argsort(p, kind="stable")
    scaled = (len(p) - np.arange(len(p))) * p[order]
    adjusted = np.empty_like(p)
    adjusted[order] = np.minimum(np.maximum.accumulate(scaled), 1.0)
    return adjusted


def verdict(p_supports: float, p_opposes: float, alpha: float = ALPHA) -> str:
    """REPRODUCED when `p_supports` ≤ α, CONTRADICTED when `p_opposes` ≤ α, else INCONCLUSIVE.

    The two are one-sided p-values of the same data, for the claim's direction and the opposite
    one, already corrected for multiplicity (`verdicts`). They cannot both be ≤ α < 1/2.
    """
    if not 0 < alpha < 0.5:
        raise ValueError(f"alpha = {alpha} must lie in (0, 0.5)")
    if not (0 <= p_supports <= 1 and 0 <= p_opposes <= 1):
        raise ValueError(
            f"p_supports = {p_supports} and p_opposes = {p_opposes} must lie in [0, 1]"
        )
    if p_supports <= alpha and p_opposes <= alpha:
        raise ValueError(
            f"p_supports = {p_supports:g} and p_opposes = {p_opposes:g} are both ≤ α = {alpha:g}: "
            "they are not one-sided p-values of opposite directions"
        )
    if p_supports <= alpha:
        return REPRODUCED
    if p_opposes <= alpha:
        return CONTRADICTED
    return INCONCLUSIVE


def verdicts(p_supports: ArrayLike, p_opposes: ArrayLike, alpha: float = ALPHA) -> pd.DataFrame:
    """The verdict of each claim row from its raw one-sided p-values, Holm-corrected together.

    The family is all 2·m one-sided hypotheses of the m rows (each row's claim and its opposite),
    so the chance of any wrong "reproduced" or "contradicted" among all rows is at most α.
    Columns: p_supports, p_opposes (raw), p_supports_holm, p_opposes_holm, verdict.
    """
    supports, opposes = np.asarray(p_supports, dtype=float), np.asarray(p_opposes, dtype=float)
    if supports.ndim != 1 or supports.shape != opposes.shape:
        raise ValueError(
            f"p_supports and p_opposes must be 1-D of one length; got {supports.shape}, "
            f"{opposes.shape}"
        )
    adjusted = holm(np.concatenate((supports, opposes)))
    adjusted_supports, adjusted_opposes = adjusted[: len(supports)], adjusted[len(supports) :]
    return pd.DataFrame(
        {
            "p_supports": supports,
            "p_opposes": opposes,
            "p_supports_holm": adjusted_supports,
            "p_opposes_holm": adjusted_opposes,
            "verdict": [
                verdict(s, o, alpha)
                for s, o in zip(adjusted_supports, adjusted_opposes, strict=True)
            ],
        }
    )
