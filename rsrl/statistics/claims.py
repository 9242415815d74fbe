"""Claims about sweeps, declared as data and decided by paired tests that handle censoring.

A claim names an experiment and says what its runs should show. Two kinds cover the paper's
claims and most a user would write:

- `TrendClaim`: along a swept parameter, a metric moves in a stated direction: the time to an
  endpoint (``metric = "time"``: convergence gets earlier), the mean learning-phase return, or
  the final greedy route's excess over L*. With three or more numeric values it is decided by
  Page's trend test on paired data (a row per seed); with two values, or a categorical sweep
  (`compare = [treatment, control]`), by a sign test on the paired outcomes (win, loss, tie or
  undecidable). `all_converge` adds a row asking every value to converge in more than that
  fraction of runs. `where` restricts a claim to the runs with some parameters at given
  values, so that a sweep of two parameters (method × learner) holds one claim per learner.
- `NeedsMoreClaim`: one map needs more of a parameter than another, measured by the
  cost-optimal value on a common grid (fewest episodes or steps to the endpoint, shallow trials
  included) and its bootstrap distribution.

A time claim is decided under both endpoints (near-optimal and settling) and three counts
(learning episodes, episodes including shallow trials, environment steps including them). Every
row's two one-sided p-values (the claim, and its opposite) are Holm-corrected together with the
other rows of its experiment's claims, and the verdict is *reproduced*, *contradicted* or
*inconclusive* (`rsrl.statistics.inference.verdicts`). docs/statistics.md states every test. Nothing
here reads files or runs experiments.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass, fields
from typing import Any, Literal

import numpy as np
import pandas as pd

from rsrl.model.config import PARAMETER_DEFAULTS, PARAMETERS, ConfigError
from rsrl.statistics import endpoints, inference, summaries

REPRODUCED, CONTRADICTED, INCONCLUSIVE = (
    inference.REPRODUCED,
    inference.CONTRADICTED,
    inference.INCONCLUSIVE,
)
ENDPOINTS: Mapping[str, tuple[str, str, str]] = {
    "near-optimal": ("convergence_episode", "steps_to_convergence", "converged"),
    "settling": ("settling_episode", "steps_to_settling", "settled"),
}
"""Endpoint name -> (episode column, steps column, reached column) of a run table."""
COUNTS = ("learning episodes", "episodes incl. shallow trials", "steps incl. shallow trials")
"""What a time is counted in: the paper's, and the two fair accountings."""
METRICS = ("time", "mean_return", "route_excess")
CLAIM_KINDS = ("trend", "needs-more")
Direction = Literal["decreasing", "increasing"]
ALPHA = inference.ALPHA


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
    """(treatment, control) of a categorical sweep; a numeric one goes by increasing value."""
    text: str = ""
    where: tuple[tuple[str, Any], ...] = ()
    """(parameter, value) pairs: the claim is decided on the runs that have them all (e.g.
    ``(("learner", "sarsa"),)`` in a sweep over method and learner); empty: every run."""


@dataclass(frozen=True)
class NeedsMoreClaim:
    """`harder` needs more `parameter` than `easier`: a larger cost-optimal value.

    `easier` and `harder` are values of `by`: two maps (the default), or e.g. two rules.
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
    "undecidable", "effect", "criterion", "evidence",
)  # fmt: skip
"""The columns of a decided claim table: what was tested, how, the numbers, the verdict."""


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


# --- run tables to paired times ----------------------------------------------------------------


@dataclass(frozen=True)
class _Arm:
    """One configuration's runs by seed: its value, times, censoring and horizon."""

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


