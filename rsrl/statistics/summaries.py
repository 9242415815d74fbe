"""Convergence, intervals and paired comparisons: pure functions on tidy episode tables.

The input is an episode table (docs/semantics.md, "Results"): one row per configuration, run and
episode, with `config_id` and `shortest_path` (L*). `run_convergence` reduces it to a run table,
one row per (configuration, seed); summaries, paired comparisons and claims
(`rsrl.statistics.claims`) work on that. Learning episodes are numbered ``e = episode - ep_rule``
(1-based within the learning phase).

Intervals are percentile bootstraps over runs with a generator built from an explicit `seed`; each
call starts a fresh generator, so a configuration's interval does not depend on which other
configurations share its table. Nothing here reads files or runs experiments.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass
from itertools import pairwise
from typing import Literal, NamedTuple

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike

from rsrl.model.config import PARAMETERS as LEARNER_PARAMETERS
from rsrl.statistics import endpoints, inference

CONTRACT_PARAMETERS: tuple[str, ...] = (
    "alpha", "epsilon", "gamma", "ep_rule", "r_goal", "r_rule_step", "r_learn_step",
)  # fmt: skip
"""The learner parameters every episode table has (the data contract); the others
(`max_steps`, `rules`, ...) are carried along when present."""

REQUIRED_COLUMNS: tuple[str, ...] = (
    "experiment", "config_id", "map", "method", *CONTRACT_PARAMETERS, "seed", "episode", "phase",
    "steps", "return", "reached_goal", "shortest_path",
)  # fmt: skip
"""Columns an episode table must have for the analysis."""

FINAL_EPISODES = 50
"""The last learning episodes whose mean return is a run's final return."""

_CONFIG_ORDER = ("experiment", "map", "method", *CONTRACT_PARAMETERS, "config_id")
_OPTIONAL_COLUMNS = tuple(
    name for name in LEARNER_PARAMETERS if name not in CONTRACT_PARAMETERS and name != "method"
)
Statistic = Literal["mean", "median"]
PER_RUN_COLUMNS = ("final_route_length",)
"""Columns of an episode table that hold one value per run (repeated on its rows)."""


def optimal_return(
    shortest_path: ArrayLike, r_goal: ArrayLike, r_learn_step: ArrayLike
) -> np.ndarray | np.float64:
    """The best learning-phase return: L*−1 step rewards, then `r_goal` on the goal step.

    Works on scalars and arrays alike.
    """
    return r_goal + (np.asarray(shortest_path) - 1) * r_learn_step


