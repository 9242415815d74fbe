"""Claims about sweeps, declared as data and decided by paired tests that handle censoring.

A claim names an experiment and says what its runs should show. Two kinds cover the paper's
claims and most a user would write:

- `TrendClaim`: along a swept parameter, a metric moves in a stated direction: the time to an
  endpoint (``metric = "time"``: convergence gets earlier), the mean learning-phase return, or
  the final greedy route's excess over L*. With three or more numeric values it is decided by
  Page's trend test on paired data (a row per seed, censoring-aware ranks), and the order must
  also hold between neighbouring values; with two values, or a categorical sweep (which needs
  `compare = [treatment, control]`), by a sign test on the paired outcomes (win, loss, tie or
  undecidable). `all_converge` adds a row asking every value to converge in more than that
  fraction of runs. `where` restricts a claim to the runs with some parameters at given
  values, so that a sweep of two parameters (method × learner) holds one claim per learner.
- `NeedsMoreClaim`: one map needs more of a parameter than another, measured by the
  cost-optimal value on a common grid (fewest episodes or steps to the endpoint, shallow trials
  included) and its bootstrap distribution; tied or uninformative choices decide nothing.

A time claim is decided under both endpoints (near-optimal, and settling, which is descriptive)
and three counts (learning episodes, episodes including shallow trials, environment steps
including them). Every row's two one-sided p-values (the claim, and its opposite) are
Holm-corrected together with the other rows of its experiment's claims, and the verdict is
*reproduced*, *contradicted* or *inconclusive* (`rsrl.statistics.inference.verdicts`). On a
family of maps the claim is judged once per family (a sign test over the maps, the
probability of improvement with a bootstrap over maps, then runs); its per-map rows describe.
docs/statistics.md states every test. Nothing here reads files or runs experiments.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, fields
from typing import Any, Literal

import numpy as np
import pandas as pd

from rsrl.model.config import PARAMETER_DEFAULTS, PARAMETERS, ConfigError
from rsrl.statistics import inference, summaries
from rsrl.statistics.endpoints import COUNTS, ENDPOINTS, survival_times

REPRODUCED, CONTRADICTED, INCONCLUSIVE = (
    inference.REPRODUCED,
    inference.CONTRADICTED,
    inference.INCONCLUSIVE,
)
METRICS = ("time", "mean_return", "route_excess")
CLAIM_KINDS = ("trend", "needs-more")
Direction = Literal["decreasing", "increasing"]
ALPHA = inference.ALPHA
CORRECTION = (
    "Holm over the rows of each experiment; on a map family over its family rows, with each "
    "map's own rows (descriptive) corrected within that map"
)
"""The set each multiplicity correction is applied to, in words, for pages that state it."""


class ClaimError(ValueError):
    """A claim declaration that cannot be used; the message names the field."""


@dataclass(frozen=True)
class TrendClaim:
    """Along `parameter`, `metric` goes in `direction` (a shorter time: "decreasing")."""

    id: str
    experiment: str
    parameter: str
    metric: str = "time"
    direction: Direction = "decreasing"
    all_converge: float | None = None
    """Also ask every value to converge in more than this fraction of runs (its own row)."""
    compare: tuple[str, str] | None = None
    """(treatment, control); a categorical sweep needs it, a numeric one goes by increasing
    value."""
    text: str = ""
    where: tuple[tuple[str, Any], ...] = ()
    """(parameter, value) pairs: the claim is decided on the runs that have them all (e.g.
    ``(("learner", "sarsa"),)`` in a sweep over method and learner); empty: every run."""


@dataclass(frozen=True)
class NeedsMoreClaim:
    """`harder` needs more `parameter` than `easier`: a larger cost-optimal value.

    `easier` and `harder` are values of `by`: two maps (the default), or e.g. two rules.
    `parameter` must be numeric.
    """

    id: str
    experiment: str
    parameter: str
    easier: str
    harder: str
    by: str = "map"
    text: str = ""


ClaimSpec = TrendClaim | NeedsMoreClaim


ROW_COLUMNS = (
    "experiment", "claim", "map", "endpoint", "count", "verdict", "test", "statistic",
    "p_supports", "p_opposes", "p_supports_holm", "p_opposes_holm", "wins", "losses",
    "undecidable", "effect", "criterion", "evidence", "horizon", "order", "descriptive",
    "bootstrap_replicates",
)  # fmt: skip
"""The columns of a decided claim table: what was tested, how, the numbers, the verdict.

`horizon` is the horizon of the restricted means behind the effect (in the row's count);
`order` says, for a trend along three or more values, whether each step between neighbouring
values agrees; `descriptive` marks rows that describe rather than decide (the settling
endpoint, a map of a family); `bootstrap_replicates` is B for a bootstrap p-value, which can
be no smaller than 1/B."""


@dataclass(frozen=True)
class _Test:
    """A row before the correction: the raw one-sided p-values and what they rest on."""

    claim: str
    map: str
    endpoint: str
    count: str
    test: str
    statistic: float
    p_supports: float
    p_opposes: float
    wins: int | None
    losses: int | None
    undecidable: int | None
    effect: str
    criterion: str
    evidence: str
    horizon: float = float("nan")
    order: str = ""
    descriptive: bool = False
    bootstrap_replicates: int | None = None
    family: str = ""
    """The set of rows Holm-corrected together (the experiment, or one map of a family)."""
    breaks_claim: bool = False
    """A step between neighbouring values significantly opposes the claim: not reproduced."""
    breaks_opposite: bool = False
    """A step significantly supports the claim: the opposite trend is not shown either."""
    net: float = 0.0
    """Positive when this map's data lean towards the claim (for a family's sign test)."""
    scores: np.ndarray | None = field(default=None, compare=False)
    """Per pair, its score for the claim (1, 0, ½; `inference.pair_scores`), two-arm rows."""


# --- run tables to arms --------------------------------------------------------------------------


@dataclass(frozen=True)
class _Arm:
    """One configuration's runs by seed: its value and runs."""

    value: Any
    config_id: str
    runs: pd.DataFrame