def survival_times(arm_runs: pd.DataFrame, endpoint: str, count: str) -> tuple[np.ndarray, ...]:
    """(times, censored) of each run for `endpoint` in `count`; a censored run at its horizon.

    Learning episodes: the endpoint episode, censored at the last episode a window can start.
    With shallow trials: the same plus `ep_rule`. Steps: the steps paid before the endpoint,
    shallow trials included, censored at the run's total steps.
    """
    episode, steps, _ = ENDPOINTS[endpoint]
    if count == COUNTS[2]:
        censored = np.isnan(arm_runs[steps].to_numpy(float))
        times = np.where(censored, arm_runs["total_steps"], arm_runs[steps])
        return times.astype(float), censored
    horizon = arm_runs["learn_episodes"].to_numpy(float) - summaries.CONVERGENCE_WINDOW + 1
    shift = arm_runs["ep_rule"].to_numpy(float) if count == COUNTS[1] else 0.0
    times, censored = endpoints.survival_data(arm_runs[episode].to_numpy(float), horizon)
    return times + shift, censored


def _ranked_times(times: np.ndarray, censored: np.ndarray) -> np.ndarray:
    """Times for ranking: a censored run after every observed one (+inf)."""
    return np.where(censored, np.inf, times)


def _metric(arm: _Arm, metric: str) -> np.ndarray:
    return arm.runs[metric].to_numpy(float)


# --- trend claims --------------------------------------------------------------------------------


def _label(parameter: str, value: Any) -> str:
    return PARAMETERS[parameter].label(value)


def _sign_rows(
    claim: TrendClaim, map_name: str, treatment: _Arm, control: _Arm, boot: dict[str, Any]
) -> list[_Test]:
    """Treatment against control, run i against run i, under each endpoint and count."""
    sense = "earlier" if claim.direction == "decreasing" else "later"
    pair = f"{_label(claim.parameter, treatment.value)} vs {_label(claim.parameter, control.value)}"
    rows = []
    for endpoint in ENDPOINTS:
        for count in COUNTS:
            t_a, c_a = survival_times(treatment.runs, endpoint, count)
            t_b, c_b = survival_times(control.runs, endpoint, count)
            counts = inference.count_outcomes(inference.paired_outcomes(t_a, c_a, t_b, c_b))
            wins, losses = counts.wins, counts.losses
            if claim.direction == "increasing":
                wins, losses = losses, wins
            supports = inference.sign_test(wins, losses, "greater")
            opposes = inference.sign_test(wins, losses, "less")
            effect = _rmst_effect(t_a, c_a, t_b, c_b, count, boot)
            rows.append(
                _Test(
                    claim.id,
                    map_name,
                    endpoint,
                    count,
                    "sign test (paired, censoring-aware)",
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
                )
            )
    return rows


def _censoring(treatment: _Arm, control: _Arm, endpoint: str) -> str:
    reached = ENDPOINTS[endpoint][2]
    return f"reached: {treatment.runs[reached].mean():.0%} vs {control.runs[reached].mean():.0%}"


def _rmst_effect(
    t_a: np.ndarray,
    c_a: np.ndarray,
    t_b: np.ndarray,
    c_b: np.ndarray,
    count: str,
    boot: dict[str, Any],
) -> str:
    """The paired restricted-mean difference up to the common horizon, as text."""
    horizon = float(min(t_a[c_a].min(initial=t_a.max()), t_b[c_b].min(initial=t_b.max())))
    try:
        difference = inference.paired_rmst_difference(t_a, c_a, t_b, c_b, horizon, **boot)
    except ValueError as error:
        return f"restricted mean not defined ({error})"
    unit = "steps" if count == COUNTS[2] else "episodes"
    return (
        f"restricted mean difference up to {horizon:g} {unit}: {difference.estimate:.4g} "
        f"[{difference.ci_low:.4g}, {difference.ci_high:.4g}]"
    )


