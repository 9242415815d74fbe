"""Kaplan–Meier curves of many bootstrap resamples at once, compiled.

A claim on censored endpoints compares restricted mean times, each with a percentile interval
of 2,000 resamples: the curve of every resample of every arm. `inference._risk_table` and
`inference._survival_curve` compute them as whole arrays (the plain definition, kept for one
curve and as the reference of the tests); this loop computes the same numbers, bit for bit,
in a ninth of the time, a resample at a time without the large intermediate arrays: its counts
are whole numbers (exact in any order) and its products run in `numpy.cumprod`'s order.
"""

from __future__ import annotations

import numba
import numpy as np

from rsrl.model.compiled import CACHE


@numba.njit(cache=CACHE, nogil=True)
def resampled_survival(
    slot: np.ndarray, event: np.ndarray, samples: np.ndarray, width: int
) -> np.ndarray:
    """The product-limit survival after each of `width` distinct times, per resample.

    Run r ends at distinct time `slot[r]`, observed when `event[r]` is 1.0 (censored at 0.0);
    row b of `samples` lists the runs of resample b (repeats allowed). The result has shape
    (resamples, width); where no run is at risk, the curve carries its last value. A run index
    outside `slot`, or a slot outside `width`, raises IndexError (numba checks no bounds).
    """
    n_samples, n_runs = samples.shape
    survival = np.empty((n_samples, width))
    at_risk = np.empty(width)
    events = np.empty(width)
    for b in range(n_samples):
        at_risk[:] = 0.0
        events[:] = 0.0
        for i in range(n_runs):
            run = samples[b, i]
            if not (0 <= run < len(slot) and 0 <= slot[run] < width):
                raise IndexError("run indices must lie in [0, runs) and slots in [0, width)")
            at_risk[slot[run]] += 1.0
            events[slot[run]] += event[run]
        remaining = 0.0
        for j in range(width - 1, -1, -1):  # at risk at time j: the runs ending at j or later
            remaining += at_risk[j]
            at_risk[j] = remaining
        level = 1.0
        for j in range(width):
            hazard = events[j] / at_risk[j] if at_risk[j] > 0 else 0.0
            level *= 1 - hazard
            survival[b, j] = level
    return survival