def _arms(runs: pd.DataFrame, parameter: str, values: Sequence[Any] | None) -> list[_Arm]:
    """Each configuration of one map's sweep, by increasing value or in the order of `values`."""
    groups = [
        _Arm(group[parameter].iloc[0], config_id, group.sort_values("seed"))
        for config_id, group in runs.groupby("config_id", sort=False)
    ]
    if values is None:
        arms = sorted(groups, key=lambda arm: arm.value)
    else:
        arms = [arm for value in values for arm in groups if arm.value == value]
    found = [arm.value for arm in arms]
    if len(set(found)) != len(found) or len(found) < 2:
        raise ValueError(
            f"a sweep needs at least two configurations with distinct {parameter}; got {found}"
        )
    seeds = [tuple(arm.runs["seed"]) for arm in arms]
    if len(set(seeds)) != 1:
        raise ValueError(f"the configurations of the {parameter} sweep ran different seeds")
    return arms


def _ordered(claim: ClaimSpec, values: Iterable[Any]) -> None:
    """Refuse to order text values (alphabetically, by accident): a categorical trend claim
    names its arms with `compare`, and a needs-more claim needs a number."""
    text = sorted({str(value) for value in values if isinstance(value, str)})
    if not text or (isinstance(claim, TrendClaim) and claim.compare is not None):
        return
    wanted = "compare = [treatment, control]" if isinstance(claim, TrendClaim) else "a number"
    raise ClaimError(
        f"claim {claim.id!r}: parameter = {claim.parameter!r} has text values "
        f"({', '.join(text)}), which have no order; allowed: {wanted}"
    )


def _ranked_times(times: np.ndarray, censored: np.ndarray) -> np.ndarray:
    """Times for a median: a censored run after every observed one (+inf)."""
    return np.where(censored, np.inf, times)


def _metric(arm: _Arm, metric: str) -> np.ndarray:
    return arm.runs[metric].to_numpy(float)


def _label(parameter: str, value: Any) -> str:
    return PARAMETERS[parameter].label(value)


def _value(value: Any) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


def _unit(count: str) -> str:
    return "steps" if count == COUNTS[2] else "episodes"


def _described(test: str, endpoint: str) -> str:
    """The test's name, marked descriptive for an endpoint that is not a strict time-to-event."""
    if endpoint in ENDPOINTS and ENDPOINTS[endpoint].descriptive:
        return f"{test}; descriptive ({endpoint}: its plateau depends on the run's last episodes)"
    return test


def _is_descriptive(endpoint: str) -> bool:
    return endpoint in ENDPOINTS and ENDPOINTS[endpoint].descriptive


# --- trend claims: two arms ----------------------------------------------------------------------


def _sign_rows(
    claim: TrendClaim, map_name: str, treatment: _Arm, control: _Arm, options: dict[str, Any]
) -> list[_Test]:
    """Treatment against control, run i against run i, under each endpoint and count."""
    sense = "earlier" if claim.direction == "decreasing" else "later"
    pair = f"{_label(claim.parameter, treatment.value)} vs {_label(claim.parameter, control.value)}"
    rows = []
    for endpoint in ENDPOINTS:
        for count in COUNTS:
            t_a, c_a = survival_times(treatment.runs, endpoint, count)
            t_b, c_b = survival_times(control.runs, endpoint, count)
            outcomes = inference.paired_outcomes(t_a, c_a, t_b, c_b)
            counts = inference.count_outcomes(outcomes)
            wins, losses = counts.wins, counts.losses
            scores = inference.pair_scores(outcomes)
            if claim.direction == "increasing":
                wins, losses, scores = losses, wins, 1.0 - scores
            supports = inference.sign_test(wins, losses, "greater")
            opposes = inference.sign_test(wins, losses, "less")
            effect, horizon = _rmst_effect(t_a, c_a, t_b, c_b, count, options)
            rows.append(
                _Test(
                    claim.id,
                    map_name,
                    endpoint,
                    count,
                    _described("sign test (paired, censoring-aware)", endpoint),
                    supports.statistic,
                    supports.p_value,
                    opposes.p_value,
                    wins,
                    losses,
                    counts.undecidable + counts.ties,
                    effect,
                    f"{pair}: the {endpoint} endpoint comes {sense} for the first in more pairs "
                    "than not (one-sided sign test on decidable pairs).",
                    f"{wins} wins, {losses} losses, {counts.ties} ties, {counts.undecidable} "
                    f"undecidable of {len(t_a)} pairs; {_censoring(treatment, control, endpoint)}",
                    horizon=horizon,
                    descriptive=_is_descriptive(endpoint),
                    net=float(wins - losses),
                    scores=scores,
                )
            )
    return rows


def _censoring(treatment: _Arm, control: _Arm, endpoint: str) -> str:
    reached = ENDPOINTS[endpoint].reached
    return f"reached: {treatment.runs[reached].mean():.0%} vs {control.runs[reached].mean():.0%}"


