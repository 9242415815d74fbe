"""Claims about a sweep, declared as data and decided on a run table.

A claim names an experiment and says what its runs should show. Two kinds cover the paper's
claims and most a user would write:

- `TrendClaim`: along a swept parameter, a metric moves in a stated direction. It is decided per
  map by the paired difference between the two ends of the sweep (run i against run i; a CI
  entirely on the expected side of 0), optionally with an order requirement on the per-value
  estimates and a minimum converged fraction for every value. A categorical sweep (the method)
  names its two ends, `compare = [treatment, control]`.
- `NeedsMoreClaim`: one map needs more of a parameter than another, measured by where each map
  stops gaining from more of it (`saturation`).

Claims are written in a registry file as ``[[claim]]`` tables (see `claim_from_mapping`); the
paper's C2–C5 are in `rsrl/paper/paper.toml`. Nothing here reads files or runs experiments.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass, fields
from itertools import pairwise
from typing import Any, Literal

import numpy as np
import pandas as pd

from rsrl import analysis
from rsrl.analysis import CONFIDENCE, N_BOOTSTRAP, PairedDifference, paired_difference
from rsrl.config import PARAMETERS

REPRODUCED, NOT_REPRODUCED = "reproduced", "not reproduced"
METRICS: Mapping[str, str] = {
    "convergence_episode": "convergence episode",
    "steps_to_convergence": "environment steps to convergence",
    "mean_return": "return over all learning episodes (averaged over runs)",
    "final_return": "return over the last learning episodes (averaged over runs)",
}
"""The run-table metrics a trend claim can be about, and how the text names them."""
_EVIDENCE_NAMES = {"mean_return": "learning-phase return", "final_return": "final return"}
Direction = Literal["decreasing", "increasing"]
Order = Literal["none", "non-increasing", "strict"]
CLAIM_KINDS = ("trend", "needs-more")


class ClaimError(ValueError):
    """A claim declaration that cannot be used; the message names the field."""


@dataclass(frozen=True)
class Claim:
    """A claim checked on one map: its verdict, the test that decided it, the numbers."""

    claim: str
    map: str
    verdict: str
    criterion: str
    evidence: str


@dataclass(frozen=True)
class TrendClaim:
    """Along `parameter`, `metric` goes in `direction` (e.g. convergence gets earlier).

    `statistic` is the summary of the paired differences and of each value's runs (``median``
    counts censored runs as +inf, ``mean`` needs finite values). `order` asks the per-value
    estimates to follow the direction from value to value: ``non-increasing`` allows ties,
    ``strict`` does not (read in the direction's sense). `all_converge`, when set, asks every
    value to converge in at least that fraction of runs. `compare` names the two ends of a
    categorical sweep as (treatment, control); a numeric sweep compares largest − smallest.
    """

    id: str
    experiment: str
    parameter: str
    metric: str = "convergence_episode"
    statistic: analysis.Statistic = "median"
    direction: Direction = "decreasing"
    order: Order = "none"
    all_converge: float | None = None
    compare: tuple[str, str] | None = None
    also_steps: bool = False
    """Also report the paired difference in environment steps to convergence (no verdict)."""
    text: str = ""


@dataclass(frozen=True)
class NeedsMoreClaim:
    """Map `harder` needs more `parameter` than map `easier` (see `saturation`)."""

    id: str
    experiment: str
    parameter: str
    easier: str
    harder: str
    text: str = ""


ClaimSpec = TrendClaim | NeedsMoreClaim
Sweep = list[tuple[Any, str, pd.DataFrame]]
"""(value, config_id, runs) per configuration of one map's sweep, in sweep order."""


def _verdict(passed: bool) -> str:
    return REPRODUCED if passed else NOT_REPRODUCED


def sweep_of(runs: pd.DataFrame, parameter: str, values: Sequence[Any] | None = None) -> Sweep:
    """(value, config_id, runs) of each configuration of one map's sweep.

    Ordered by increasing `parameter` value, or in the order of `values` (those configurations
    only) for a categorical sweep.
    """
    groups = runs.groupby("config_id", sort=False)
    items = [(group[parameter].iloc[0], config_id, group) for config_id, group in groups]
    if values is None:
        sweep = sorted(items, key=lambda item: item[0])
    else:
        sweep = [item for value in values for item in items if item[0] == value]
    found = [value for value, _, _ in sweep]
    if len(set(found)) != len(found) or len(found) < 2:
        raise ValueError(
            f"a sweep needs at least two configurations with distinct {parameter}; got {found}"
        )
    return sweep


def _estimate(runs: pd.DataFrame, metric: str, statistic: str) -> float:
    """`statistic` of `metric` over runs; censored runs are +inf for convergence metrics."""
    if metric in ("convergence_episode", "steps_to_convergence"):
        values = np.where(runs["converged"], runs[metric].to_numpy(float), np.inf)
    else:
        values = runs[metric].to_numpy(float)
    return float(np.median(values) if statistic == "median" else np.mean(values))


def _value_text(parameter: str, value: Any) -> str:
    return PARAMETERS[parameter].label(value) if parameter == "method" else f"{value:g}"


def _ordered(estimates: list[float], claim: TrendClaim) -> bool:
    """Whether the per-value estimates follow the claim's direction (inf compares as a number)."""
    if claim.direction == "increasing":
        estimates = [-e for e in estimates]
    pairs = list(pairwise(estimates))
    if claim.order == "strict":
        return all(later < earlier for earlier, later in pairs)
    return all(later <= earlier for earlier, later in pairs)


def _criterion(claim: TrendClaim, confidence: float) -> str:
    p, what = claim.parameter, f"{claim.statistic} {METRICS[claim.metric]}"
    parts = []
    if claim.all_converge is not None:
        parts.append(f"every {p} converges in at least {claim.all_converge:.0%} of runs")
    if claim.order == "non-increasing":
        verb = "does not increase" if claim.direction == "decreasing" else "does not decrease"
        parts.append(f"the {what} {verb} with {p}")
    elif claim.order == "strict":
        verb = "decreases" if claim.direction == "decreasing" else "increases"
        parts.append(f"the {what} {verb} strictly with each larger {p}")
    if claim.compare is None:
        pair, named = f"largest − smallest {p}", ""
    else:
        treatment, control = (_value_text(p, v) for v in claim.compare)
        pair = (
            f"{treatment} − {control}, run i vs run i, a censored run counted as learning "
            "episodes + 1"
        )
        named = "" if parts else f" in {METRICS[claim.metric]}"
    side = "below" if claim.direction == "decreasing" else "above"
    parts.append(
        f"the {confidence:.0%} CI of the {claim.statistic} paired difference{named} ({pair}) "
        f"lies {side} 0"
    )
    text = parts[0] if len(parts) == 1 else ", ".join(parts[:-1]) + ", and " + parts[-1]
    return text[0].upper() + text[1:] + "."


def _listing(sweep: Sweep, numbers: list[float], fmt: str, parameter: str) -> str:
    pairs = zip(sweep, numbers, strict=True)
    return ", ".join(
        f"{_value_text(parameter, value)}: {number:{fmt}}" for (value, _, _), number in pairs
    )


def check_trend(
    runs: pd.DataFrame,
    claim: TrendClaim,
    *,
    n_boot: int = N_BOOTSTRAP,
    confidence: float = CONFIDENCE,
    seed: int = 0,
) -> list[Claim]:
    """`claim` decided on each map of `runs` (the runs of its experiment)."""
    boot = {"n_boot": n_boot, "confidence": confidence, "seed": seed}
    criterion = _criterion(claim, confidence)
    p = claim.parameter
    fmt = ".1f" if claim.statistic == "mean" else "g"
    name = f"{claim.statistic} {_EVIDENCE_NAMES.get(claim.metric, METRICS[claim.metric])}"
    results = []
    for map_name, group in runs.groupby("map", sort=True):
        sweep = sweep_of(group, p, claim.compare)
        if claim.compare is None:
            (low_value, control, _), (high_value, treatment, _) = sweep[0], sweep[-1]
            label = f"{p} {high_value:g} − {low_value:g}"
        else:
            (_, treatment, _), (_, control, _) = sweep
            label = "episodes" if claim.also_steps else f"{p} {' − '.join(claim.compare)}"
        difference = paired_difference(
            group, treatment, control, metric=claim.metric, statistic=claim.statistic, **boot
        )
        estimates = [_estimate(g, claim.metric, claim.statistic) for _, _, g in sweep]
        if claim.direction == "decreasing":
            passed = difference.ci_high < 0
        else:
            passed = difference.ci_low > 0
        passed = passed and (claim.order == "none" or _ordered(estimates, claim))
        evidence = []
        if claim.all_converge is not None:
            fractions = [float(g["converged"].mean()) for _, _, g in sweep]
            passed = passed and min(fractions) >= claim.all_converge
            evidence.append(f"converged fraction by {p}: {_listing(sweep, fractions, '.2f', p)}")
        if claim.compare is None:
            evidence.append(f"{name} by {p}: {_listing(sweep, estimates, fmt, p)}")
        else:
            evidence.append(
                f"{name}: "
                + ", ".join(
                    f"{_value_text(p, v)} {e:{fmt}}"
                    for (v, _, _), e in zip(sweep, estimates, strict=True)
                )
            )
        evidence.append(f"{label}: {_paired_text(difference, claim, sweep)}")
        if claim.also_steps:
            steps = paired_difference(
                group, treatment, control, metric="steps_to_convergence",
                statistic=claim.statistic, **boot,
            )  # fmt: skip
            evidence.append(f"environment steps incl. shallow trials: {steps}")
        results.append(
            Claim(claim.id, str(map_name), _verdict(passed), criterion, "; ".join(evidence))
        )
    return results


def _paired_text(difference: PairedDifference, claim: TrendClaim, sweep: Sweep) -> str:
    if claim.compare is None:
        return str(difference)
    treatment, control = (_value_text(claim.parameter, v) for v, _, _ in sweep)
    return (
        f"{difference} ({difference.treatment_censored} {treatment} and "
        f"{difference.control_censored} {control} runs censored)"
    )


def saturation(
    runs: pd.DataFrame, sweep: Sweep, *, n_boot: int, confidence: float, seed: int
) -> tuple[float, float]:
    """Bounds (low, high] on the value from which more of the parameter stops helping.

    The saturation point is the fewest swept value than which no larger swept value converges
    faster (CI of the median paired difference below 0). The map still gains at the swept value
    just below it (`low`, 0 if none); `high` is the point itself, or inf when it is the largest
    swept value (nothing larger was tried).
    """
    boot = {"n_boot": n_boot, "confidence": confidence, "seed": seed}
    values = [value for value, _, _ in sweep]
    for k, (_, base, _) in enumerate(sweep):
        if all(
            paired_difference(runs, other, base, **boot).ci_high >= 0
            for _, other, _ in sweep[k + 1 :]
        ):
            break
    low = float(values[k - 1]) if k > 0 else 0.0
    return low, float(values[k]) if k < len(values) - 1 else np.inf


def check_needs_more(
    runs: pd.DataFrame,
    claim: NeedsMoreClaim,
    *,
    n_boot: int = N_BOOTSTRAP,
    confidence: float = CONFIDENCE,
    seed: int = 0,
) -> list[Claim]:
    """`claim` decided when both of its maps are in `runs`; no row otherwise."""
    maps = set(runs["map"])
    if claim.easier not in maps or claim.harder not in maps:
        return []
    boot = {"n_boot": n_boot, "confidence": confidence, "seed": seed}
    bounds = {
        name: saturation(group, sweep_of(group, claim.parameter), **boot)
        for name, group in runs.groupby("map", sort=True)
        if name in (claim.easier, claim.harder)
    }
    (easy_low, easy_high), (hard_low, hard_high) = bounds[claim.easier], bounds[claim.harder]
    p = claim.parameter
    return [
        Claim(
            claim.id,
            f"{claim.easier} vs {claim.harder}",
            _verdict(hard_low >= easy_high),
            f"{claim.harder} needs more shallow trials when it still converges faster with more "
            f"{p} at a value at least as large as the fewest {p} from which {claim.easier} no "
            f"longer does (a larger swept {p} counts as faster when the {confidence:.0%} CI of "
            "the median paired difference lies below 0).",
            f"{claim.easier} stops gaining from more {p} at a value in ({easy_low:g}, "
            f"{easy_high:g}], {claim.harder} in ({hard_low:g}, {hard_high:g}]; reproduced when "
            f"{hard_low:g} ≥ {easy_high:g}.",
        )
    ]


def check(runs: pd.DataFrame, claim: ClaimSpec, **boot: Any) -> list[Claim]:
    """`claim` decided on the runs of its experiment in `runs` (no rows when it has none)."""
    subset = runs[runs["experiment"] == claim.experiment]
    if subset.empty:
        return []
    if isinstance(claim, TrendClaim):
        return check_trend(subset, claim, **boot)
    return check_needs_more(subset, claim, **boot)


def claims_table(
    runs: pd.DataFrame,
    claims: Iterable[ClaimSpec],
    *,
    n_boot: int = N_BOOTSTRAP,
    confidence: float = CONFIDENCE,
    seed: int = 0,
) -> pd.DataFrame:
    """Every claim decided on `runs`: columns claim, map, verdict, criterion, evidence.

    A claim whose experiment is not in `runs` gets no row (no data, no verdict). Trend claims
    come first per map, then the cross-map claims of the same id, in declaration order.
    """
    rows = []
    boot = {"n_boot": n_boot, "confidence": confidence, "seed": seed}
    for claim in claims:
        rows += [asdict(row) for row in check(runs, claim, **boot)]
    return pd.DataFrame(rows, columns=[field.name for field in fields(Claim)])


SENSITIVITY_TOLERANCES = (1.0, 1.1, 1.2, 1.5)
"""Convergence tolerances (steps ≤ ⌈tolerance·L*⌉) of the sensitivity table."""


def claims_sensitivity(
    episodes: pd.DataFrame,
    claims: Sequence[ClaimSpec],
    *,
    tolerances: Sequence[float] = SENSITIVITY_TOLERANCES,
    n_boot: int = N_BOOTSTRAP,
    seed: int = 0,
) -> pd.DataFrame:
    """The verdict of each claim and map under each convergence tolerance.

    It shows how much a verdict depends on how near-optimal a run must be to count as
    converged; the verdicts that count are those at the default tolerance.
    """
    columns = {}
    for tolerance in tolerances:
        runs = analysis.run_convergence(episodes, tolerance=tolerance)
        table = claims_table(runs, claims, n_boot=n_boot, seed=seed)
        columns[f"tolerance {tolerance:g}"] = table.set_index(["claim", "map"])["verdict"]
    return pd.DataFrame(columns).reset_index()


def claims_markdown(claims: Iterable[Claim]) -> str:
    """Claims as Markdown: verdict in bold, then the criterion and the evidence."""
    return "\n\n".join(
        f"**{c.claim} on {c.map}: {c.verdict}.** Criterion: {c.criterion} Evidence: {c.evidence}"
        for c in claims
    )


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
    choices = {
        "metric": tuple(METRICS),
        "statistic": ("median", "mean"),
        "direction": ("decreasing", "increasing"),
        "order": ("none", "non-increasing", "strict"),
    }
    for key, allowed_values in choices.items():
        if key in values and values[key] not in allowed_values:
            raise ClaimError(
                f"{where}: {key} = {values[key]!r} is unknown; allowed: {', '.join(allowed_values)}"
            )
    if values.get("statistic") == "mean" and values.get("metric", "convergence_episode") in (
        "convergence_episode", "steps_to_convergence",
    ):  # fmt: skip
        raise ClaimError(f"{where}: a mean of a censored metric is undefined; use median")
    fraction = values.get("all_converge")
    if fraction is not None and not (isinstance(fraction, int | float) and 0 < fraction <= 1):
        raise ClaimError(f"{where}: all_converge = {fraction!r}; allowed: 0 < all_converge <= 1")
    compare = values.get("compare")
    if compare is not None:
        if not (isinstance(compare, list) and len(compare) == 2):
            raise ClaimError(f"{where}: compare must be [treatment, control]")
        values["compare"] = tuple(compare)
    return TrendClaim(**values)
