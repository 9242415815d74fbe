"""Typed, frozen, validated learner parameters, each declared once, and the run protocol.

A parameter's default is the package's, for a map that no registry gives a base of: the values
of a configuration known to learn on an open 22×22 map (they equal the paper's Table I column
for map_a, chosen so, not read from it). A study states its maps' own values in its registry
file (the paper's Table I: `rsrl/paper/paper.toml`), which is what its runs and pages use.

Every field of `LearnerConfig` carries a `Parameter`: its symbol in the paper's notation, its
type, its allowed range and a help text. The command-line flags and their help, the registry's
validation, the columns of the episode tables and the figure labels are all derived from these
declarations (`PARAMETERS`), so a parameter is added or changed in one place.
"""

from __future__ import annotations

import math
import re
from dataclasses import asdict, dataclass, field, fields, replace
from typing import Any, Literal

from rsrl.limits import MAX_INPUT_BYTES, InputError, is_number, is_whole, max_table_rows

Method = Literal["rsrl", "qlearning", "random-trials", "heuristic-init", "optimistic-init"]
METHODS: tuple[str, ...] = (
    "rsrl", "qlearning", "random-trials", "heuristic-init", "optimistic-init",
)  # fmt: skip
METHOD_NAMES = {
    "rsrl": "RSRL",
    "qlearning": "Q-learning",
    "random-trials": "random trials",
    "heuristic-init": "heuristic init",
    "optimistic-init": "optimistic init",
}
"""How each method is named in figures and tables."""
RULE_PHASE_METHODS: tuple[str, ...] = ("rsrl", "random-trials")
"""Methods whose first `ep_rule` episodes are trials (with the rules, or random walks for
random-trials); the others have ep_rule 0."""
METHOD_FIELDS = {"heuristic_scale": "heuristic-init", "q_init": "optimistic-init"}
"""Parameters that only one method uses: any other method refuses a value but the default."""
Learner = Literal["q-learning", "sarsa", "expected-sarsa", "double-q"]
LEARNERS: tuple[str, ...] = ("q-learning", "sarsa", "expected-sarsa", "double-q")
LEARNER_NAMES = {
    "q-learning": "Q-learning",
    "sarsa": "SARSA",
    "expected-sarsa": "Expected SARSA",
    "double-q": "Double Q-learning",
}
"""How each learner is named in figures and tables."""
CHOICE_NAMES = {"method": METHOD_NAMES, "learner": LEARNER_NAMES}
"""The reading names of the parameters whose values are names."""
LATER_PARAMETERS = ("learner",)
"""Parameters added after results were first cached: at their default they are left out of a
configuration's `identity`, so every result cached before they existed keeps its key."""

MAX_SEEDS = 1_000_000
MAX_EPISODES = 10_000_000
MAX_STEPS = 1_000_000_000
MAX_ROWS = max_table_rows()


@dataclass(frozen=True)
class RunProtocol:
    """How many runs, of how many learning episodes, from which root seed: the defaults of the
    command line, the Python API and every experiment that declares no seeds of its own."""

    seeds: int = 100
    """Runs (seeds) per configuration: every curve of the paper is 100 runs."""
    episodes: int = 600
    """Learning episodes per run, after the shallow trials (600 in the paper)."""
    root_seed: int = 0
    """The root of every run's stream: run i draws from ``SeedSequence(root_seed, (i,))``."""


PROTOCOL = RunProtocol()
"""The run protocol every face starts from."""
"""Most episode rows of one configuration: half this machine's memory at the peak bytes per row
measured by benchmarks/bench_limits.py (`rsrl.limits.PEAK_BYTES_PER_ROW`)."""
MAX_MAGNITUDE = 1e300
"""Largest |Q-value| or |return| a configuration may reach: finite in double precision, with a
margin for the sum r + γ·max Q inside an update."""

RULES_SPEC = re.compile(r"[a-z][a-z0-9-]*|[A-Za-z_][\w.]*:[A-Za-z_][\w.]*")
"""A rules specification: a built-in name (``paper``) or an import path ``module:attribute``."""


class ConfigError(InputError):
    """A parameter outside its allowed range; the message names the field and the range."""

    def __init__(self, field: str, message: str) -> None:
        super().__init__(message, field)