def _rmst_effect(
    t_a: np.ndarray,
    c_a: np.ndarray,
    t_b: np.ndarray,
    c_b: np.ndarray,
    count: str,
    options: dict[str, Any],
) -> tuple[str, float]:
    """(the paired restricted-mean difference up to the common horizon as text, the horizon).

    The horizon is `inference.common_horizon` of both arms; with no event before it in either
    arm, both restricted means equal the horizon and the effect is not estimable.
    """
    horizon = inference.common_horizon([t_a, t_b], [c_a, c_b])
    unit = _unit(count)
    if not inference.any_event_before([t_a, t_b], [c_a, c_b], horizon):
        return (
            f"restricted mean difference not estimable: no run reaches the endpoint before the "
            f"horizon {horizon:g} {unit}",
            horizon,
        )
    difference = inference.paired_rmst_difference(
        t_a, c_a, t_b, c_b, horizon, seed=options["seed"], n_boot=options["n_boot"]
    )
    return (
        f"restricted mean difference up to {horizon:g} {unit}: {difference.estimate:.4g} "
        f"[{difference.ci_low:.4g}, {difference.ci_high:.4g}]",
        horizon,
    )


# --- trend claims: three or more values ----------------------------------------------------------


def _page_rows(claim: TrendClaim, map_name: str, arms: list[_Arm], options: dict[str, Any]):
    """Page's trend test along the sweep, under each endpoint and count (time claims)."""
    values = ", ".join(_label(claim.parameter, arm.value) for arm in arms)
    rows = []
    for endpoint in ENDPOINTS:
        for count in COUNTS:
            pairs = [survival_times(arm.runs, endpoint, count) for arm in arms]
            times = np.column_stack([t for t, _ in pairs])
            censored = np.column_stack([c for _, c in pairs])
            steps = [
                inference.count_outcomes(
                    inference.paired_outcomes(*pairs[j + 1], *pairs[j])
                )
                for j in range(len(arms) - 1)
            ]  # fmt: skip
            rows.append(
                _trend_row(
                    claim,
                    map_name,
                    endpoint,
                    count,
                    (times, censored),
                    [(s.wins, s.losses) for s in steps],
                    arms,
                    f"the {endpoint} endpoint comes earlier along {values} (Page's trend test, "
                    "paired by seed, censoring-aware ranks), and no step between neighbouring "
                    "values goes the other way.",
                    _medians(pairs, arms),
                    options,
                )
            )
    return rows


def _medians(pairs: list[tuple[np.ndarray, np.ndarray]], arms: list[_Arm]) -> str:
    parts = [
        f"{_value(arm.value)}: {np.median(_ranked_times(t, c)):g}"
        for arm, (t, c) in zip(arms, pairs, strict=True)
    ]
    return "median by value (inf: half or more censored): " + ", ".join(parts)


def _trend_row(
    claim: TrendClaim,
    map_name: str,
    endpoint: str,
    count: str,
    data: np.ndarray | tuple[np.ndarray, np.ndarray],
    steps: list[tuple[int, int]],
    arms: list[_Arm],
    criterion: str,
    evidence: str,
    options: dict[str, Any],
) -> _Test:
    """One Page row, with the neighbouring steps' sign tests as its order check.

    `data` is a (seeds, values) matrix of values, or (times, censored) of times; `steps` holds,
    for each pair of neighbouring values, (wins, losses) of the larger value against the
    smaller in the time or value it decides ("wins": it is smaller).
    """
    matrix, censored = data if isinstance(data, tuple) else (data, None)
    supports = inference.page_trend(matrix, claim.direction, censored)
    opposite = "increasing" if claim.direction == "decreasing" else "decreasing"
    opposes = inference.page_trend(matrix, opposite, censored)
    order, breaks_claim, breaks_opposite = _order(claim, steps, arms, options["alpha"])
    columns = matrix.shape[1]
    expected = supports.rows * sum(range(1, columns + 1)) * (columns + 1) / 2
    return _Test(
        claim.id,
        map_name,
        endpoint,
        count,
        _described("Page's trend test (paired by seed) and neighbouring sign tests", endpoint),
        supports.statistic,
        supports.p_value,
        opposes.p_value,
        None,
        None,
        supports.tied_rows,
        f"{supports.rows} informative seeds",
        criterion,
        evidence,
        order=order,
        descriptive=_is_descriptive(endpoint),
        breaks_claim=breaks_claim,
        breaks_opposite=breaks_opposite,
        net=0.0 if np.isnan(supports.statistic) else float(supports.statistic - expected),
    )


def _order(
    claim: TrendClaim, steps: list[tuple[int, int]], arms: list[_Arm], alpha: float
) -> tuple[str, bool, bool]:
    """(the steps in words, whether one opposes the claim, whether one supports it).

    Each step between neighbouring values is a one-sided sign test in each direction; the
    k − 1 steps' p-values are Holm-corrected within the row, each direction apart. A monotone
    claim is not reproduced when a step significantly opposes it, and its opposite not shown
    when a step significantly supports it.
    """
    claimed = [(w, lo) if claim.direction == "decreasing" else (lo, w) for w, lo in steps]
    for_claim = inference.holm([inference.sign_test(w, lo, "greater").p_value for w, lo in claimed])
    against = inference.holm([inference.sign_test(w, lo, "less").p_value for w, lo in claimed])
    words, broken = [], []
    for j, ((wins, losses), p_against) in enumerate(zip(claimed, against, strict=True)):
        step = f"{_value(arms[j].value)} → {_value(arms[j + 1].value)}"
        words.append(f"{step}: {wins} for, {losses} against")
        if p_against <= alpha:
            broken.append(f"{step} (Holm p {p_against:.2g})")
    breaks_claim = bool(broken)
    breaks_opposite = bool(np.any(for_claim <= alpha))
    head = f"broken against the claim at {', '.join(broken)}" if broken else "no step opposes it"
    return f"{head}; steps: {'; '.join(words)}", breaks_claim, breaks_opposite