def _page_rows(claim: TrendClaim, map_name: str, arms: list[_Arm]) -> list[_Test]:
    """Page's trend test along the sweep, under each endpoint and count (time claims)."""
    values = ", ".join(_label(claim.parameter, arm.value) for arm in arms)
    rows = []
    for endpoint in ENDPOINTS:
        for count in COUNTS:
            matrix = np.column_stack(
                [_ranked_times(*survival_times(arm.runs, endpoint, count)) for arm in arms]
            )
            rows.append(
                _trend_row(
                    claim,
                    map_name,
                    endpoint,
                    count,
                    matrix,
                    f"the {endpoint} endpoint comes earlier along {values} (Page's trend test, "
                    "paired by seed, a censored run ranked last).",
                    _medians(arms, endpoint, count),
                )
            )
    return rows


def _medians(arms: list[_Arm], endpoint: str, count: str) -> str:
    parts = []
    for arm in arms:
        times, censored = survival_times(arm.runs, endpoint, count)
        median = np.median(_ranked_times(times, censored))
        parts.append(
            f"{arm.value if not isinstance(arm.value, float) else f'{arm.value:g}'}: {median:g}"
        )
    return "median by value (inf: half or more censored): " + ", ".join(parts)


def _trend_row(
    claim: TrendClaim,
    map_name: str,
    endpoint: str,
    count: str,
    matrix: np.ndarray,
    criterion: str,
    evidence: str,
) -> _Test:
    supports = inference.page_trend(matrix, claim.direction)
    opposite = "increasing" if claim.direction == "decreasing" else "decreasing"
    opposes = inference.page_trend(matrix, opposite)
    return _Test(
        claim.id,
        map_name,
        endpoint,
        count,
        "Page's trend test (paired by seed)",
        supports.statistic,
        supports.p_value,
        opposes.p_value,
        None,
        None,
        supports.tied_rows,
        f"{supports.rows} informative seeds",
        criterion,
        evidence,
    )


def _value_rows(claim: TrendClaim, map_name: str, arms: list[_Arm]) -> list[_Test]:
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
        return [
            _trend_row(
                claim,
                map_name,
                endpoint,
                "per run",
                matrix,
                f"the {name} is {claim.direction} along the sweep (Page's trend test, paired "
                "by seed).",
                f"mean by value: {means}",
            )
        ]
    treatment, control = (arms[-1], arms[0]) if claim.compare is None else (arms[0], arms[1])
    difference = _metric(treatment, metric) - _metric(control, metric)
    wins = int(np.sum(difference < 0 if claim.direction == "decreasing" else difference > 0))
    losses = int(np.sum(difference > 0 if claim.direction == "decreasing" else difference < 0))
    supports = inference.sign_test(wins, losses, "greater")
    opposes = inference.sign_test(wins, losses, "less")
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
        )
    ]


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
    for endpoint, (_, _, reached) in ENDPOINTS.items():
        counts = [(int(arm.runs[reached].sum()), len(arm.runs)) for arm in arms]
        greater = [scipy_stats.binomtest(k, n, fraction, "greater").pvalue for k, n in counts]
        less = [scipy_stats.binomtest(k, n, fraction, "less").pvalue for k, n in counts]
        listing = ", ".join(
            f"{_label(claim.parameter, arm.value)}: {k}/{n}"
            for arm, (k, n) in zip(arms, counts, strict=True)
        )
        rows.append(
            _Test(
                f"{claim.id} (all converge)",
                map_name,
                endpoint,
                "runs",
                "exact binomial tests",
                min(k / n for k, n in counts),
                float(max(greater)),
                float(min(1.0, min(less) * len(less))),
                None,
                None,
                None,
                f"lowest fraction {min(k / n for k, n in counts):.2f}",
                f"every {claim.parameter} reaches the {endpoint} endpoint in more than "
                f"{fraction:.0%} of runs.",
                f"runs that reached it: {listing}",
            )
        )
    return rows


