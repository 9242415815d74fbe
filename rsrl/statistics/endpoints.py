"""Per-run convergence endpoints from per-episode outcomes (docs/statistics.md).

Every function takes the learning-phase outcomes of one run, arrays of shape (episodes,), or a
block of runs, shape (runs, episodes); learning episodes are numbered 1, 2, ... from the first
column. One run gives a scalar, a block an array of shape (runs,). An endpoint is a learning
episode (float) or NaN when the run is censored (it never meets the criterion);
`survival_data` and `steps_survival_data` turn endpoints into the (time, censored) pairs, in
episodes or in environment steps, that `rsrl.statistics.inference` compares; `survival_times`
does the same on a run table, in each of the three `COUNTS`.

- *near-optimal*: the first episode that opens `window` consecutive episodes each reaching the
  goal in at most ``ceil(tolerance * L*)`` steps (the project's convergence criterion);
- *settling*: the same window test against the run's own final plateau P (`final_plateau`)
  instead of L*: when the run stops changing, whether or not it found a shortest route;
- *route excess*: how many steps the final greedy route is longer than L*.

For a censored run, `near_optimal_bound` and `settling_bound` give the earliest learning
episode at which its endpoint could still lie had it gone on: what a censored time may claim.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike

WINDOW = 10
"""Consecutive learning episodes a window test needs."""
TOLERANCE = 1.1
"""An episode passes when it reaches the goal within ``ceil(TOLERANCE * reference)`` steps."""
TAIL = 50
"""The last learning episodes whose most frequent step count is a run's final plateau."""
NO_ROUTE = -1
"""The route length recorded when the greedy route never reaches the goal."""


def step_bound(reference: ArrayLike, tolerance: float = TOLERANCE) -> np.ndarray:
    """``ceil(tolerance * reference)``, the most steps a passing episode may take.

    The product is rounded to 9 decimals first, so float error (1.1 * 30 = 33.000000000000004)
    cannot add a step.
    """
    return np.ceil(np.round(np.multiply(tolerance, reference), 9))


def near_optimal_episode(
    steps: ArrayLike,
    reached: ArrayLike,
    shortest_path: ArrayLike,
    *,
    window: int = WINDOW,
    tolerance: float = TOLERANCE,
) -> np.ndarray | float:
    """First learning episode e whose episodes e … e+window−1 each reach the goal in at most
    ``ceil(tolerance · L*)`` steps; NaN (censored) when there is none.

    `steps` and `reached` have shape (episodes,) or (runs, episodes); `shortest_path` (L*) is a
    scalar or one value per run. Returns a float, or an array of shape (runs,).
    """
    bound = near_optimal_bound(steps, reached, shortest_path, window=window, tolerance=tolerance)
    return _met(bound, np.shape(steps)[-1], window)


def near_optimal_bound(
    steps: ArrayLike,
    reached: ArrayLike,
    shortest_path: ArrayLike,
    *,
    window: int = WINDOW,
    tolerance: float = TOLERANCE,
) -> np.ndarray | float:
    """The earliest learning episode at which the near-optimal endpoint can lie.

    For a run that meets the window test, its endpoint (`near_optimal_episode`). For a
    censored run every window that fits in its E episodes has failed, so a longer run could
    only complete one that starts in the final stretch of passing episodes: the bound is
    E + 1 − (length of that stretch), E + 1 when the last episode fails. Shapes as there.
    """
    steps, reached, single = _block(steps, reached)
    _check_window(window, tolerance)
    bound = _per_run(step_bound(shortest_path, tolerance), len(steps), "shortest_path")
    if not np.all(bound >= 1):
        raise ValueError(f"shortest_path must be at least 1; got {shortest_path}")
    return _unblock(_earliest_window(reached & (steps <= bound[:, None]), window), single)