def _value_rows(
    claim: TrendClaim, map_name: str, arms: list[_Arm], options: dict[str, Any]
) -> list[_Test]:
    """A claim on a per-run value (mean return, route excess): Page's test or a sign test."""
    metric = claim.metric
    if metric not in arms[0].runs:
        return []
    name = {"mean_return": "mean learning-phase return", "route_excess": "final route excess"}[
        metric
    ]
    means = ", ".join(
        f"{_label(claim.parameter, a.value)}: {np.mean(_metric(a, metric)):.4g}" for a in arms
    )
    endpoint = metric.replace("_", "-")
    if len(arms) >= 3 and claim.compare is None:
        matrix = np.column_stack([_metric(arm, metric) for arm in arms])
        with np.errstate(invalid="ignore"):  # inf − inf: two runs that never reach the goal
            neighbours = np.diff(matrix, axis=1)
        steps = [_value_signs(neighbours[:, j]) for j in range(len(arms) - 1)]
        return [
            _trend_row(
                claim,
                map_name,
                endpoint,
                "per run",
                matrix,
                steps,
                arms,
                f"the {name} is {claim.direction} along the sweep (Page's trend test, paired "
                "by seed), and no step between neighbouring values goes the other way.",
                f"mean by value: {means}",
                options,
            )
        ]
    treatment, control = (arms[-1], arms[0]) if claim.compare is None else (arms[0], arms[1])
    with np.errstate(invalid="ignore"):
        difference = _metric(treatment, metric) - _metric(control, metric)
    smaller, larger = _value_signs(difference)
    wins, losses = (smaller, larger) if claim.direction == "decreasing" else (larger, smaller)
    supports = inference.sign_test(wins, losses, "greater")
    opposes = inference.sign_test(wins, losses, "less")
    with np.errstate(invalid="ignore"):
        towards = difference < 0 if claim.direction == "decreasing" else difference > 0
        away = difference > 0 if claim.direction == "decreasing" else difference < 0
    return [
        _Test(
            claim.id,
            map_name,
            endpoint,
            "per run",
            "sign test (paired)",
            supports.statistic,
            supports.p_value,
            opposes.p_value,
            wins,
            losses,
            len(difference) - wins - losses,
            f"mean paired difference {_finite_mean(difference):.4g} (pairs with a finite value)",
            f"the {name} is {claim.direction} from {_label(claim.parameter, control.value)} to "
            f"{_label(claim.parameter, treatment.value)} in more pairs than not.",
            f"mean by value: {means}",
            net=float(wins - losses),
            scores=np.select([towards, away], [1.0, 0.0], 0.5),
        )
    ]


def _value_signs(difference: np.ndarray) -> tuple[int, int]:
    """(pairs whose difference is negative, pairs whose difference is positive); inf − inf is
    neither."""
    with np.errstate(invalid="ignore"):
        return int(np.sum(difference < 0)), int(np.sum(difference > 0))


def _finite_mean(values: np.ndarray) -> float:
    finite = values[np.isfinite(values)]
    return float(finite.mean()) if len(finite) else float("nan")


def _all_converge_rows(claim: TrendClaim, map_name: str, arms: list[_Arm]) -> list[_Test]:
    """Every value converges in more than `all_converge` of its runs (exact binomial tests).

    Supported when every configuration's test of "more than the fraction" rejects (the largest
    p-value, an intersection-union test); opposed when some configuration's test of "less"
    rejects (the smallest p-value times the number of configurations, Bonferroni).
    """
    from scipy import stats as scipy_stats  # imported when a claim is decided, not at start

    fraction = claim.all_converge
    rows = []
    for endpoint, spec in ENDPOINTS.items():
        counts = [(int(arm.runs[spec.reached].sum()), len(arm.runs)) for arm in arms]
        greater = [scipy_stats.binomtest(k, n, fraction, "greater").pvalue for k, n in counts]
        less = [scipy_stats.binomtest(k, n, fraction, "less").pvalue for k, n in counts]
        listing = ", ".join(
            f"{_label(claim.parameter, arm.value)}: {k}/{n}"
            for arm, (k, n) in zip(arms, counts, strict=True)
        )
        lowest = min(k / n for k, n in counts)
        rows.append(
            _Test(
                f"{claim.id} (all converge)",
                map_name,
                endpoint,
                "runs",
                _described("exact binomial tests", endpoint),
                lowest,
                float(max(greater)),
                float(min(1.0, min(less) * len(less))),
                None,
                None,
                None,
                f"lowest fraction {lowest:.2f}",
                f"every {claim.parameter} reaches the {endpoint} endpoint in more than "
                f"{fraction:.0%} of runs.",
                f"runs that reached it: {listing}",
                descriptive=_is_descriptive(endpoint),
            )
        )
    return rows


def _map_rows(claim: TrendClaim, map_name: str, group: pd.DataFrame, options: dict[str, Any]):
    """`claim` on one map's runs, before correction."""
    if claim.compare is None:
        _ordered(claim, group[claim.parameter].unique())
    arms = _arms(group, claim.parameter, claim.compare)
    if claim.metric != "time":
        rows = _value_rows(claim, map_name, arms, options)
    elif len(arms) >= 3 and claim.compare is None:
        rows = _page_rows(claim, map_name, arms, options)
    else:
        treatment, control = (arms[-1], arms[0]) if claim.compare is None else arms[:2]
        rows = _sign_rows(claim, map_name, treatment, control, options)
    if claim.all_converge is not None:
        rows += _all_converge_rows(claim, map_name, arms)
    return rows