@dataclass(frozen=True)
class Parameter:
    """What is known about one learner parameter, declared once on its field.

    `kind` is ``float``, ``int`` or ``str``. A number lies in ``low .. high``, each end open or
    closed as `low_open`/`high_open` say (None: unbounded); a text is one of `choices`, or
    matches `pattern` when there are no choices.
    """

    name: str
    symbol: str
    kind: type
    help: str
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    choices: tuple[str, ...] = ()
    pattern: re.Pattern[str] | None = None

    @property
    def flag(self) -> str:
        """The command-line flag: ``--r-learn-step`` for `r_learn_step`."""
        return "--" + self.name.replace("_", "-")

    def allowed(self) -> str:
        """The allowed values in words, as error messages and the CLI help show them."""
        if self.choices:
            return ", ".join(self.choices)
        if self.pattern is not None:
            return "a built-in name or an import path module:attribute"
        if self.low is None and self.high is None:
            return "a finite number" if self.kind is float else "a whole number"
        parts = []
        if self.low is not None:
            parts.append(f"{_number(self.low)} {'<' if self.low_open else '<='}")
        parts.append(self.name)
        if self.high is not None:
            parts.append(f"{'<' if self.high_open else '<='} {_number(self.high)}")
        return " ".join(parts)

    def check(self, value: Any) -> Any:
        """`value` converted to this parameter's type, or a `ConfigError` naming the range."""
        if self.kind is str:
            if not isinstance(value, str):
                raise ConfigError(self.name, f"{self.name} = {value!r} is not a text")
            valid = value in self.choices if self.choices else bool(self.pattern.fullmatch(value))
            if not valid:
                raise ConfigError(
                    self.name, f"{self.name} = {value!r} is unknown; allowed: {self.allowed()}"
                )
            return value
        if not is_number(value):  # numpy's scalars are numbers too
            raise ConfigError(self.name, f"{self.name} = {value!r} is not a number")
        if self.kind is int and not is_whole(value):
            raise ConfigError(self.name, f"{self.name} = {value!r} is not a whole number")
        if not math.isfinite(value):
            raise ConfigError(
                self.name, f"{self.name} = {value} is not finite; allowed: a finite number"
            )
        if not self._in_range(value):
            raise ConfigError(
                self.name,
                f"{self.name} = {_number(value)} is out of range; allowed: {self.allowed()}",
            )
        return float(value) if self.kind is float else int(value)

    def _in_range(self, value: float) -> bool:
        above = self.low is None or (value > self.low if self.low_open else value >= self.low)
        below = self.high is None or (value < self.high if self.high_open else value <= self.high)
        return above and below

    def label(self, value: Any) -> str:
        """Legend text for one value: ``α = 0.4``, ``RSRL``."""
        if self.name in CHOICE_NAMES:
            return CHOICE_NAMES[self.name].get(value, str(value))
        if self.kind is str:
            return f"{self.symbol}: {value}"
        return f"{self.symbol} = {_number(value)}"


def _number(value: float) -> str:
    return f"{value:,}" if isinstance(value, int) and abs(value) >= 10_000 else f"{value:g}"


def _declare(default: Any, **declaration: Any) -> Any:
    """A dataclass field whose metadata holds its `Parameter` (completed in `_parameters`)."""
    return field(default=default, metadata={"parameter": declaration})


