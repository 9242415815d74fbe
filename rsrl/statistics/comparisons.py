"""Comparisons across many maps and fair cost accounting, on run tables and claim rows.

For a study beyond one map: how often a claim holds map by map (`verdict_shares`), the
probability that one configuration reaches an endpoint before another with a CI from a
bootstrap over maps, then runs (`improvement_probability`, and per family of maps
`family_improvements`), the per-map effect
(`per_map_differences`), where each configuration's final route ends (`route_quality`), the
costs of each configuration counted three ways (`fair_counts`), and plain words for claim rows
(`plain_summary`, `family_summary`). Pure functions; nothing here reads files or runs anything.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping, Sequence

import numpy as np
import pandas as pd

from rsrl.model.config import PARAMETERS
from rsrl.statistics import inference
from rsrl.statistics.endpoints import COUNTS, ENDPOINTS, survival_times

VERDICTS = (inference.REPRODUCED, inference.CONTRADICTED, inference.INCONCLUSIVE)


def fair_counts(runs: pd.DataFrame) -> pd.DataFrame:
    """Per configuration, the median cost to each endpoint in each count, side by side.

    A censored run counts as +inf, so a median is inf when half or more of the runs never
    reached the endpoint. Also the mean environment steps of a whole run, shallow trials
    included. Columns: map, method, rules, ep_rule, runs, then one per endpoint and count.
    """
    rows = []
    for _, group in runs.groupby("config_id", sort=False):
        row = {
            "map": group["map"].iloc[0],
            "method": group["method"].iloc[0],
            "rules": group["rules"].iloc[0] if "rules" in group else "paper",
            "ep_rule": int(group["ep_rule"].iloc[0]),
            "runs": len(group),
        }
        for endpoint in ENDPOINTS:
            for count in COUNTS:
                times, censored = survival_times(group, endpoint, count)
                row[f"{endpoint}, {count}"] = float(np.median(np.where(censored, np.inf, times)))
        row["steps per run"] = float(group["total_steps"].mean())
        rows.append(row)
    return pd.DataFrame(rows)


def verdict_shares(
    rows: pd.DataFrame, group_of: Callable[[str], str], texts: Mapping[str, str] | None = None
) -> pd.DataFrame:
    """How many maps of each group gave each verdict, per claim, endpoint and count.

    `rows` are claim rows (`rsrl.statistics.claims.claims_table`) with one map per row; `group_of`
    maps a map's name to its group (its family). Columns: claim, group, endpoint, count, maps, and
    the share of maps for each verdict.
    """
    frame = rows.assign(group=rows["map"].map(group_of))
    keys = ["claim", "group", "endpoint", "count"]
    counts = frame.groupby(keys)["verdict"].value_counts().unstack(fill_value=0)
    counts = counts.reindex(columns=list(VERDICTS), fill_value=0)
    total = counts.sum(axis=1)
    shares = counts.div(total, axis=0).add_prefix("share ")
    table = pd.concat([total.rename("maps"), shares], axis=1).reset_index()
    if texts:
        table.insert(1, "text", table["claim"].map(texts))
    return table


def _paired_times(
    runs: pd.DataFrame, parameter: str, treatment: object, control: object, endpoint: str,
    count: str,
) -> Iterator[tuple[str, tuple[np.ndarray, ...], tuple[np.ndarray, ...]]]:  # fmt: skip
    """Per map with both configurations, in map order: (map, treatment's (times, censored),
    control's), each arm's runs by seed.

    Run i of one is paired with run i of the other; a map whose two configurations ran
    different seeds is refused, as the claims refuse it. An arm of several configurations on
    one map (another parameter differs) pairs its runs of one seed in the table's order of
    configurations. The times are computed once for the whole table (each is a function of
    its run alone) and split by map and arm.
    """
    times, censored = survival_times(runs, endpoint, count)
    maps = runs["map"].to_numpy(dtype=str)
    seeds = runs["seed"].to_numpy(np.int64)
    arms = []
    for value in (treatment, control):
        rows = np.flatnonzero((runs[parameter] == value).to_numpy())
        rows = rows[np.lexsort((seeds[rows], maps[rows]))]  # by map, then seed
        names, starts = np.unique(maps[rows], return_index=True)
        pieces = np.split(rows, starts[1:]) if len(rows) else []
        arms.append(dict(zip(names, pieces, strict=True)))
    for map_name in sorted(arms[0].keys() & arms[1].keys()):
        first, second = (arm[map_name] for arm in arms)
        if len(first) != len(second) or np.any(seeds[first] != seeds[second]):
            raise ValueError(
                f"map {map_name}: {parameter} = {treatment} and {control} ran different seeds "
                f"({len(first)} and {len(second)} runs, not the same ones); pairs need "
                "run i of both"
            )
        yield str(map_name), (times[first], censored[first]), (times[second], censored[second])


def improvement_probability(
    runs: pd.DataFrame,
    parameter: str,
    treatment: object,
    control: object,
    *,
    endpoint: str = "near-optimal",
    count: str = COUNTS[0],
    n_boot: int = inference.N_BOOTSTRAP,
    seed: int = 0,
    confidence: float = inference.CONFIDENCE,
) -> dict[str, float]:
    """P(treatment reaches `endpoint` before control), with a CI, over every pair of every map.

    Pairs are run i of both on one map; a win counts 1, a loss 0, and a tie or an undecidable
    pair ½ (`inference.pair_scores`: which pairs the data cannot order depends on the outcome
    when horizons differ, so none is left out). The CI is a two-stage percentile bootstrap:
    maps with replacement, then pairs within each drawn map (`inference.hierarchical_mean`).
    Returns estimate, ci_low, ci_high, maps, pairs and the share of undecidable pairs.
    """
    outcomes = [
        inference.paired_outcomes(*first, *second)
        for _, first, second in _paired_times(runs, parameter, treatment, control, endpoint, count)
    ]
    scores = [inference.pair_scores(outcome) for outcome in outcomes]
    if not scores:
        nan = float("nan")
        return {"estimate": nan, "ci_low": nan, "ci_high": nan, "maps": 0, "pairs": 0,
                "undecidable": nan}  # fmt: skip
    estimate, low, high = inference.hierarchical_mean(
        scores, seed=seed, n_boot=n_boot, confidence=confidence
    )
    pairs = int(sum(len(s) for s in scores))
    return {
        "estimate": estimate,
        "ci_low": low,
        "ci_high": high,
        "maps": len(scores),
        "pairs": pairs,
        "undecidable": float(sum(np.sum(o == inference.UNDECIDABLE) for o in outcomes) / pairs),
    }


def family_improvements(
    runs: pd.DataFrame,
    compared: Sequence[tuple[str, object, object]],
    families: Mapping[str, str],
    *,
    counts: Sequence[str] = COUNTS[1:],
    n_boot: int = inference.N_BOOTSTRAP,
    seed: int = 0,
) -> pd.DataFrame:
    """`improvement_probability` of each comparison (parameter, treatment, control) within each
    family of maps, under each endpoint and count: a row each.

    `families` maps a map to its family; families come in the order they first appear there,
    and one with no map in `runs` has a row of NaN (0 maps). Columns: comparison ("treatment
    vs control"), family, endpoint, count, then those of `improvement_probability`.
    """
    family = runs["map"].map(families)
    rows = []
    for parameter, treatment, control in compared:
        for name in dict.fromkeys(families.values()):
            chosen = runs[family == name]
            for endpoint in ENDPOINTS:
                for count in counts:
                    found = improvement_probability(
                        chosen, parameter, treatment, control, endpoint=endpoint, count=count,
                        n_boot=n_boot, seed=seed,
                    )  # fmt: skip
                    rows.append({"comparison": f"{treatment} vs {control}", "family": name,
                                 "endpoint": endpoint, "count": count, **found})  # fmt: skip
    return pd.DataFrame(rows)


def per_map_differences(
    runs: pd.DataFrame,
    parameter: str,
    treatment: object,
    control: object,
    *,
    endpoint: str = "near-optimal",
    count: str = COUNTS[0],
) -> pd.DataFrame:
    """Per map, the restricted mean time of treatment − control to `endpoint` in `count`.

    Each map's restricted means run to the common horizon of its two arms
    (`inference.common_horizon`), so both are comparable; a map where no run of either arm
    reaches the endpoint before it has no estimate (NaN). Columns: map, difference, horizon.
    """
    rows = [
        row for *row, _ in _map_differences(runs, parameter, treatment, control, endpoint, count)
    ]
    return pd.DataFrame(rows, columns=["map", "difference", "horizon"])


def _map_differences(
    runs: pd.DataFrame, parameter: str, treatment: object, control: object, endpoint: str,
    count: str,
) -> Iterator[tuple[str, float, float, tuple[np.ndarray, ...]]]:  # fmt: skip
    """`per_map_differences`' rows with the times they come from: (map, difference, horizon,
    (t_a, c_a, t_b, c_b)), the two arms run i against run i."""
    for map_name, (t_a, c_a), (t_b, c_b) in _paired_times(
        runs, parameter, treatment, control, endpoint, count
    ):
        horizon = inference.common_horizon([t_a, t_b], [c_a, c_b])
        difference = float("nan")
        if inference.any_event_before([t_a, t_b], [c_a, c_b], horizon):
            difference = inference.restricted_mean(t_a, c_a, horizon) - inference.restricted_mean(
                t_b, c_b, horizon
            )
        yield map_name, difference, horizon, (t_a, c_a, t_b, c_b)


def route_quality(runs: pd.DataFrame, parameter: str, values: Sequence[object]) -> pd.DataFrame:
    """Where each configuration's runs end: the share of runs whose final greedy route is a
    shortest path, over all maps, and on how many maps that share is under one half.

    Columns: value, runs, maps, optimal_route_fraction, maps_under_half. Needs the run table's
    `route_excess`.
    """
    rows = []
    for value in values:
        chosen = runs[runs[parameter] == value]
        per_map = (chosen["route_excess"] == 0).groupby(chosen["map"]).mean()
        rows.append(
            {
                "value": value,
                "runs": len(chosen),
                "maps": len(per_map),
                "optimal_route_fraction": float((chosen["route_excess"] == 0).mean()),
                "maps_under_half": int((per_map < 0.5).sum()),
            }
        )
    return pd.DataFrame(rows)


def route_sentence(quality: pd.DataFrame, parameter: str) -> str:
    """`route_quality` of two configurations in words: "RSRL ends on a shortest route in 45 %
    of runs against 79 % for Q-learning (under half its runs on 21 of 40 maps)"."""
    first, second = (quality.iloc[k] for k in (0, 1))
    names = [PARAMETERS[parameter].label(row["value"]) for row in (first, second)]
    where = (
        f" (under half its runs on {first['maps_under_half']} of {first['maps']} maps)"
        if first["maps"] > 1
        else ""
    )
    return (
        f"{names[0]} ends on a shortest route in {first['optimal_route_fraction']:.0%} of runs "
        f"against {second['optimal_route_fraction']:.0%} for {names[1]}{where}"
    )


def plain_summary(
    rows: pd.DataFrame,
    texts: Mapping[str, str],
    routes: Mapping[tuple[str, str], str] | None = None,
) -> list[str]:
    """One sentence per claim and map: its verdicts across endpoints and counts, in words.

    A claim with one verdict everywhere says so; otherwise each verdict lists where it holds,
    and when the two endpoints disagree the sentence adds where the runs' routes end
    (`routes`: (claim, map) -> a `route_sentence`), which is usually why.
    """
    routes = routes or {}
    sentences = []
    for (claim, map_name), group in rows.groupby(["claim", "map"], sort=False):
        verdicts = group["verdict"].unique()
        text = texts.get(claim, claim)
        if len(verdicts) == 1:
            where = "under every endpoint and count tested"
            sentences.append(f"**{claim}** ({text}) on {map_name}: **{verdicts[0]}** {where}.")
            continue
        parts = []
        for verdict in VERDICTS:
            chosen = group[group["verdict"] == verdict]
            if not chosen.empty:
                places = "; ".join(f"{r.endpoint}, {r.count}" for r in chosen.itertuples())
                parts.append(f"**{verdict}** ({places})")
        sentence = f"**{claim}** ({text}) on {map_name}: " + "; ".join(parts)
        by_endpoint = group.groupby("endpoint")["verdict"].agg(frozenset)
        if by_endpoint.nunique() > 1 and (claim, map_name) in routes:
            sentence += f"; {routes[claim, map_name]}"
        sentences.append(sentence + ".")
    return sentences


def family_summary(
    rows: pd.DataFrame,
    group_of: Callable[[str], str],
    texts: Mapping[str, str],
    routes: Mapping[tuple[str, str], str] | None = None,
    count: str = COUNTS[0],
) -> list[str]:
    """One sentence per claim and family, in `count`: the family's verdict under each endpoint
    with its effect, how the family's maps split by verdict under each, and, when the
    endpoints disagree, where the routes end (`routes`: (claim, family) -> text).

    `rows` are claim rows of a family experiment (`rsrl.statistics.claims.claims_table` with
    `families`): the family rows (map = the family) and the descriptive per-map rows.
    """
    routes = routes or {}
    chosen = rows[rows["count"] == count]
    per_map = chosen[chosen["map"].map(lambda name: group_of(name) is not None)]
    decided = chosen[~chosen.index.isin(per_map.index)]
    sentences = []
    for (claim, family), group in decided.groupby(["claim", "map"], sort=False):
        parts, verdicts = [], set()
        for row in group.itertuples():
            maps = per_map[
                (per_map["claim"] == claim)
                & (per_map["endpoint"] == row.endpoint)
                & (per_map["map"].map(group_of) == family)
            ]["verdict"].value_counts()
            split = " / ".join(f"{int(maps.get(v, 0))} {v}" for v in VERDICTS)
            parts.append(f"{row.endpoint}: **{row.verdict}** ({row.effect}; maps: {split})")
            verdicts.add(row.verdict)
        sentence = f"**{claim}** ({texts.get(claim, claim)}) on {family}, {count}: " + "; ".join(
            parts
        )
        if len(verdicts) > 1 and (claim, family) in routes:
            sentence += f"; {routes[claim, family]}"
        sentences.append(sentence + ".")
    return sentences


def paired_effects(
    runs: pd.DataFrame,
    parameter: str,
    treatment: object,
    control: object,
    *,
    by: str,
    group_of: Callable[[str], str] | None = None,
    counts: Sequence[str] = COUNTS[:2],
    n_boot: int = inference.N_BOOTSTRAP,
    seed: int = 0,
) -> pd.DataFrame:
    """Per value of `by`, map group, endpoint and count: treatment − control with a 95 % CI.

    The effect is the restricted-mean difference of `per_map_differences` (negative:
    the treatment reaches the endpoint sooner). A group of one map (`group_of` maps a map to
    its group; default: each map its own) gets the paired bootstrap over runs
    (`inference.paired_rmst_difference`); a group of several maps, the mean over its maps with a
    percentile bootstrap over maps. A map on which no run of either arm reaches the endpoint
    before the horizon has no estimable difference and is left out (NaN when no map is left).
    Values of `by` come in their declared order. Columns: `by`, group, maps (those estimable),
    endpoint, count, estimate, ci_low, ci_high.
    """
    group_of = group_of or str
    declared = PARAMETERS[by].choices if by in PARAMETERS else ()
    present = list(dict.fromkeys(runs[by]))
    values = [v for v in declared if v in present] + [v for v in present if v not in declared]
    rows = []
    for value in values:
        chosen = runs[runs[by] == value]
        for group, members in chosen.groupby(chosen["map"].map(group_of), sort=False):
            for endpoint in ENDPOINTS:
                for count in counts:
                    paired = list(
                        _map_differences(members, parameter, treatment, control, endpoint, count)
                    )
                    differences = pd.DataFrame(
                        [row for *row, _ in paired], columns=["map", "difference", "horizon"]
                    )
                    arms = [times for *_, times in paired]
                    kept = [
                        _estimable(times, horizon)
                        for times, horizon in zip(arms, differences["horizon"], strict=True)
                    ]
                    found = _effect(
                        differences[kept], [a for a, k in zip(arms, kept, strict=True) if k],
                        n_boot, seed,
                    )  # fmt: skip
                    rows.append(
                        {by: value, "group": group, "maps": sum(kept), "endpoint": endpoint,
                         "count": count, "estimate": found[0], "ci_low": found[1],
                         "ci_high": found[2]}
                    )  # fmt: skip
    return pd.DataFrame(rows)


def _estimable(times: tuple[np.ndarray, ...], horizon: float) -> bool:
    """Whether some run of either arm reaches the endpoint before `horizon`."""
    t_a, c_a, t_b, c_b = times
    return bool(np.any(~c_a & (t_a < horizon)) or np.any(~c_b & (t_b < horizon)))


def _effect(
    differences: pd.DataFrame, arms: list[tuple[np.ndarray, ...]], n_boot: int, seed: int
) -> tuple[float, float, float]:
    """(estimate, ci_low, ci_high): over runs on one map, over maps on several."""
    if len(differences) == 0:
        return (float("nan"),) * 3
    if len(differences) == 1:
        horizon = float(differences["horizon"].iloc[0])
        found = inference.paired_rmst_difference(*arms[0], horizon, seed=seed, n_boot=n_boot)
        return found.estimate, found.ci_low, found.ci_high
    values = differences["difference"].to_numpy(float)
    picks = inference.resampled_indices(seed, len(values), n_boot)
    low, high = inference.percentile_interval(values[picks].mean(axis=1))
    return float(values.mean()), float(low), float(high)