def check_trend(
    runs: pd.DataFrame,
    claim: TrendClaim,
    options: dict[str, Any],
    families: Mapping[str, str] | None = None,
) -> list[_Test]:
    """`claim` tested on each map of `runs` (the runs of its experiment), before correction.

    A map that belongs to a family (`families`: map name -> family name) gets descriptive rows,
    corrected within the map; each family then gets one row per endpoint and count that
    decides (`_family_rows`).
    """
    families = families or {}
    rows: list[_Test] = []
    members: dict[str, list[_Test]] = {}
    for map_name, group in runs.groupby("map", sort=True):
        name = str(map_name)
        found = _map_rows(claim, name, group, options)
        if name in families:
            found = [
                _replace(row, descriptive=True, family=f"{claim.experiment} / {name}")
                for row in found
            ]
            members.setdefault(families[name], []).extend(found)
        rows += found
    for family, found in members.items():
        rows += _family_rows(family, found, options)
    return rows


def _replace(row: _Test, **changes: Any) -> _Test:
    values = {f.name: getattr(row, f.name) for f in fields(_Test)}
    return _Test(**{**values, **changes})


def _family_rows(family: str, rows: list[_Test], options: dict[str, Any]) -> list[_Test]:
    """The family's verdict rows: per claim row, endpoint and count, a sign test over maps.

    Each map leans towards the claim (its `net`: wins − losses, or Page's L above its null
    mean) or away from it, or neither; the exact sign test over the maps that lean decides.
    Its effect, for a comparison of two arms, is the probability of improvement over all pairs
    (`inference.pair_scores`) with a two-stage bootstrap over maps, then runs within each map
    (`inference.hierarchical_mean`).
    """
    keyed: dict[tuple[str, str, str], list[_Test]] = {}
    for row in rows:
        keyed.setdefault((row.claim, row.endpoint, row.count), []).append(row)
    decided = []
    for (claim_id, endpoint, count), found in keyed.items():
        if claim_id.endswith("(all converge)"):
            continue  # described per map only (docs/statistics.md)
        nets = np.array([row.net for row in found])
        towards, away = int(np.sum(nets > 0)), int(np.sum(nets < 0))
        supports = inference.sign_test(towards, away, "greater")
        opposes = inference.sign_test(towards, away, "less")
        if all(row.scores is not None for row in found):
            estimate, low, high = inference.hierarchical_mean(
                [row.scores for row in found], seed=options["seed"], n_boot=options["n_boot"]
            )
            pairs = sum(len(row.scores) for row in found)
            effect = (
                f"probability of improvement {estimate:.3f} [{low:.3f}, {high:.3f}] over "
                f"{pairs} pairs on {len(found)} maps"
            )
        else:
            effect = f"share of maps leaning towards the claim {towards / len(found):.3f}"
        decided.append(
            _Test(
                claim_id,
                family,
                endpoint,
                count,
                _described("sign test over the family's maps", endpoint),
                supports.statistic,
                supports.p_value,
                opposes.p_value,
                towards,
                away,
                len(found) - towards - away,
                effect,
                f"on {family}, more maps lean towards the claim than away from it (one-sided "
                "exact sign test over maps; each map's own rows are descriptive).",
                f"{towards} maps lean towards the claim, {away} away, "
                f"{len(found) - towards - away} neither, of {len(found)}",
                descriptive=_is_descriptive(endpoint),
            )
        )
    return decided


# --- needs-more claims -------------------------------------------------------------------------


@dataclass(frozen=True)
class CostOptimum:
    """The cost-optimal value of one side of a needs-more claim, for one endpoint and count."""

    side: str
    grid: tuple[Any, ...]
    cheapest: inference.CheapestColumn

    @property
    def value(self) -> Any:
        """The cost-optimal value, or None when tied (undetermined)."""
        best = self.cheapest.best
        return None if best is None else self.grid[best]

    @property
    def at_edge(self) -> bool:
        """Whether the optimum is the grid's first or last value (the true one may lie beyond)."""
        return self.cheapest.best in (0, len(self.grid) - 1)

    def text(self) -> str:
        if self.value is None:
            return f"{self.side} undetermined (restricted means tied)"
        edge = " (at the edge of the grid)" if self.at_edge else ""
        return f"{self.side} {_value(self.value)}{edge}"


def cost_optima(
    runs: pd.DataFrame, claim: NeedsMoreClaim, endpoint: str, count: str, options: dict[str, Any]
) -> tuple[float, dict[str, CostOptimum]]:
    """(horizon, {side: CostOptimum}) of a needs-more claim on `runs` in one endpoint and count.

    The cost of a value is its restricted mean time to the endpoint up to one horizon common
    to every configuration of both sides (`inference.common_horizon`); each side's cheapest
    value is bootstrapped over seeds (`inference.cheapest_column`).
    """
    _ordered(claim, runs[claim.parameter].unique())
    arms = {side: _arms(runs[runs[claim.by] == side], claim.parameter, None)
            for side in (claim.easier, claim.harder)}  # fmt: skip
    grids = {side: tuple(arm.value for arm in found) for side, found in arms.items()}
    if grids[claim.easier] != grids[claim.harder]:
        raise ValueError(
            f"claim {claim.id}: both sides need one common {claim.parameter} grid; got "
            f"{list(grids[claim.easier])} and {list(grids[claim.harder])}"
        )
    data = {side: [survival_times(arm.runs, endpoint, count) for arm in found]
            for side, found in arms.items()}  # fmt: skip
    every = [pair for pairs in data.values() for pair in pairs]
    horizon = inference.common_horizon([t for t, _ in every], [c for _, c in every])
    optima = {}
    for side, pairs in data.items():
        cheapest = inference.cheapest_column(
            np.column_stack([t for t, _ in pairs]),
            np.column_stack([c for _, c in pairs]),
            horizon,
            seed=options["seed"],
            n_boot=options["n_boot"],
        )
        optima[side] = CostOptimum(side, grids[side], cheapest)
    return horizon, optima


