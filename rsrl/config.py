"""Typed, frozen, validated learner parameters (Table I's values live in the registry)."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace
from typing import Any, Literal

from rsrl.limits import max_table_rows

Method = Literal["rsrl", "qlearning"]
METHODS: tuple[str, ...] = ("rsrl", "qlearning")


MAX_SEEDS = 1_000_000
MAX_EPISODES = 10_000_000
MAX_STEPS = 1_000_000_000
MAX_ROWS = max_table_rows()
"""Most episode rows of one configuration: half this machine's memory at the peak bytes per row
measured by benchmarks/bench_limits.py (`rsrl.limits.PEAK_BYTES_PER_ROW`)."""
MAX_MAGNITUDE = 1e300
"""Largest |Q-value| or |return| a configuration may reach: finite in double precision, with a
margin for the sum r + γ·max Q inside an update."""


class ConfigError(ValueError):
    """A parameter outside its allowed range; the message names the field and the range."""

    def __init__(self, field: str, message: str) -> None:
        super().__init__(message)
        self.field = field


@dataclass(frozen=True)
class LearnerConfig:
    """Parameters of one learner (paper Table I); validated at construction.

    RSRL runs `ep_rule` shallow-trial episodes driven by the rules with step reward
    `r_rule_step`, then continues as Q-learning on the same Q-table with step reward
    `r_learn_step`. Q-learning is the same learner with ``ep_rule = 0``.
    """

    method: Method = "rsrl"
    """`rsrl` (shallow trials, then Q-learning) or `qlearning` (no rule phase)."""
    alpha: float = 0.6
    """Learning rate α of eq. (2), in (0, 1]."""
    epsilon: float = 0.01
    """Exploration rate ε of the ε-greedy learning phase, in [0, 1]."""
    gamma: float = 0.95
    """Discount factor γ, in (0, 1]."""
    ep_rule: int = 40
    """Number of shallow-trial episodes (0 for Q-learning)."""
    r_goal: float = 1000.0
    """Reward of the step that enters the goal (no step reward is added to it)."""
    r_rule_step: float = 1.0
    """Reward of every other step during the shallow trials."""
    r_learn_step: float = -1.0
    """Reward of every other step during learning."""
    max_steps: int = 10_000
    """Step cap per episode; a capped episode is truncated, not terminal."""

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ConfigError(
                "method", f"method = {self.method!r} is unknown; allowed: {', '.join(METHODS)}"
            )
        for name in ("alpha", "epsilon", "gamma", "r_goal", "r_rule_step", "r_learn_step"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ConfigError(name, f"{name} = {value!r} is not a number")
            if not math.isfinite(value):
                raise ConfigError(name, f"{name} = {value} is not finite; allowed: a finite number")
            object.__setattr__(self, name, float(value))
        _check_range("alpha", self.alpha, 0.0, 1.0, low_open=True)
        _check_range("gamma", self.gamma, 0.0, 1.0, low_open=True)
        _check_range("epsilon", self.epsilon, 0.0, 1.0, low_open=False)
        _check_count("ep_rule", self.ep_rule, minimum=0, maximum=MAX_EPISODES)
        _check_count("max_steps", self.max_steps, minimum=1, maximum=MAX_STEPS)
        if self.method == "qlearning" and self.ep_rule != 0:
            raise ConfigError(
                "ep_rule",
                f"ep_rule = {self.ep_rule} with method qlearning; allowed: 0 (no rule phase)",
            )
        _check_magnitudes(self)

    def to_dict(self) -> dict[str, Any]:
        """The parameters as a plain dict (for metadata and tables)."""
        return asdict(self)

    def with_changes(self, **changes: Any) -> LearnerConfig:
        """A validated copy with some fields changed."""
        return replace(self, **changes)


def _check_magnitudes(config: LearnerConfig) -> None:
    """Refuse parameters whose Q-values or returns could leave double precision (inf, NaN).

    With α ≤ 1 an update mixes the old value with r + γ·max Q, so |Q| grows by at most R (the
    largest |reward|) per update and never beyond R/(1 − γ) when γ < 1: |Q| ≤ R·min(1/(1 − γ),
    U) for U updates in a run (at most max_steps·(ep_rule + MAX_EPISODES)), and a return is at
    most R·max_steps. Both must stay within `MAX_MAGNITUDE`.
    """
    rewards = {
        name: abs(getattr(config, name)) for name in ("r_goal", "r_rule_step", "r_learn_step")
    }
    largest = max(rewards, key=rewards.__getitem__)
    reward = rewards[largest]
    updates = config.max_steps * (config.ep_rule + MAX_EPISODES)
    horizon = min(1.0 / (1.0 - config.gamma), updates) if config.gamma < 1.0 else updates
    bound = max(reward * horizon, reward * config.max_steps)
    if bound > MAX_MAGNITUDE:
        raise ConfigError(
            largest,
            f"{largest} = {getattr(config, largest):g} with gamma = {config.gamma:g} and "
            f"max_steps = {config.max_steps} lets Q-values or returns reach {bound:.3g}; "
            f"allowed: at most {MAX_MAGNITUDE:g} (smaller rewards, a smaller gamma or max_steps)",
        )


def _check_range(name: str, value: float, low: float, high: float, *, low_open: bool) -> None:
    above_low = value > low if low_open else value >= low
    if not (above_low and value <= high):
        bracket = "<" if low_open else "<="
        raise ConfigError(
            name,
            f"{name} = {value:g} is out of range; allowed: {low:g} {bracket} {name} <= {high:g}",
        )


def _check_count(name: str, value: int, *, minimum: int, maximum: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ConfigError(name, f"{name} = {value!r} is not a whole number")
    if not minimum <= value <= maximum:
        raise ConfigError(
            name, f"{name} = {value} is out of range; allowed: {minimum} <= {name} <= {maximum:,}"
        )


def check_run_size(seeds: int, episodes: int, ep_rule: int = 0) -> None:
    """Refuse a run with no seeds, negative episodes, or more rows than fit in memory."""
    _check_count("seeds", seeds, minimum=1, maximum=MAX_SEEDS)
    _check_count("episodes", episodes, minimum=0, maximum=MAX_EPISODES)
    rows = seeds * (ep_rule + episodes)
    if rows > MAX_ROWS:
        raise ConfigError(
            "seeds",
            f"seeds × (ep_rule + episodes) = {rows:,} rows for one configuration; "
            f"allowed: at most {MAX_ROWS:,}",
        )


FIELD_NAMES: tuple[str, ...] = tuple(f.name for f in fields(LearnerConfig))