@dataclass(frozen=True)
class LearnerConfig:
    """Parameters of one learner; validated at construction.

    RSRL runs `ep_rule` shallow-trial episodes driven by the rules with step reward
    `r_rule_step`, then continues as Q-learning on the same Q-table with step reward
    `r_learn_step`. Q-learning is the same learner with ``ep_rule = 0``. The baselines:
    random-trials replaces the rules by uniform random actions (the same amount of prior
    experience without the rules' knowledge); heuristic-init and optimistic-init are Q-learning
    from another initial Q-table (see `rsrl.model.learner.initial_q`). `learner` is the backup
    after each step, whatever the method: Q-learning (the paper's), SARSA, Expected SARSA or
    Double Q-learning (docs/semantics.md); each runs with the rule phase (rsrl) or without
    (qlearning), so ``method = "qlearning", learner = "sarsa"`` is plain SARSA.
    """

    method: Method = _declare(
        "rsrl", symbol="method", kind=str, choices=METHODS,
        help="rsrl (shallow trials, then Q-learning), qlearning (no rule phase), random-trials "
        "(uniform random walks instead of the rules), heuristic-init (Q-learning from a distance "
        "heuristic Q0) or optimistic-init (Q-learning from a constant Q0)",
    )  # fmt: skip
    alpha: float = _declare(
        0.6, symbol="α", kind=float, low=0.0, high=1.0, low_open=True,
        help="learning rate α of the Q update",
    )  # fmt: skip
    epsilon: float = _declare(
        0.01, symbol="ε", kind=float, low=0.0, high=1.0,
        help="exploration rate ε of the ε-greedy learning phase",
    )  # fmt: skip
    gamma: float = _declare(
        0.95, symbol="γ", kind=float, low=0.0, high=1.0, low_open=True, help="discount factor γ"
    )
    ep_rule: int = _declare(
        40, symbol="Ep_rule", kind=int, low=0, high=MAX_EPISODES,
        help="shallow-trial episodes before learning (0 for Q-learning)",
    )  # fmt: skip
    r_goal: float = _declare(
        1000.0, symbol="R_goal", kind=float,
        help="reward of the step that enters the goal (no step reward is added to it)",
    )  # fmt: skip
    r_rule_step: float = _declare(
        1.0, symbol="R_rule-step", kind=float, help="reward of every other shallow-trial step"
    )
    r_learn_step: float = _declare(
        -1.0, symbol="R_learning-step", kind=float, help="reward of every other learning step"
    )
    max_steps: int = _declare(
        10_000, symbol="max_steps", kind=int, low=1, high=MAX_STEPS,
        help="step cap per episode; a capped episode is truncated, not terminal",
    )  # fmt: skip
    rules: str = _declare(
        "paper", symbol="rules", kind=str, pattern=RULES_SPEC,
        help="behaviour rules of the shallow trials: paper, wall-follow, tabu, or an import "
        "path module:attribute",
    )  # fmt: skip
    learner: Learner = _declare(
        "q-learning", symbol="learner", kind=str, choices=LEARNERS,
        help="the update after each step: q-learning (max over the next state's actions), sarsa "
        "(the next action taken), expected-sarsa (the expectation under the ε-greedy policy) or "
        "double-q (two tables, a fair coin per update, acting on their sum)",
    )  # fmt: skip
    heuristic_scale: float = _declare(
        1.0, symbol="κ", kind=float, low=0.0,
        help="heuristic-init only: Q0(s, a) = -κ × Manhattan distance to the goal from the cell "
        "that a reaches from s (κ = 1: one learning step's cost per cell)",
    )  # fmt: skip
    q_init: float = _declare(
        1000.0, symbol="Q0", kind=float,
        help="optimistic-init only: the initial value of every Q(s, a) (default the paper's "
        "R_goal, no less than any discounted return when step rewards are negative)",
    )  # fmt: skip

    def __post_init__(self) -> None:
        for name, parameter in PARAMETERS.items():
            object.__setattr__(self, name, parameter.check(getattr(self, name)))
        if self.method not in RULE_PHASE_METHODS and self.ep_rule != 0:
            raise ConfigError(
                "ep_rule",
                f"ep_rule = {self.ep_rule} with method {self.method}; allowed: 0 (no rule phase)",
            )
        for name, method in METHOD_FIELDS.items():
            default = PARAMETER_DEFAULTS[name]
            if self.method != method and getattr(self, name) != default:
                raise ConfigError(
                    name,
                    f"{name} = {_number(getattr(self, name))} with method {self.method}; "
                    f"allowed: {_number(default)} ({name} applies to method {method} only)",
                )
        _check_magnitudes(self)

    def to_dict(self) -> dict[str, Any]:
        """The parameters as a plain dict (for metadata and tables)."""
        return asdict(self)

    def identity(self) -> dict[str, Any]:
        """The parameters that name this configuration's results in a cache: `to_dict` less the
        `LATER_PARAMETERS` that are at their defaults (the results from before they existed)."""
        return {
            name: value
            for name, value in self.to_dict().items()
            if name not in LATER_PARAMETERS or value != PARAMETER_DEFAULTS[name]
        }

    def with_changes(self, **changes: Any) -> LearnerConfig:
        """A validated copy with some fields changed."""
        return replace(self, **changes)