def bootstrap_ci(
    values: ArrayLike,
    *,
    statistic: Statistic = "mean",
    n_boot: int = inference.N_BOOTSTRAP,
    confidence: float = inference.CONFIDENCE,
    seed: int = 0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(estimate, low, high) of `statistic` over axis 0 of `values`, by percentile bootstrap.

    `values` has shape (n_runs,) or (n_runs, n_points). Each replicate draws n_runs run indices
    with replacement once and reuses them for every point, so a curve's band resamples whole runs.
    The results have shape ``values.shape[1:]``. With ``statistic="median"`` values may be +inf
    (censored runs); percentiles are order statistics (`inference.percentile_interval`), so an
    infinite bound is reported as inf, never as NaN. The mean needs finite values.
    """
    values = np.asarray(values, dtype=float)
    n = values.shape[0]
    if n == 0:
        raise ValueError("bootstrap_ci needs at least one run")
    if statistic == "mean":
        counts = inference.resample_counts(seed, n, n_boot)
        replicates = (counts @ values.reshape(n, -1) / n).reshape(n_boot, *values.shape[1:])
        estimate = values.mean(axis=0)
    elif statistic == "median":
        if values.ndim == 1 and not np.isnan(values).any():
            replicates = resampled_medians(values, inference.resample_counts(seed, n, n_boot))
        else:
            replicates = np.median(values[inference.resampled_indices(seed, n, n_boot)], axis=1)
        estimate = np.median(values, axis=0)
    else:
        raise ValueError(f"statistic = {statistic!r} is unknown; allowed: mean, median")
    low, high = inference.percentile_interval(replicates, confidence)
    return estimate, low, high


def resampled_medians(values: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """The median of each resample of `values` (1-D, no NaN; inf allowed) whose draws are
    `counts` (`inference.resample_counts`): ``np.median(values[indices], axis=1)`` exactly.

    Instead of partitioning each resample, the values are sorted once and each resample's
    running count over them finds its middle order statistics (the ones np.median takes, then
    averages as it does). A median's bootstrap took about 5 ms, most of it in the partition.
    """
    n = len(values)
    order = np.argsort(values, kind="stable")
    ordered = values[order]
    running = np.cumsum(counts[:, order], axis=1)
    upper = ordered[np.argmax(running > n // 2, axis=1)]
    # np.median averages the middle values as a mean whose sum starts at +0.0, which turns a
    # -0.0 median into +0.0; the same arithmetic here gives the same bits.
    if n % 2:
        return 0.0 + upper
    lower = ordered[np.argmax(running > n // 2 - 1, axis=1)]
    return ((0.0 + lower) + upper) / 2


@dataclass(frozen=True)
class Learning:
    """An episode table sorted by run and episode, reduced to its learning-phase arrays
    (`learning`); what `run_convergence` and `learning_curves` compute from, so that several
    of them on one table sort it once."""

    runs: pd.DataFrame
    """One row per run (configuration columns and seed), in config order then seed."""
    run: np.ndarray
    """Run index (row of `runs`) of each learning episode."""
    episode: np.ndarray
    """Learning-episode index e (1-based, contiguous within each run)."""
    steps: np.ndarray
    returns: np.ndarray
    reached: np.ndarray
    first: np.ndarray
    """Offset of each run's first learning episode; ``first[r + 1] - first[r]`` is its count."""
    rule_steps: np.ndarray
    """Environment steps of each run's rule phase."""


def learning(episodes: pd.DataFrame | Learning) -> Learning:
    """Validate and sort `episodes` (configurations in `_CONFIG_ORDER`, then seed, episode);
    a `Learning` is returned as it is."""
    if isinstance(episodes, Learning):
        return episodes
    missing = [column for column in REQUIRED_COLUMNS if column not in episodes.columns]
    if missing:
        raise ValueError(f"the episode table lacks the columns: {', '.join(missing)}")
    codes, uniques = pd.factorize(episodes["config_id"])
    first_row = np.empty(len(uniques), dtype=np.int64)
    first_row[codes[::-1]] = np.arange(len(codes))[::-1]  # each configuration's first row
    meta = _configuration_columns(episodes)
    configs = episodes[meta].iloc[first_row].reset_index(drop=True)
    rank = np.argsort(configs.sort_values(list(_CONFIG_ORDER), kind="stable").index.to_numpy())
    config = rank[codes]
    seed = episodes["seed"].to_numpy(np.int64)
    episode = episodes["episode"].to_numpy(np.int64)
    # the runner writes a table in this order already: then the sort is the identity
    ordered = len(config) < 2 or _nondecreasing(config, seed, episode)
    order = np.arange(len(config)) if ordered else np.lexsort((episode, seed, config))
    config, seed = config[order], seed[order]
    new_run = np.concatenate(([True], (config[1:] != config[:-1]) | (seed[1:] != seed[:-1])))
    run = np.cumsum(new_run) - 1
    n_runs = int(run[-1]) + 1 if len(run) else 0
    runs = episodes[_run_columns(episodes)].iloc[order[new_run]].reset_index(drop=True)

    steps = episodes["steps"].to_numpy(np.int64)[order]
    learn = (episodes["phase"] == "learn").to_numpy()[order]
    rule_steps = np.bincount(run[~learn], weights=steps[~learn], minlength=n_runs).astype(np.int64)
    run = run[learn]
    learn_episode = (episode - episodes["ep_rule"].to_numpy(np.int64))[order][learn]
    counts = np.bincount(run, minlength=n_runs)
    first = np.concatenate(([0], np.cumsum(counts)))
    if np.any(learn_episode != np.arange(len(run)) - first[run] + 1):
        raise ValueError(
            "learning episodes (episode - ep_rule) must run 1, 2, ... without gaps or repeats "
            "in every (config_id, seed)"
        )
    return Learning(
        runs=runs,
        run=run,
        episode=learn_episode,
        steps=steps[learn],
        returns=episodes["return"].to_numpy(float)[order][learn],
        reached=episodes["reached_goal"].to_numpy(bool)[order][learn],
        first=first,
        rule_steps=rule_steps,
    )


def _configuration_columns(table: pd.DataFrame) -> list[str]:
    """The columns of `table` that name and describe a configuration, in a run table's order."""
    optional = [column for column in _OPTIONAL_COLUMNS if column in table]
    return ["experiment", "config_id", "map", "method", *CONTRACT_PARAMETERS, *optional,
            "shortest_path"]  # fmt: skip


def _run_columns(table: pd.DataFrame) -> list[str]:
    """The columns of a `Learning`'s `runs`: the configuration's, `seed`, the per-run ones."""
    per_run = [column for column in PER_RUN_COLUMNS if column in table]
    return [*_configuration_columns(table), "seed", *per_run]


class Outcomes(NamedTuple):
    """One configuration's episode outcomes as a runner holds them: arrays of shape (runs,
    episodes), runs in seed order and episodes in order, the first `ep_rule` of each the rule
    phase."""

    steps: np.ndarray
    returns: np.ndarray
    reached: np.ndarray
    ep_rule: int


def learning_of_runs(runs: pd.DataFrame, outcomes: Sequence[Outcomes]) -> Learning:
    """`learning` of the episode table of several configurations from what a runner holds:
    `runs`, a row per run with the episode table's columns (as read), configuration after
    configuration, and each configuration's `Outcomes` in the same order. No episode row is
    built or sorted; the configurations stay in the order given."""
    pieces = []
    start = 0
    for steps, returns, reached, ep_rule in outcomes:
        n_runs, n_episodes = steps.shape
        length = n_episodes - ep_rule
        pieces.append(
            (
                np.repeat(np.arange(start, start + n_runs, dtype=np.int64), length),
                np.tile(np.arange(1, length + 1, dtype=np.int64), n_runs),
                steps[:, ep_rule:].astype(np.int64).reshape(-1),
                returns[:, ep_rule:].astype(float).reshape(-1),
                reached[:, ep_rule:].astype(bool).reshape(-1),
                np.full(n_runs, length, dtype=np.int64),
                steps[:, :ep_rule].sum(axis=1, dtype=np.int64),
            )
        )
        start += n_runs
    if start != len(runs):
        raise ValueError(f"{len(runs)} runs given with the outcomes of {start}")
    run, episode, steps, returns, reached, lengths, rule_steps = (
        np.concatenate(column) for column in zip(*pieces, strict=True)
    )
    return Learning(
        runs=runs[_run_columns(runs)].reset_index(drop=True),
        run=run,
        episode=episode,
        steps=steps,
        returns=returns,
        reached=reached,
        first=np.concatenate(([0], np.cumsum(lengths))),
        rule_steps=rule_steps,
    )


def _nondecreasing(*keys: np.ndarray) -> bool:
    """Whether the rows are in lexicographic order of `keys` (first key first), ties kept."""
    after = np.zeros(len(keys[0]) - 1, dtype=bool)  # row i+1 already after row i
    for key in keys:
        step = np.diff(key)
        if np.any((step < 0) & ~after):
            return False
        after |= step > 0
    return True


def run_convergence(
    episodes: pd.DataFrame | Learning,
    *,
    window: int = endpoints.WINDOW,
    tolerance: float = endpoints.TOLERANCE,
    last: int = FINAL_EPISODES,
) -> pd.DataFrame:
    """The run table: one row per (config_id, seed) of an episode table, censored runs kept.

    A run converges at the first learning episode e such that episodes e … e+window−1 each reach
    the goal in at most ``step_bound(L*, tolerance)`` steps (docs/statistics.md); what happens
    after that window does not matter. Columns, besides the configuration and `seed`:

    - `converged` (bool); `convergence_episode` e (float, NaN when censored);
    - `steps_to_convergence`: environment steps paid before the run is converged, i.e. the whole
      rule phase plus learning episodes 1 … e−1 (NaN when censored);
    - `convergence_bound`: the earliest learning episode at which the run can converge (its
      convergence episode, or for a censored run `rsrl.statistics.endpoints.near_optimal_bound`)
      and `steps_to_convergence_bound`, what the run paid before that episode;
    - `settled` (bool), `settling_episode` (the second endpoint: the same window test against
      the run's own final plateau, `rsrl.statistics.endpoints.settling_episode`, with `last` as its
      tail), `steps_to_settling`, `settling_bound` and `steps_to_settling_bound`, as for
      convergence;
    - `rule_steps`, `total_steps` (rule phase plus all learning episodes), `learn_episodes`;
    - `mean_return` over all learning episodes and `final_return` over the last `last` (all of
      them when the run has fewer);
    - when the table has `final_route_length`, `route_excess`: the final greedy route's steps
      beyond L* (+inf when it does not reach the goal).
    """
    if window < 1:
        raise ValueError(f"window = {window} must be at least 1")
    data = learning(episodes)
    n_runs = len(data.runs)
    learn_episodes = np.diff(data.first)
    prefix = np.concatenate(([0], np.cumsum(data.steps)))
    near, settle = _bounds(data, learn_episodes, window, tolerance, last)
    columns = {}
    for name, bound, (episode, steps, reached) in (
        ("convergence", near, ("convergence_episode", "steps_to_convergence", "converged")),
        ("settling", settle, ("settling_episode", "steps_to_settling", "settled")),
    ):
        met = bound <= learn_episodes - window + 1
        # steps before learning episode `bound`: the rule phase, then episodes 1 … bound − 1
        cost = (
            data.rule_steps
            + prefix[data.first[:-1] + bound.astype(np.int64) - 1]
            - prefix[data.first[:-1]]
        )
        columns[reached] = met
        columns[episode] = np.where(met, bound, np.nan)
        columns[steps] = np.where(met, cost, np.nan)
        columns[f"{name}_bound"] = bound
        columns[f"steps_to_{name}_bound"] = cost.astype(float)
    tail = data.episode > learn_episodes[data.run] - last
    with np.errstate(invalid="ignore"):
        mean_return = np.bincount(data.run, data.returns, n_runs) / learn_episodes
        final_return = np.bincount(data.run[tail], data.returns[tail], n_runs) / np.minimum(
            learn_episodes, last
        )
    extra = {}
    if "final_route_length" in data.runs:
        extra["route_excess"] = endpoints.route_excess(
            data.runs["final_route_length"].to_numpy(np.int64),
            data.runs["shortest_path"].to_numpy(np.int64),
        )
    order = ("converged", "convergence_episode", "steps_to_convergence", "convergence_bound",
             "steps_to_convergence_bound", "settled", "settling_episode", "steps_to_settling",
             "settling_bound", "steps_to_settling_bound")  # fmt: skip
    return data.runs.assign(
        **{name: columns[name] for name in order},
        rule_steps=data.rule_steps,
        total_steps=data.rule_steps + prefix[data.first[1:]] - prefix[data.first[:-1]],
        learn_episodes=learn_episodes,
        mean_return=mean_return,
        final_return=final_return,
        **extra,
    )


def _bounds(
    data: Learning, lengths: np.ndarray, window: int, tolerance: float, tail: int
) -> tuple[np.ndarray, np.ndarray]:
    """Every run's near-optimal and settling bounds (`rsrl.statistics.endpoints`), computed on
    blocks of runs of equal length; a run without learning episodes has both at episode 1."""
    near, settle = np.ones(len(lengths)), np.ones(len(lengths))
    shortest = data.runs["shortest_path"].to_numpy()
    for length in np.unique(lengths[lengths > 0]):
        runs = np.flatnonzero(lengths == length)
        rows = data.first[runs][:, None] + np.arange(length)
        steps, reached = data.steps[rows], data.reached[rows]
        near[runs] = endpoints.near_optimal_bound(
            steps, reached, shortest[runs], window=window, tolerance=tolerance
        )
        settle[runs] = endpoints.settling_bound(
            steps, reached, window=window, tail=tail, tolerance=tolerance
        )
    return near, settle


def learning_curves(
    episodes: pd.DataFrame | Learning,
    *,
    n_boot: int = inference.N_BOOTSTRAP,
    confidence: float = inference.CONFIDENCE,
    seed: int = 0,
) -> pd.DataFrame:
    """Mean return per learning episode per configuration, with a bootstrap CI over runs.

    One row per (config_id, learn_episode) with the configuration columns, `runs`,
    `mean_return`, `ci_low`, `ci_high`, and `mean_cumulative_steps`: the mean over runs of the
    environment steps taken by the end of that learning episode, rule phase included. Plotting
    `mean_return` against `mean_cumulative_steps` shows sample efficiency in environment steps,
    so the shallow trials' cost is visible. Every run of a configuration must have the
    same number of learning episodes.
    """
    data = learning(episodes)
    prefix = np.concatenate(([0], np.cumsum(data.steps)))
    cumulative = data.rule_steps[data.run] + prefix[1:] - prefix[data.first[data.run]]
    config_ids = data.runs["config_id"].to_numpy()
    bounds = np.flatnonzero(np.concatenate(([True], config_ids[1:] != config_ids[:-1], [True])))
    blocks = []
    for first_run, end_run in pairwise(bounds):
        lengths = np.diff(data.first[first_run : end_run + 1])
        if np.any(lengths != lengths[0]):
            raise ValueError(f"runs of {config_ids[first_run]!r} differ in learning episodes")
        n_runs, length = end_run - first_run, int(lengths[0])
        rows = slice(data.first[first_run], data.first[end_run])
        mean, low, high = bootstrap_ci(
            data.returns[rows].reshape(n_runs, length),
            n_boot=n_boot,
            confidence=confidence,
            seed=seed,
        )
        blocks.append(
            pd.DataFrame(
                {
                    "config": first_run,
                    "learn_episode": np.arange(1, length + 1),
                    "runs": n_runs,
                    "mean_return": mean,
                    "ci_low": low,
                    "ci_high": high,
                    "mean_cumulative_steps": cumulative[rows].reshape(n_runs, length).mean(0),
                }
            )
        )
    curves = pd.concat(blocks, ignore_index=True)
    configs = data.runs.drop(columns="seed").iloc[curves.pop("config")].reset_index(drop=True)
    return pd.concat([configs, curves], axis=1)


def config_columns(runs: pd.DataFrame) -> list[str]:
    """The configuration columns of a run table: those before `seed`."""
    return list(runs.columns[: runs.columns.get_loc("seed")])


def _with_infinity(runs: pd.DataFrame, metric: str) -> np.ndarray:
    """`metric` of each run with censored runs (not converged, or not settled) as +inf."""
    reached = runs["settled" if "settling" in metric else "converged"]
    return np.where(reached, runs[metric].to_numpy(float), np.inf)


def config_summary(
    runs: pd.DataFrame,
    *,
    n_boot: int = inference.N_BOOTSTRAP,
    confidence: float = inference.CONFIDENCE,
    seed: int = 0,
) -> pd.DataFrame:
    """One row per configuration of a run table (from `run_convergence`), in its order.

    Censored runs count as converging at +inf, so `median_convergence_episode` is finite only
    while more than half the runs converged and is inf otherwise; `ci_low`/`ci_high` (its
    bootstrap CI) may likewise be inf. Also `runs`, `converged_fraction`,
    `median_steps_to_convergence` (same convention), `mean_rule_steps`, `mean_return` (all
    learning episodes), `final_return` (the last ones) and the map's `optimal_return`; the
    settling endpoint's `settled_fraction`, `median_settling_episode` with its CI
    (`settling_ci_low`, `settling_ci_high`) and `median_steps_to_settling`; and, when the run
    table has it, the final greedy route's `median_route_excess` and `optimal_route_fraction`
    (runs whose final route is a shortest path).
    """
    if runs.empty:
        return pd.DataFrame()
    boot = {"statistic": "median", "n_boot": n_boot, "confidence": confidence, "seed": seed}
    groups = _groups(runs["config_id"])
    if not groups:
        return pd.DataFrame()
    firsts = np.array([rows[0] for rows in groups])
    configs = runs[config_columns(runs)].iloc[firsts].reset_index(drop=True)
    converging = [_with_infinity(runs, m) for m in ("convergence_episode", "steps_to_convergence")]
    converged = runs["converged"].to_numpy()
    learn_episodes = runs["learn_episodes"].to_numpy()
    means = {name: runs[column].to_numpy() for name, column in _MEANS.items()}
    columns: dict[str, list[float]] = {}

    def add(name: str, value: float) -> None:
        columns.setdefault(name, []).append(value)

    for rows in groups:
        median, low, high = bootstrap_ci(converging[0][rows], **boot)
        add("runs", len(rows))
        add("learn_episodes", int(learn_episodes[rows].max()))
        add("converged_fraction", _series_mean(converged[rows]))
        add("median_convergence_episode", median)
        add("ci_low", low)
        add("ci_high", high)
        add("median_steps_to_convergence", np.median(converging[1][rows]))
        for name, values in means.items():
            add(name, _series_mean(values[rows]))
    if "settling_episode" in runs:
        settling = [_with_infinity(runs, m) for m in ("settling_episode", "steps_to_settling")]
        settled = runs["settled"].to_numpy()
        for rows in groups:
            median, low, high = bootstrap_ci(settling[0][rows], **boot)
            add("settled_fraction", _series_mean(settled[rows]))
            add("median_settling_episode", median)
            add("settling_ci_low", low)
            add("settling_ci_high", high)
            add("median_steps_to_settling", np.median(settling[1][rows]))
    if "route_excess" in runs:
        excess = runs["route_excess"].to_numpy(float)
        for rows in groups:
            add("median_route_excess", float(np.median(excess[rows])))
            add("optimal_route_fraction", float(_series_mean(excess[rows] == 0)))
    stats = pd.DataFrame(columns)
    head = (configs[c].to_numpy() for c in ("shortest_path", "r_goal", "r_learn_step"))
    stats.insert(stats.columns.get_loc("mean_total_steps"), "optimal_return", optimal_return(*head))
    return pd.concat([configs, stats], axis=1)


_MEANS = {
    "mean_rule_steps": "rule_steps",
    "mean_return": "mean_return",
    "final_return": "final_return",
    "mean_total_steps": "total_steps",
}
"""`config_summary`'s means over runs: its column, of the run table's column."""


def _groups(config_ids: pd.Series) -> list[np.ndarray]:
    """The row positions of each configuration, in the order configurations first appear and,
    within one, in the table's order (as ``groupby(sort=False)`` gives them; rows without an
    id are left out, as there)."""
    codes, _ = pd.factorize(config_ids, sort=False)
    order = np.argsort(codes, kind="stable")
    bounds = np.searchsorted(codes[order], np.arange(codes.max(initial=-1) + 2))
    return [order[a:b] for a, b in pairwise(bounds)]


def _series_mean(values: np.ndarray) -> float:
    """What pandas' ``Series.mean`` gives for `values`: NaN left out (as zeros in the sum), the
    sum over the count of the others (NaN when there are none), in the values' own precision
    when they are floats, else in float64; without a DataFrame per configuration."""
    floats = values.dtype.kind == "f"
    missing = np.isnan(values) if floats else np.zeros(len(values), bool)
    counted = len(values) - int(missing.sum())
    if counted == 0:
        return np.nan
    precision = values.dtype if floats else np.dtype(np.float64)
    total = np.where(missing, 0, values).sum(dtype=precision)
    return total / precision.type(counted)


def swept_parameters(configs: pd.DataFrame) -> list[str]:
    """The columns that vary across `configs` (rows of one experiment and map).

    The varying learner parameters, in declaration order. When the method varies, it comes
    first, and another parameter counts only if it varies among the configurations of one
    method: a Q-learning baseline differs in `ep_rule` by definition, while a method × learner
    sweep gives ``["method", "learner"]``.
    """
    present = [name for name in LEARNER_PARAMETERS if name in configs and name != "method"]
    if configs["method"].nunique() > 1:
        within = configs.groupby("method", sort=False)[present].nunique().max()
        return ["method", *(name for name in present if within[name] > 1)]
    return [name for name in present if configs[name].nunique() > 1]


def convergence_table(summary: pd.DataFrame) -> pd.DataFrame:
    """The paper-ready convergence table of a `config_summary`, one row per configuration.

    Columns: experiment, config_id, map, method, parameter (the swept one, see
    `swept_parameters`; names joined by ", " when several vary), value (that parameter's value;
    joined text when several), runs, converged_fraction, median_convergence_episode, ci_low,
    ci_high, final_return, then the settling endpoint's, the final route's and the mean
    environment steps per run (`SECOND_ENDPOINT_COLUMNS`) where present.
    """
    parts = []
    for _, group in summary.groupby(["experiment", "map"], sort=False):
        names = swept_parameters(group)
        if len(names) == 1:
            value = group[names[0]]
        else:
            value = group[names].astype(str).agg(", ".join, axis=1) if names else None
        parts.append(group.assign(parameter=", ".join(names), value=value))
    table = pd.concat(parts) if parts else summary.assign(parameter=None, value=None)
    columns = ["experiment", "config_id", "map", "method", "parameter", "value", "runs"]
    columns += ["converged_fraction", "median_convergence_episode", "ci_low", "ci_high"]
    columns += ["final_return"]
    columns += [c for c in SECOND_ENDPOINT_COLUMNS if c in table]
    return table[columns].reset_index(drop=True)


SECOND_ENDPOINT_COLUMNS = (
    "settled_fraction", "median_settling_episode", "settling_ci_low", "settling_ci_high",
    "median_route_excess", "optimal_route_fraction", "mean_total_steps",
)  # fmt: skip
"""What `convergence_table` adds after the near-optimal columns, when the summary has it."""


@dataclass(frozen=True)
class PairedDifference:
    """`statistic` of treatment − control over the seeds both configurations ran (run i − run i).

    A censored run enters as the least value it could take: for an endpoint's episode its
    bound (`convergence_bound`, `settling_bound`: the earliest learning episode at which a
    longer run could still meet it), for its steps the cost of that episode. The `*_censored`
    counts say how many paired runs that concerns.
    """

    treatment: str
    control: str
    metric: str
    statistic: str
    pairs: int
    treatment_censored: int
    control_censored: int
    estimate: float
    ci_low: float
    ci_high: float

    def __str__(self) -> str:
        return (
            f"{self.statistic} paired difference {self.estimate:g} "
            f"[CI {self.ci_low:g}, {self.ci_high:g}] over {self.pairs} seeds"
        )


def _least_values(runs: pd.DataFrame, metric: str) -> tuple[pd.Series, pd.Series]:
    """(`metric` per seed with censored runs at their least value, censored per seed)."""
    for spec in endpoints.ENDPOINTS.values():
        if metric in (spec.episode, spec.steps):
            least = spec.bound if metric == spec.episode else spec.steps_bound
            censored = ~runs[spec.reached].to_numpy(bool)
            values = np.where(censored, runs[least], runs[metric])
            break
    else:
        censored = np.zeros(len(runs), dtype=bool)
        values = runs[metric].to_numpy(float)
    seeds = runs["seed"].to_numpy()
    return pd.Series(values, index=seeds, dtype=float), pd.Series(censored, index=seeds)


def paired_difference(
    runs: pd.DataFrame,
    treatment: str,
    control: str,
    *,
    metric: str = "convergence_episode",
    statistic: Statistic = "median",
    n_boot: int = inference.N_BOOTSTRAP,
    confidence: float = inference.CONFIDENCE,
    seed: int = 0,
) -> PairedDifference:
    """Paired difference of `metric` between two configurations (by `config_id`) of a run table."""
    arms = {name: runs[runs["config_id"] == name] for name in (treatment, control)}
    for name, arm in arms.items():
        if arm.empty:
            raise ValueError(f"the run table has no runs of configuration {name!r}")
    (a, a_censored), (b, b_censored) = (_least_values(arms[name], metric) for name in arms)
    seeds = a.index.intersection(b.index).sort_values()
    if seeds.empty:
        raise ValueError(f"{treatment!r} and {control!r} share no seeds")
    estimate, low, high = bootstrap_ci(
        a[seeds].to_numpy() - b[seeds].to_numpy(),
        statistic=statistic,
        n_boot=n_boot,
        confidence=confidence,
        seed=seed,
    )
    censored = {treatment: int(a_censored[seeds].sum()), control: int(b_censored[seeds].sum())}
    return PairedDifference(
        treatment=treatment,
        control=control,
        metric=metric,
        statistic=statistic,
        pairs=len(seeds),
        treatment_censored=censored[treatment],
        control_censored=censored[control],
        estimate=float(estimate),
        ci_low=float(low),
        ci_high=float(high),
    )


def method_comparison(
    runs: pd.DataFrame,
    *,
    treatment: str = "rsrl",
    control: str = "qlearning",
    metrics: tuple[str, ...] = ("convergence_episode", "steps_to_convergence"),
    statistic: Statistic = "median",
    n_boot: int = inference.N_BOOTSTRAP,
    confidence: float = inference.CONFIDENCE,
    seed: int = 0,
) -> pd.DataFrame:
    """Paired differences treatment − control method within each experiment and map.

    Every `treatment` configuration is paired with every `control` one of the same experiment
    and map, on each of `metrics`; one row per pair and metric, with experiment, map and the
    `PairedDifference` fields.
    """
    rows = []
    for (experiment, map_name), group in runs.groupby(["experiment", "map"], sort=False):
        ids = {
            m: group.loc[group["method"] == m, "config_id"].unique() for m in (treatment, control)
        }
        for a in ids[treatment]:
            for b in ids[control]:
                for metric in metrics:
                    difference = paired_difference(
                        group,
                        a,
                        b,
                        metric=metric,
                        statistic=statistic,
                        n_boot=n_boot,
                        confidence=confidence,
                        seed=seed,
                    )
                    rows.append({"experiment": experiment, "map": map_name, **asdict(difference)})
    return pd.DataFrame(rows)