def check_trend(runs: pd.DataFrame, claim: TrendClaim, boot: dict[str, Any]) -> list[_Test]:
    """`claim` tested on each map of `runs` (the runs of its experiment), before correction."""
    rows: list[_Test] = []
    for map_name, group in runs.groupby("map", sort=True):
        arms = _arms(group, claim.parameter, claim.compare)
        if claim.metric != "time":
            rows += _value_rows(claim, str(map_name), arms)
        elif len(arms) >= 3 and claim.compare is None:
            rows += _page_rows(claim, str(map_name), arms)
        else:
            treatment, control = (arms[-1], arms[0]) if claim.compare is None else arms[:2]
            rows += _sign_rows(claim, str(map_name), treatment, control, boot)
        if claim.all_converge is not None:
            rows += _all_converge_rows(claim, str(map_name), arms)
    return rows


# --- needs-more claims -------------------------------------------------------------------------


def check_needs_more(
    runs: pd.DataFrame, claim: NeedsMoreClaim, boot: dict[str, Any]
) -> list[_Test]:
    """The cost-optimal value of `parameter` on each map, compared between the two maps.

    On each map and endpoint, the cost of a value is the restricted mean time to the endpoint
    (shallow trials included; in episodes and in steps) up to the earliest censoring time; the
    cost-optimal value is the cheapest. Each map's choice is bootstrapped over seeds (whole
    rows, keeping the pairing); with the two maps' bootstraps independent,
    P(harder's choice > easier's) is the support. p_supports = 1 − that probability and
    p_opposes = 1 − P(harder's choice < easier's): bootstrap p-values.
    """
    groups = set(runs[claim.by])
    if claim.easier not in groups or claim.harder not in groups:
        return []
    arms = {name: _arms(runs[runs[claim.by] == name], claim.parameter, None)
            for name in (claim.easier, claim.harder)}  # fmt: skip
    grids = {name: [arm.value for arm in found] for name, found in arms.items()}
    if grids[claim.easier] != grids[claim.harder]:
        raise ValueError(
            f"claim {claim.id}: both maps need one common {claim.parameter} grid; got "
            f"{grids[claim.easier]} and {grids[claim.harder]}"
        )
    grid = grids[claim.easier]
    rows = []
    for endpoint in ENDPOINTS:
        for count in COUNTS[1:]:
            cheapest = {}
            for name, found in arms.items():
                pairs = [survival_times(arm.runs, endpoint, count) for arm in found]
                times = np.column_stack([t for t, _ in pairs])
                censored = np.column_stack([c for _, c in pairs])
                horizon = float(times[censored].min(initial=times.max()))
                cheapest[name] = inference.cheapest_column(
                    times, censored, horizon, seed=boot["seed"], n_boot=boot["n_boot"]
                )
            easy, hard = cheapest[claim.easier].shares, cheapest[claim.harder].shares
            later = float(
                sum(easy[i] * hard[j] for i in range(len(grid)) for j in range(i + 1, len(grid)))
            )
            earlier = float(sum(easy[i] * hard[j] for i in range(len(grid)) for j in range(i)))
            best = {name: grid[c.best] for name, c in cheapest.items()}
            rows.append(
                _Test(
                    claim.id,
                    _needs_more_label(claim, runs),
                    endpoint,
                    count,
                    "cost-optimal value, bootstrap over seeds",
                    later,
                    1.0 - later,
                    1.0 - earlier,
                    None,
                    None,
                    None,
                    f"cost-optimal {claim.parameter}: {claim.easier} {best[claim.easier]:g}, "
                    f"{claim.harder} {best[claim.harder]:g}",
                    f"the cheapest {claim.parameter} on {claim.harder} (fewest {count} to the "
                    f"{endpoint} endpoint, restricted mean) is larger than on {claim.easier}.",
                    f"bootstrap share of each {claim.parameter} in "
                    f"[{', '.join(f'{v:g}' for v in grid)}]: {claim.easier} "
                    f"{_shares(easy)}, {claim.harder} {_shares(hard)}; P(larger) = {later:.3f}, "
                    f"P(smaller) = {earlier:.3f}",
                )
            )
    return rows