def final_plateau(steps: ArrayLike, reached: ArrayLike, *, tail: int = TAIL) -> np.ndarray | float:
    """P: the most frequent step count among the run's last `tail` learning episodes that
    reached the goal (all of them when the run is shorter); ties go to the smallest count.

    NaN when none of those episodes reached the goal. Shapes as in `near_optimal_episode`.
    """
    steps, reached, single = _block(steps, reached)
    if tail < 1:
        raise ValueError(f"tail = {tail} must be at least 1")
    recent_steps, recent_reached = steps[:, -tail:], reached[:, -tail:]
    run = np.broadcast_to(np.arange(len(steps))[:, None], recent_steps.shape)[recent_reached]
    counted = recent_steps[recent_reached].astype(np.int64)
    # (run, steps) pairs as one key, ordered as the pairs are (steps are counts, >= 0): a
    # one-dimensional unique, many times faster than one over rows
    span = int(counted.max()) + 1 if len(counted) else 1
    keys, counts = np.unique(run * span + counted, return_counts=True)
    pairs = np.column_stack((keys // span, keys % span))
    # within each run: highest count first, then the smallest step count
    order = np.lexsort((pairs[:, 1], -counts, pairs[:, 0]))
    first = order[np.diff(pairs[order, 0], prepend=-1) != 0]
    plateau = np.full(len(steps), np.nan)
    plateau[pairs[first, 0]] = pairs[first, 1]
    return _unblock(plateau, single)


def settling_episode(
    steps: ArrayLike,
    reached: ArrayLike,
    *,
    window: int = WINDOW,
    tail: int = TAIL,
    tolerance: float = TOLERANCE,
) -> np.ndarray | float:
    """First learning episode e whose episodes e … e+window−1 each reach the goal in at most
    ``ceil(tolerance · P)`` steps, P the run's `final_plateau`; NaN (censored) when there is no
    such window or the last `tail` episodes never reached the goal.

    The window test of `near_optimal_episode` with the run's own plateau in place of L*: the
    first window already near the route the run ends on (what follows is not checked, as
    there). Shapes as there.
    """
    bound = settling_bound(steps, reached, window=window, tail=tail, tolerance=tolerance)
    return _met(bound, np.shape(steps)[-1], window)


def settling_bound(
    steps: ArrayLike,
    reached: ArrayLike,
    *,
    window: int = WINDOW,
    tail: int = TAIL,
    tolerance: float = TOLERANCE,
) -> np.ndarray | float:
    """The earliest learning episode at which the settling endpoint can lie, with the plateau
    P held at the one observed (`near_optimal_bound`'s rule; E + 1 when there is no plateau).

    A longer run would have another tail and perhaps another plateau, so for this endpoint the
    bound is descriptive, like the endpoint itself. Shapes as there.
    """
    steps, reached, single = _block(steps, reached)
    _check_window(window, tolerance)
    plateau = np.asarray(final_plateau(steps, reached, tail=tail), dtype=float).reshape(-1)
    with np.errstate(invalid="ignore"):  # NaN plateau: no episode passes
        passing = reached & (steps <= step_bound(plateau, tolerance)[:, None])
    return _unblock(_earliest_window(passing, window), single)


def route_excess(route_length: ArrayLike, shortest_path: ArrayLike) -> np.ndarray | float:
    """Steps by which the final greedy route exceeds L*: ``route_length − L*``.

    `route_length` is a scalar or one value per run; `NO_ROUTE` (−1) means the greedy route
    never reaches the goal, and its excess is +inf. Any other value must be at least L*.
    """
    length = np.asarray(route_length)
    if not np.issubdtype(length.dtype, np.integer):
        raise ValueError(f"route_length must be integers; got dtype {length.dtype}")
    shortest = np.broadcast_to(np.asarray(shortest_path), length.shape)
    missing = length == NO_ROUTE
    too_short = ~missing & (length < shortest)
    if np.any(too_short):
        where = np.flatnonzero(np.atleast_1d(too_short))[0]
        raise ValueError(
            f"route_length[{where}] = {np.atleast_1d(length)[where]} is shorter than the shortest "
            f"path {np.atleast_1d(shortest)[where]}; allowed: ≥ L*, or {NO_ROUTE} for no route"
        )
    excess = np.where(missing, np.inf, length - shortest.astype(float))
    return float(excess) if excess.ndim == 0 else excess


def window_horizon(episodes: int, window: int = WINDOW) -> int:
    """The last learning episode at which a window test can still pass: ``episodes − window + 1``.

    A run censored by a window test over `episodes` learning episodes has its endpoint later
    than this, or never.
    """
    horizon = episodes - window + 1
    if horizon < 1:
        raise ValueError(f"episodes = {episodes} must be at least the window ({window})")
    return horizon


def survival_data(endpoint: ArrayLike, horizon: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """(times, censored) for `rsrl.statistics.inference`: endpoints with each censored (NaN) run at
    `horizon`.

    `horizon` (scalar or per run) is `window_horizon`: a censored run is known to have its
    event after it, or never. To count the shallow trials too, add ``ep_rule`` to both.
    """
    endpoint = np.atleast_1d(np.asarray(endpoint, dtype=float))
    horizon = np.broadcast_to(np.asarray(horizon, dtype=float), endpoint.shape)
    censored = np.isnan(endpoint)
    if np.any(endpoint[~censored] > horizon[~censored]):
        raise ValueError("an endpoint lies after its horizon; the horizon is the latest possible")
    return np.where(censored, horizon, endpoint), censored


def steps_survival_data(
    steps: ArrayLike, bound: ArrayLike, censored: ArrayLike, rule_steps: ArrayLike = 0
) -> tuple[np.ndarray, np.ndarray]:
    """(environment steps, censored) per run: what a run paid before its endpoint episode.

    The cost of episode e is ``rule_steps`` (the shallow trials) plus the steps of learning
    episodes 1 … e−1. `bound` is each run's `near_optimal_bound` (or `settling_bound`): the
    endpoint of a run that met it, the earliest episode it could still lie at for a
    `censored` one. A censored run's cost is therefore at least the cost of its bound; steps
    are whole numbers, so it is censored one step below that, and its cost, like every
    censored time here, lies after its censoring time. `steps` has shape (runs, episodes),
    `bound` and `censored` (runs,), `rule_steps` a scalar or one value per run.
    """
    steps = np.atleast_2d(np.asarray(steps))
    bound = np.atleast_1d(np.asarray(bound, dtype=float))
    censored = np.atleast_1d(np.asarray(censored, dtype=bool))
    if bound.shape != censored.shape or len(bound) != len(steps):
        raise ValueError(
            f"steps {steps.shape} must have one row per bound ({len(bound)}) and censored flag "
            f"({len(censored)})"
        )
    if np.any((bound < 1) | (bound > steps.shape[1] + 1) | (bound != np.round(bound))):
        raise ValueError(
            f"bound must be whole learning episodes 1 … {steps.shape[1] + 1}; got {bound}"
        )
    paid = np.concatenate((np.zeros((len(steps), 1)), np.cumsum(steps, axis=1)), axis=1)
    before = (
        np.asarray(rule_steps, dtype=float) + paid[np.arange(len(steps)), bound.astype(int) - 1]
    )
    return np.where(censored, before - 1, before), censored


@dataclass(frozen=True)
class Endpoint:
    """Where a run table (`rsrl.statistics.summaries.run_convergence`) keeps one endpoint."""

    episode: str
    """The learning episode of the endpoint (NaN when censored)."""
    steps: str
    """Environment steps paid before it, shallow trials included (NaN when censored)."""
    reached: str
    """Whether the run met it."""
    bound: str
    """The earliest learning episode it can lie at (`near_optimal_bound`)."""
    steps_bound: str
    """The cost of that episode."""
    descriptive: bool
    """True when the endpoint is not a time-to-event in the strict sense (settling: its
    plateau depends on the run's last episodes), so its tests describe rather than decide."""


ENDPOINTS: Mapping[str, Endpoint] = {
    "near-optimal": Endpoint(
        "convergence_episode", "steps_to_convergence", "converged", "convergence_bound",
        "steps_to_convergence_bound", descriptive=False,
    ),
    "settling": Endpoint(
        "settling_episode", "steps_to_settling", "settled", "settling_bound",
        "steps_to_settling_bound", descriptive=True,
    ),
}  # fmt: skip
"""Endpoint name -> its columns in a run table."""
COUNTS = ("learning episodes", "episodes incl. shallow trials", "steps incl. shallow trials")
"""What a time is counted in: the paper's, and the two fair accountings."""


def survival_times(
    runs: pd.DataFrame, endpoint: str, count: str, *, window: int = WINDOW
) -> tuple[np.ndarray, np.ndarray]:
    """(times, censored) of each run of a run table for `endpoint` in `count`.

    Learning episodes: the endpoint episode, a censored run at the last episode a window can
    start (`window_horizon`, common to runs of one length). With shallow trials: the same plus
    ``ep_rule``. Steps: the steps paid before the endpoint, shallow trials included; a
    censored run one step below the least cost it could still have had (`steps_survival_data`).
    """
    if endpoint not in ENDPOINTS or count not in COUNTS:
        raise ValueError(
            f"endpoint = {endpoint!r}, count = {count!r}; allowed: {', '.join(ENDPOINTS)}; "
            f"{', '.join(COUNTS)}"
        )
    spec = ENDPOINTS[endpoint]
    episode = runs[spec.episode].to_numpy(float)
    if count == COUNTS[2]:
        censored = np.isnan(episode)
        least = runs[spec.steps_bound].to_numpy(float)
        return np.where(censored, least - 1, runs[spec.steps].to_numpy(float)), censored
    horizon = runs["learn_episodes"].to_numpy(float) - window + 1
    times, censored = survival_data(episode, horizon)
    shift = runs["ep_rule"].to_numpy(float) if count == COUNTS[1] else 0.0
    return times + shift, censored


def _block(steps: ArrayLike, reached: ArrayLike) -> tuple[np.ndarray, np.ndarray, bool]:
    """(steps, reached) as (runs, episodes) arrays, and whether the input was one run."""
    steps, reached = np.asarray(steps), np.asarray(reached)
    if steps.ndim not in (1, 2) or steps.shape != reached.shape:
        raise ValueError(
            "steps and reached must have the same shape, (episodes,) or (runs, episodes); "
            f"got {steps.shape} and {reached.shape}"
        )
    if not np.issubdtype(steps.dtype, np.integer) or reached.dtype != bool:
        raise ValueError(
            f"steps must be integers and reached booleans; got {steps.dtype} and {reached.dtype}"
        )
    return np.atleast_2d(steps), np.atleast_2d(reached), steps.ndim == 1


def _unblock(values: np.ndarray, single: bool) -> np.ndarray | float:
    return float(values[0]) if single else values


def _check_window(window: int, tolerance: float) -> None:
    if window < 1:
        raise ValueError(f"window = {window} must be at least 1")
    if not tolerance >= 1:
        raise ValueError(f"tolerance = {tolerance} must be at least 1")


def _per_run(values: np.ndarray, n_runs: int, name: str) -> np.ndarray:
    """`values` (a scalar or one per run) as an array of shape (n_runs,)."""
    values = np.asarray(values)
    if values.ndim > 1 or (values.ndim == 1 and len(values) != n_runs):
        raise ValueError(f"{name} must be a scalar or one value per run ({n_runs}); got {values}")
    return np.broadcast_to(values, (n_runs,))


def _earliest_window(passing: np.ndarray, window: int) -> np.ndarray:
    """Per row of `passing` (runs × episodes), the 1-based start of the first run of `window`
    True values; without one, E + 1 − (the row's final stretch of True values), the first start
    a longer row could still complete."""
    episodes = passing.shape[1]
    hits = np.concatenate((np.zeros((len(passing), 1), int), np.cumsum(passing, axis=1)), axis=1)
    full = hits[:, window:] - hits[:, :-window] == window
    stretch = np.cumprod(passing[:, ::-1], axis=1).sum(axis=1)
    later = episodes + 1.0 - stretch
    if full.shape[1] == 0:  # fewer episodes than a window
        return later
    return np.where(full.any(axis=1), np.argmax(full, axis=1) + 1.0, later)


def _met(bound: np.ndarray | float, episodes: int, window: int) -> np.ndarray | float:
    """The endpoint from its bound: the bound when a window fits there, else NaN."""
    met = np.where(np.asarray(bound) <= episodes - window + 1, bound, np.nan)
    return float(met) if met.ndim == 0 else met
