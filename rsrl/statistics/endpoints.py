"""Per-run convergence endpoints from per-episode outcomes (docs/statistics.md).

Every function takes the learning-phase outcomes of one run, arrays of shape (episodes,), or a
block of runs, shape (runs, episodes); learning episodes are numbered 1, 2, ... from the first
column. One run gives a scalar, a block an array of shape (runs,). An endpoint is a learning
episode (float) or NaN when the run is censored (it never meets the criterion);
`survival_data` and `steps_survival_data` turn endpoints into the (time, censored) pairs, in
episodes or in environment steps, that `rsrl.statistics.inference` compares.

- *near-optimal*: the first episode that opens `window` consecutive episodes each reaching the
  goal in at most ``ceil(tolerance * L*)`` steps (the project's convergence criterion);
- *settling*: the same window test against the run's own final plateau P (`final_plateau`)
  instead of L*: when the run stops changing, whether or not it found a shortest route;
- *route excess*: how many steps the final greedy route is longer than L*.
"""

from __future__ import annotations

import numpy as np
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
    cannot add a step; this is `rsrl.statistics.summaries.convergence_threshold`'s rule.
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
    steps, reached, single = _block(steps, reached)
    _check_window(window, tolerance)
    bound = _per_run(step_bound(shortest_path, tolerance), len(steps), "shortest_path")
    if not np.all(bound >= 1):
        raise ValueError(f"shortest_path must be at least 1; got {shortest_path}")
    return _unblock(_first_window(reached & (steps <= bound[:, None]), window), single)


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
    pairs, counts = np.unique(
        np.column_stack((run, recent_steps[recent_reached])), axis=0, return_counts=True
    )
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
    steps, reached, single = _block(steps, reached)
    _check_window(window, tolerance)
    plateau = np.asarray(final_plateau(steps, reached, tail=tail), dtype=float).reshape(-1)
    with np.errstate(invalid="ignore"):  # NaN plateau: no episode passes
        passing = reached & (steps <= step_bound(plateau, tolerance)[:, None])
    return _unblock(_first_window(passing, window), single)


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
    steps: ArrayLike, endpoint: ArrayLike, horizon: int, rule_steps: ArrayLike = 0
) -> tuple[np.ndarray, np.ndarray]:
    """(environment steps, censored) per run: what a run paid before its endpoint episode.

    The cost of episode e is ``rule_steps`` (the shallow trials) plus the steps of learning
    episodes 1 … e−1. A censored run (NaN endpoint) carries the cost of `horizon`: its endpoint,
    if any, comes after the horizon, so it costs more than that. `steps` has shape
    (runs, episodes), `endpoint` (runs,), `rule_steps` a scalar or one value per run.
    """
    steps = np.atleast_2d(np.asarray(steps))
    times, censored = survival_data(endpoint, horizon)
    if len(times) != len(steps) or horizon > steps.shape[1]:
        raise ValueError(
            f"steps {steps.shape} must have one row per endpoint ({len(times)}) and at least "
            f"horizon = {horizon} episodes"
        )
    paid = np.concatenate((np.zeros((len(steps), 1)), np.cumsum(steps, axis=1)), axis=1)
    before = paid[np.arange(len(steps)), times.astype(np.int64) - 1]
    return np.asarray(rule_steps, dtype=float) + before, censored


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


def _first_window(passing: np.ndarray, window: int) -> np.ndarray:
    """Per row of `passing` (runs × episodes), the 1-based start of the first run of `window`
    True values, NaN when there is none."""
    hits = np.concatenate((np.zeros((len(passing), 1), int), np.cumsum(passing, axis=1)), axis=1)
    full = hits[:, window:] - hits[:, :-window] == window
    if full.shape[1] == 0:  # fewer episodes than a window
        return np.full(len(passing), np.nan)
    return np.where(full.any(axis=1), np.argmax(full, axis=1) + 1.0, np.nan)