def check_needs_more(
    runs: pd.DataFrame, claim: NeedsMoreClaim, options: dict[str, Any]
) -> list[_Test]:
    """The cost-optimal value of `parameter` on each side, compared between the two sides.

    With the two sides' bootstraps independent, P(harder's choice > easier's) is the support:
    p_supports = 1 − that probability, p_opposes = 1 − P(harder's choice < easier's), each at
    least 1/B (B replicates cannot show less). A replicate with tied restricted means chooses
    nothing, and a side whose own estimate is tied makes the row inconclusive (p-values 1).
    """
    sides = set(runs[claim.by])
    if claim.easier not in sides or claim.harder not in sides:
        return []
    rows = []
    floor = 1.0 / options["n_boot"]
    for endpoint in ENDPOINTS:
        for count in COUNTS[1:]:
            horizon, optima = cost_optima(runs, claim, endpoint, count, options)
            easy, hard = optima[claim.easier], optima[claim.harder]
            grid = easy.grid
            a, b = easy.cheapest.shares, hard.cheapest.shares
            later = float(
                sum(a[i] * b[j] for i in range(len(grid)) for j in range(i + 1, len(grid)))
            )
            earlier = float(sum(a[i] * b[j] for i in range(len(grid)) for j in range(i)))
            decided = easy.value is not None and hard.value is not None
            p_supports = max(1.0 - later, floor) if decided else 1.0
            p_opposes = max(1.0 - earlier, floor) if decided else 1.0
            rows.append(
                _Test(
                    claim.id,
                    _needs_more_label(claim, runs),
                    endpoint,
                    count,
                    _described("cost-optimal value, bootstrap over seeds", endpoint),
                    later,
                    p_supports,
                    p_opposes,
                    None,
                    None,
                    None,
                    f"cost-optimal {claim.parameter}: {easy.text()}, {hard.text()}",
                    f"the cheapest {claim.parameter} on {claim.harder} (fewest {count} to the "
                    f"{endpoint} endpoint, restricted mean up to {horizon:g} {_unit(count)}) is "
                    f"larger than on {claim.easier}.",
                    _optima_evidence(claim, easy, hard, later, earlier),
                    horizon=horizon,
                    descriptive=_is_descriptive(endpoint),
                    bootstrap_replicates=options["n_boot"],
                )
            )
    return rows


def _optima_evidence(
    claim: NeedsMoreClaim, easy: CostOptimum, hard: CostOptimum, later: float, earlier: float
) -> str:
    grid = ", ".join(_value(v) for v in easy.grid)
    parts = [
        f"{o.side}: restricted means [{', '.join(f'{m:.4g}' for m in o.cheapest.rmst)}], "
        f"bootstrap shares {_shares(o.cheapest.shares)}, undetermined {o.cheapest.undetermined:.2f}"
        for o in (easy, hard)
    ]
    return (
        f"{claim.parameter} in [{grid}]; " + "; ".join(parts)
        + f"; P(larger) = {later:.3f}, P(smaller) = {earlier:.3f}"
    )  # fmt: skip


def cost_optimum_table(
    runs: pd.DataFrame,
    claim: NeedsMoreClaim,
    *,
    n_boot: int = inference.N_BOOTSTRAP,
    seed: int = 0,
) -> pd.DataFrame:
    """The bootstrap distribution behind a needs-more claim, for reading: one row per side,
    endpoint, count and value, with its restricted mean and its share of replicates.

    Columns: side, endpoint, count, horizon, value, restricted_mean, share, cost_optimal (the
    estimate), and undetermined (the side's share of tied replicates, on every row).
    """
    options = {"n_boot": n_boot, "seed": seed}
    subset = runs[runs["experiment"] == claim.experiment]
    rows = []
    for endpoint in ENDPOINTS:
        for count in COUNTS[1:]:
            horizon, optima = cost_optima(subset, claim, endpoint, count, options)
            for optimum in optima.values():
                for j, value in enumerate(optimum.grid):
                    rows.append(
                        {
                            "side": optimum.side,
                            "endpoint": endpoint,
                            "count": count,
                            "horizon": horizon,
                            "value": value,
                            "restricted_mean": optimum.cheapest.rmst[j],
                            "share": optimum.cheapest.shares[j],
                            "cost_optimal": optimum.cheapest.best == j,
                            "undetermined": optimum.cheapest.undetermined,
                        }
                    )
    return pd.DataFrame(rows)


def _needs_more_label(claim: NeedsMoreClaim, runs: pd.DataFrame) -> str:
    """The row's `map`: "map_a vs map_b", or "map_b: paper vs wall-follow" within a map."""
    if claim.by == "map":
        return f"{claim.easier} vs {claim.harder}"
    maps = ", ".join(sorted(set(runs["map"])))
    return f"{maps}: {claim.by} {claim.easier} vs {claim.harder}"