def _needs_more_label(claim: NeedsMoreClaim, runs: pd.DataFrame) -> str:
    """The row's `map`: "map_a vs map_b", or "map_b: paper vs wall-follow" within a map."""
    if claim.by == "map":
        return f"{claim.easier} vs {claim.harder}"
    maps = ", ".join(sorted(set(runs["map"])))
    return f"{maps}: {claim.by} {claim.easier} vs {claim.harder}"


def _shares(shares: np.ndarray) -> str:
    return "[" + ", ".join(f"{share:.2f}" for share in shares) + "]"


# --- the table ---------------------------------------------------------------------------------


def check(runs: pd.DataFrame, claim: ClaimSpec, boot: dict[str, Any]) -> list[_Test]:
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
        return check_trend(subset, claim, boot)
    return check_needs_more(subset, claim, boot)


def claims_table(
    runs: pd.DataFrame,
    claims: Iterable[ClaimSpec],
    *,
    n_boot: int = inference.N_BOOTSTRAP,
    seed: int = 0,
    alpha: float = ALPHA,
) -> pd.DataFrame:
    """Every claim decided on `runs`, one row per claim, map, endpoint and count (`ROW_COLUMNS`).

    The rows' one-sided p-values are Holm-corrected together within each experiment (the
    family is an experiment's claim rows, so a sweep's report and this table agree); a claim
    whose experiment is not in `runs` gets no row.
    """
    boot = {"n_boot": n_boot, "seed": seed}
    tested = [(claim.experiment, row) for claim in claims for row in check(runs, claim, boot)]
    columns = list(ROW_COLUMNS)
    if not tested:
        return pd.DataFrame(columns=columns)
    frame = pd.DataFrame([asdict(row) for _, row in tested])
    family = np.array([experiment for experiment, _ in tested])
    frame["experiment"] = family
    for name in dict.fromkeys(family):
        rows = family == name
        corrected = inference.verdicts(frame["p_supports"][rows], frame["p_opposes"][rows], alpha)
        frame.loc[rows, "p_supports_holm"] = corrected["p_supports_holm"].to_numpy()
        frame.loc[rows, "p_opposes_holm"] = corrected["p_opposes_holm"].to_numpy()
        frame.loc[rows, "verdict"] = corrected["verdict"].to_numpy()
    for column in ("wins", "losses", "undecidable"):
        frame[column] = frame[column].astype("Int64")
    return frame[columns]


SENSITIVITY_TOLERANCES = (1.0, 1.1, 1.2, 1.5)
"""Convergence tolerances (steps ≤ ⌈tolerance·L*⌉) of the sensitivity table."""


def claims_sensitivity(
    episodes: pd.DataFrame,
    claims: Sequence[ClaimSpec],
    *,
    tolerances: Sequence[float] = SENSITIVITY_TOLERANCES,
    n_boot: int = inference.N_BOOTSTRAP,
    seed: int = 0,
) -> pd.DataFrame:
    """The verdict of each claim row under each tolerance of both endpoints' window tests."""
    columns = {}
    key = ["experiment", "claim", "map", "endpoint", "count"]
    for tolerance in tolerances:
        runs = summaries.run_convergence(episodes, tolerance=tolerance)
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


def claims_markdown(rows: pd.DataFrame) -> str:
    """Decided claim rows as Markdown: a bullet per row, the verdict in bold."""
    lines = []
    for row in rows.itertuples():
        p = f"p = {row.p_supports:.3g} (Holm {row.p_supports_holm:.3g})"
        lines.append(
            f"- **{row.claim} on {row.map}, {row.endpoint}, {row.count}: {row.verdict}** — "
            f"{row.test}; {p}, opposite direction p = {row.p_opposes:.3g} (Holm "
            f"{row.p_opposes_holm:.3g}). {row.criterion} {row.evidence}; {row.effect}."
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
    those of `NeedsMoreClaim`.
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
    if kind == "needs-more":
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
