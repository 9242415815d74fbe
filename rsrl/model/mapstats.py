"""A map's L* and the statistics of walks driven by the rules alone.

Walk `w` draws from run `w`'s stream (`rsrl.model.learner.run_generator(root_seed, w)`), so it is
exactly the first shallow-trial episode of run `w` (when that reaches the goal within the cap).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
import pandas as pd

from rsrl.model.engine import rule_walk_lengths
from rsrl.model.grid import Grid
from rsrl.model.learner import run_generator
from rsrl.model.rules import PAPER_RULES, Rule

CAP_FACTOR = 100
"""Walks stop after CAP_FACTOR·L* steps (the longest horizon the map requirements use)."""


@dataclass(frozen=True)
class WalkStatistics:
    """Rule-only walk lengths of one map, summarised in units of steps and of L*."""

    map: str
    shortest_path: int
    walks: int
    within_10: float
    within_100: float
    median: float
    mean: float
    p95: float

    def describe(self) -> str:
        l_star = self.shortest_path
        return (
            f"L* {l_star}; rules alone over {self.walks} walks: {self.within_10:.1%} within "
            f"10·L*, {self.within_100:.1%} within 100·L*, median {self.median:g} steps "
            f"({self.median / l_star:.2f}·L*), mean {self.mean:.1f}, 95th percentile {self.p95:g}"
        )


def walk_lengths(
    grid: Grid, n_walks: int = 1000, root_seed: int = 0, rules: Rule = PAPER_RULES
) -> np.ndarray:
    """Steps of `n_walks` rule-only walks; `CAP_FACTOR·L* + 1` for one that did not arrive."""
    cap = CAP_FACTOR * grid.shortest_path
    return np.concatenate(
        [
            rule_walk_lengths(grid, run_generator(root_seed, w), 1, max_steps=cap, rules=rules)
            for w in range(n_walks)
        ]
    )


def walk_statistics(
    grid: Grid, n_walks: int = 1000, root_seed: int = 0, rules: Rule = PAPER_RULES
) -> WalkStatistics:
    """The map statistics of docs/semantics.md. Unfinished walks count as longer than the cap."""
    lengths = walk_lengths(grid, n_walks, root_seed, rules)
    l_star = grid.shortest_path
    return WalkStatistics(
        map=grid.name,
        shortest_path=l_star,
        walks=n_walks,
        within_10=float(np.mean(lengths <= 10 * l_star)),
        within_100=float(np.mean(lengths <= CAP_FACTOR * l_star)),
        median=float(np.median(lengths)),
        mean=float(np.mean(lengths)),
        p95=float(np.percentile(lengths, 95)),
    )


def statistics_table(stats: Iterable[WalkStatistics]) -> pd.DataFrame:
    """Walk statistics, one row per map."""
    return pd.DataFrame(
        [
            {
                "map": s.map, "L*": s.shortest_path, "walks": s.walks,
                "reached within 10·L*": s.within_10, "reached within 100·L*": s.within_100,
                "median steps": s.median, "median / L*": s.median / s.shortest_path,
                "mean steps": s.mean, "95th percentile": s.p95,
            }
            for s in stats
        ]
    )  # fmt: skip