def _check_magnitudes(config: LearnerConfig) -> None:
    """Refuse parameters whose Q-values or returns could leave double precision (inf, NaN).

    With α ≤ 1 an update mixes the old value with r + γ·max Q, so |Q| grows by at most R (the
    largest |reward|) per update and never beyond max(|Q0|, R/(1 − γ)) when γ < 1: |Q| ≤ |Q0| +
    R·min(1/(1 − γ), U) for U updates in a run (at most max_steps·(ep_rule + MAX_EPISODES)) and
    initial values Q0; a return is at most R·max_steps. Both must stay within `MAX_MAGNITUDE`.
    """
    rewards = {
        name: abs(getattr(config, name)) for name in ("r_goal", "r_rule_step", "r_learn_step")
    }
    largest = max(rewards, key=rewards.__getitem__)
    reward = rewards[largest]
    updates = config.max_steps * (config.ep_rule + MAX_EPISODES)
    horizon = min(1.0 / (1.0 - config.gamma), updates) if config.gamma < 1.0 else updates
    bound = max(_initial_magnitude(config) + reward * horizon, reward * config.max_steps)
    if bound > MAX_MAGNITUDE:
        raise ConfigError(
            largest,
            f"{largest} = {getattr(config, largest):g} with gamma = {config.gamma:g} and "
            f"max_steps = {config.max_steps} lets Q-values or returns reach {bound:.3g}; "
            f"allowed: at most {MAX_MAGNITUDE:g} (smaller rewards, a smaller gamma or max_steps)",
        )


def _initial_magnitude(config: LearnerConfig) -> float:
    """The largest |Q0(s, a)|: q_init, or κ times the longest distance a map file can hold."""
    if config.method == "optimistic-init":
        return abs(config.q_init)
    if config.method == "heuristic-init":
        return config.heuristic_scale * MAX_INPUT_BYTES
    return 0.0


def _parameters() -> dict[str, Parameter]:
    declared = {}
    for f in fields(LearnerConfig):
        declared[f.name] = Parameter(name=f.name, **f.metadata["parameter"])
    return declared


PARAMETERS: dict[str, Parameter] = _parameters()
"""Every learner parameter by name, in field order: the one declaration the rest derives from."""
FIELD_NAMES: tuple[str, ...] = tuple(PARAMETERS)
PARAMETER_DEFAULTS: dict[str, Any] = {f.name: f.default for f in fields(LearnerConfig)}
"""Every parameter's default, by name."""


def parameters_markdown() -> str:
    """The parameter table of `docs/semantics.md`, made from the declarations (a test keeps the
    document equal to it, so the two cannot drift)."""
    rows = ["| parameter | symbol | default | allowed | meaning |", "|---|---|---|---|---|"]
    for declared in fields(LearnerConfig):
        parameter = PARAMETERS[declared.name]
        default = declared.default
        shown = default if isinstance(default, str) else _number(default)
        rows.append(
            f"| `{parameter.name}` | {parameter.symbol} | `{shown}` | {parameter.allowed()} "
            f"| {parameter.help} |"
        )
    return "\n".join(rows) + "\n"


def check_count(name: str, value: int, *, minimum: int, maximum: int) -> None:
    """Refuse `value` unless it is a whole number (numpy's too) in ``minimum .. maximum``."""
    if not is_whole(value):
        raise ConfigError(name, f"{name} = {value!r} is not a whole number")
    if not minimum <= value <= maximum:
        raise ConfigError(
            name, f"{name} = {value} is out of range; allowed: {minimum} <= {name} <= {maximum:,}"
        )


def check_run_size(seeds: int, episodes: int, ep_rule: int = 0) -> None:
    """Refuse a run with no seeds, negative episodes, or more rows than fit in memory."""
    check_count("seeds", seeds, minimum=1, maximum=MAX_SEEDS)
    check_count("episodes", episodes, minimum=0, maximum=MAX_EPISODES)
    rows = seeds * (ep_rule + episodes)
    if rows > MAX_ROWS:
        raise ConfigError(
            "seeds",
            f"seeds × (ep_rule + episodes) = {rows:,} rows for one configuration; "
            f"allowed: at most {MAX_ROWS:,}",
        )