def _shares(shares: np.ndarray) -> str:
    return "[" + ", ".join(f"{share:.2f}" for share in shares) + "]"


# --- the table ---------------------------------------------------------------------------------


def check(
    runs: pd.DataFrame,
    claim: ClaimSpec,
    options: dict[str, Any],
    families: Mapping[str, str] | None = None,
) -> list[_Test]:
    """`claim` tested on the runs of its experiment in `runs` (no rows when it has none)."""
    subset = runs[runs["experiment"] == claim.experiment]
    if isinstance(claim, TrendClaim):
        for name, value in claim.where:
            if name in subset:
                subset = subset[subset[name] == value]
            elif value != PARAMETER_DEFAULTS[name]:  # a table from before `name`: its default
                subset = subset.iloc[:0]
    if subset.empty:
        return []
    if isinstance(claim, TrendClaim):
        return check_trend(subset, claim, options, families)
    return check_needs_more(subset, claim, options)


def claims_table(
    runs: pd.DataFrame,
    claims: Iterable[ClaimSpec],
    *,
    n_boot: int = inference.N_BOOTSTRAP,
    seed: int = 0,
    alpha: float = ALPHA,
    families: Mapping[str, str] | None = None,
) -> pd.DataFrame:
    """Every claim decided on `runs`, one row per claim, map, endpoint and count (`ROW_COLUMNS`).

    The rows' one-sided p-values are Holm-corrected together within each experiment (the
    family is an experiment's claim rows, so a sweep's report and this table agree); on maps
    of a family (`families`: map name -> family name) the family's rows decide and each map's
    own rows, corrected within the map, describe. A trend row that Holm would call reproduced
    is inconclusive when a step between neighbouring values significantly opposes it (and
    likewise for contradicted). A claim whose experiment is not in `runs` gets no row.
    """
    claims = list(claims)
    options = {"n_boot": n_boot, "seed": seed, "alpha": alpha}
    tested = [
        (claim.experiment, row) for claim in claims for row in check(runs, claim, options, families)
    ]
    columns = list(ROW_COLUMNS)
    if not tested:
        return pd.DataFrame(columns=columns)
    kept = [f.name for f in fields(_Test) if f.name in ROW_COLUMNS]
    frame = pd.DataFrame([{name: getattr(row, name) for name in kept} for _, row in tested])
    frame.insert(0, "experiment", [experiment for experiment, _ in tested])
    family = np.array([row.family or experiment for experiment, row in tested])
    tested = [row for _, row in tested]
    for name in dict.fromkeys(family):
        chosen = family == name
        corrected = inference.verdicts(
            frame["p_supports"][chosen], frame["p_opposes"][chosen], alpha
        )
        frame.loc[chosen, "p_supports_holm"] = corrected["p_supports_holm"].to_numpy()
        frame.loc[chosen, "p_opposes_holm"] = corrected["p_opposes_holm"].to_numpy()
        frame.loc[chosen, "verdict"] = corrected["verdict"].to_numpy()
    broken_claim = np.array([row.breaks_claim for row in tested])
    broken_opposite = np.array([row.breaks_opposite for row in tested])
    frame.loc[broken_claim & (frame["verdict"] == REPRODUCED).to_numpy(), "verdict"] = INCONCLUSIVE
    frame.loc[broken_opposite & (frame["verdict"] == CONTRADICTED).to_numpy(), "verdict"] = (
        INCONCLUSIVE
    )
    for column in ("wins", "losses", "undecidable", "bootstrap_replicates"):
        frame[column] = frame[column].astype("Int64")
    return frame[columns]


SENSITIVITY_TOLERANCES = (1.0, 1.1, 1.2, 1.5)
"""Convergence tolerances (steps ≤ ⌈tolerance·L*⌉) of the sensitivity table."""


def claims_sensitivity(
    episodes: pd.DataFrame | Mapping[float, pd.DataFrame],
    claims: Sequence[ClaimSpec],
    *,
    tolerances: Sequence[float] = SENSITIVITY_TOLERANCES,
    n_boot: int = inference.N_BOOTSTRAP,
    seed: int = 0,
) -> pd.DataFrame:
    """The verdict of each claim row under each tolerance of both endpoints' window tests.

    `episodes` is an episode table, or its run tables by tolerance (computed once, beside the
    results table: `rsrl.execution.derived.runs_by_tolerance`)."""
    columns = {}
    key = ["experiment", "claim", "map", "endpoint", "count"]
    for tolerance in tolerances:
        runs = (
            episodes[tolerance]
            if isinstance(episodes, Mapping)
            else summaries.run_convergence(episodes, tolerance=tolerance)
        )
        table = claims_table(runs, claims, n_boot=n_boot, seed=seed)
        columns[f"tolerance {tolerance:g}"] = table.set_index(key)["verdict"]
    return pd.DataFrame(columns).reset_index()


def claim_texts(claims: Iterable[ClaimSpec]) -> dict[str, str]:
    """What each claim row's `claim` says, in words (including the "all converge" rows)."""
    texts = {}
    for claim in claims:
        texts[claim.id] = claim.text or claim.id
        if isinstance(claim, TrendClaim) and claim.all_converge is not None:
            texts[f"{claim.id} (all converge)"] = (
                f"every {claim.parameter} converges in more than {claim.all_converge:.0%} of runs"
            )
    return texts


