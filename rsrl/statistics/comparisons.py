"""Comparisons across many maps and fair cost accounting, on run tables and claim rows.

For a study beyond one map: how often a claim holds map by map (`verdict_shares`), the
probability that one configuration reaches an endpoint before another with a CI from a
bootstrap over maps (`improvement_probability`), the per-map effect (`per_map_differences`),
the costs of each configuration counted three ways (`fair_counts`), and a plain-words summary
of claim rows (`plain_summary`). Pure functions; nothing here reads files or runs anything.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping

import numpy as np
import pandas as pd

from rsrl.statistics import inference
from rsrl.statistics.claims import COUNTS, ENDPOINTS, survival_times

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
    """Per map with both configurations: (map, treatment's (times, censored), control's)."""
    for map_name, group in runs.groupby("map", sort=True):
        arms = [
            group[group[parameter] == value].sort_values("seed") for value in (treatment, control)
        ]
        if not any(arm.empty for arm in arms):
            first, second = (survival_times(arm, endpoint, count) for arm in arms)
            yield str(map_name), first, second


def _pair_outcomes(
    runs: pd.DataFrame, parameter: str, treatment: object, control: object, endpoint: str,
    count: str,
) -> pd.DataFrame:  # fmt: skip
    """Per map and seed, the pair's score for treatment: 1 first, 0 later, ½ tie, NaN
    undecidable."""
    parts = []
    for map_name, (t_a, c_a), (t_b, c_b) in _paired_times(
        runs, parameter, treatment, control, endpoint, count
    ):
        outcome = inference.paired_outcomes(t_a, c_a, t_b, c_b)
        score = np.select(
            [outcome == inference.WIN, outcome == inference.LOSS, outcome == inference.TIE],
            [1.0, 0.0, 0.5],
            np.nan,
        )
        parts.append(pd.DataFrame({"map": map_name, "score": score}))
    return pd.concat(parts, ignore_index=True)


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
    """P(treatment reaches `endpoint` before control) over decidable pairs, with a CI.

    Pairs are run i of both on one map; a win counts 1, a tie 1/2, a loss 0 and an undecidable
    pair is left out. The CI is a percentile bootstrap over maps (whole maps resampled, so the
    dependence between a map's seeds is kept). Returns estimate, ci_low, ci_high, maps, pairs
    and the share of undecidable pairs.
    """
    scores = _pair_outcomes(runs, parameter, treatment, control, endpoint, count)
    decided = scores.dropna()
    if decided.empty:
        nan = float("nan")
        return {"estimate": nan, "ci_low": nan, "ci_high": nan, "maps": 0, "pairs": 0,
                "undecidable": 1.0}  # fmt: skip
    per_map = decided.groupby("map")["score"].agg(["sum", "count"])
    sums, sizes = per_map["sum"].to_numpy(), per_map["count"].to_numpy()
    picks = inference.generator(seed).integers(0, len(per_map), size=(n_boot, len(per_map)))
    replicates = sums[picks].sum(axis=1) / sizes[picks].sum(axis=1)
    low, high = inference.percentile_interval(replicates, confidence)
    return {
        "estimate": float(sums.sum() / sizes.sum()),
        "ci_low": float(low),
        "ci_high": float(high),
        "maps": len(per_map),
        "pairs": int(sizes.sum()),
        "undecidable": float(scores["score"].isna().mean()),
    }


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

    Each map's restricted means run to the earliest censoring time of its two arms (or their
    last time when nothing is censored), so both are comparable. Columns: map, difference,
    horizon.
    """
    rows = []
    for map_name, (t_a, c_a), (t_b, c_b) in _paired_times(
        runs, parameter, treatment, control, endpoint, count
    ):
        ends = np.concatenate([t_a[c_a], t_b[c_b]])
        horizon = float(ends.min()) if len(ends) else float(max(t_a.max(), t_b.max()))
        difference = inference.restricted_mean(t_a, c_a, horizon) - inference.restricted_mean(
            t_b, c_b, horizon
        )
        rows.append({"map": map_name, "difference": difference, "horizon": horizon})
    return pd.DataFrame(rows)


def plain_summary(rows: pd.DataFrame, texts: Mapping[str, str]) -> list[str]:
    """One sentence per claim and map: its verdicts across endpoints and counts, in words.

    A claim with one verdict everywhere says so; otherwise each verdict lists where it holds.
    """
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
        sentences.append(f"**{claim}** ({text}) on {map_name}: " + "; ".join(parts) + ".")
    return sentences