def p_text(p: float, replicates: Any = None) -> str:
    """A p-value for reading: ``p = 0.012``, or ``p < 0.0005`` for a bootstrap p-value at its
    floor 1/B (B `replicates`), which B resamples cannot resolve further."""
    if replicates is not None and not pd.isna(replicates) and p <= 1.0 / int(replicates):
        return f"p < 1/{int(replicates)} = {1.0 / int(replicates):.2g}"
    return f"p = {p:.3g}"


def claims_markdown(rows: pd.DataFrame) -> str:
    """Decided claim rows as Markdown: a bullet per row, the verdict in bold."""
    lines = []
    for row in rows.itertuples():
        replicates = getattr(row, "bootstrap_replicates", None)
        order = f" Order: {row.order}." if getattr(row, "order", "") else ""
        described = " (descriptive)" if getattr(row, "descriptive", False) else ""
        lines.append(
            f"- **{row.claim} on {row.map}, {row.endpoint}, {row.count}: {row.verdict}**"
            f"{described} — {row.test}; {p_text(row.p_supports, replicates)} (Holm "
            f"{row.p_supports_holm:.3g}), opposite direction {p_text(row.p_opposes, replicates)} "
            f"(Holm {row.p_opposes_holm:.3g}). {row.criterion} {row.evidence}; {row.effect}."
            f"{order}"
        )
    return "\n".join(lines)


def verdict_summary(rows: pd.DataFrame) -> pd.DataFrame:
    """Verdicts pivoted for reading: a row per claim and map, a column per endpoint and count."""
    if rows.empty:
        return rows
    table = rows.pivot_table(
        index=["claim", "map"],
        columns=["endpoint", "count"],
        values="verdict",
        aggfunc="first",
        sort=False,
    )
    return table.reset_index()


_TREND_KEYS = {f.name for f in fields(TrendClaim)} | {"kind"}
_NEEDS_MORE_KEYS = {f.name for f in fields(NeedsMoreClaim)} | {"kind"}


def claim_from_mapping(table: Mapping[str, Any], source: str) -> ClaimSpec:
    """A claim from a registry ``[[claim]]`` table, validated; errors name the file and field.

    ``kind = "trend"`` (the default) takes the fields of `TrendClaim`, ``kind = "needs-more"``
    those of `NeedsMoreClaim`. A text parameter (``method``, ``rules``) has no order: a trend
    claim on it needs ``compare``, and a needs-more claim cannot be about it.
    """
    where = f"{source}: claim {table.get('id', '?')!r}"
    kind = table.get("kind", "trend")
    if kind not in CLAIM_KINDS:
        raise ClaimError(f"{where}: kind = {kind!r} is unknown; allowed: {', '.join(CLAIM_KINDS)}")
    allowed = _TREND_KEYS if kind == "trend" else _NEEDS_MORE_KEYS
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise ClaimError(
            f"{where}: unknown key {unknown[0]!r}; allowed: {', '.join(sorted(allowed))}"
        )
    values = {k: v for k, v in table.items() if k != "kind"}
    for key in ("id", "experiment", "parameter"):
        if not isinstance(values.get(key), str) or not values[key]:
            raise ClaimError(f"{where}: needs {key} (a text)")
    if values["parameter"] not in PARAMETERS:
        raise ClaimError(
            f"{where}: parameter = {values['parameter']!r} is unknown; "
            f"allowed: {', '.join(PARAMETERS)}"
        )
    categorical = PARAMETERS[values["parameter"]].kind is str
    if kind == "needs-more":
        if categorical:
            raise ClaimError(
                f"{where}: parameter = {values['parameter']!r} is categorical; allowed for a "
                "needs-more claim: a numeric parameter"
            )
        for key in ("easier", "harder"):
            if not isinstance(values.get(key), str):
                raise ClaimError(f"{where}: needs {key} (a map name)")
        return NeedsMoreClaim(**values)
    choices = {"metric": METRICS, "direction": ("decreasing", "increasing")}
    for key, allowed_values in choices.items():
        if key in values and values[key] not in allowed_values:
            raise ClaimError(
                f"{where}: {key} = {values[key]!r} is unknown; allowed: {', '.join(allowed_values)}"
            )
    fraction = values.get("all_converge")
    if fraction is not None and not (isinstance(fraction, int | float) and 0 < fraction < 1):
        raise ClaimError(f"{where}: all_converge = {fraction!r}; allowed: 0 < all_converge < 1")
    if "where" in values:
        values["where"] = _where(where, values["where"], values["parameter"])
    compare = values.get("compare")
    if compare is not None:
        if not (isinstance(compare, list) and len(compare) == 2):
            raise ClaimError(f"{where}: compare must be [treatment, control]")
        values["compare"] = tuple(compare)
    elif categorical:
        raise ClaimError(
            f"{where}: parameter = {values['parameter']!r} is categorical and has no order; "
            "needs compare = [treatment, control]"
        )
    return TrendClaim(**values)


def _where(where: str, table: Any, parameter: str) -> tuple[tuple[str, Any], ...]:
    """A claim's `where` table as (parameter, value) pairs, each value checked like a run's."""
    if not isinstance(table, Mapping) or not table:
        raise ClaimError(f"{where}: where must be a table of parameters, e.g. {{ learner = ... }}")
    pairs = []
    for name, value in table.items():
        if name not in PARAMETERS or name == parameter:
            raise ClaimError(
                f"{where}: where.{name} is not allowed; allowed: a parameter other than "
                f"{parameter}: {', '.join(n for n in PARAMETERS if n != parameter)}"
            )
        try:
            pairs.append((name, PARAMETERS[name].check(value)))
        except ConfigError as error:
            raise ClaimError(f"{where}: where.{error}") from None
    return tuple(pairs)
