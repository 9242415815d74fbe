"""Behaviour rules of the shallow trials (paper Algorithms 1 and 2) and how they compose.

A rule is any callable ``rule(grid, state, prev, rng) -> action | None``: it returns an action
(0 up, 1 down, 2 left, 3 right) or None when it does not apply in `state`. `prev` is the state
the agent was in before its last step (-1 at the start of an episode). A `RuleChain` asks its
rules in order and takes the first action offered; it is itself a rule.

Random choices draw from the generator passed in, one uniform double ``u = rng.random()`` per
choice among ``k > 1`` candidates, taking candidate ``floor(u * k)`` of the candidates listed in
action order; a forced choice draws nothing. The fast engine draws identically.

The built-in rules carry a `code` so the fast engine can run them compiled; a user's own rule
(any callable) works too and runs in Python.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from rsrl.grid import Grid

Rule = Callable[[Grid, int, int, np.random.Generator], "int | None"]

UP, DOWN, LEFT, RIGHT = 0, 1, 2, 3


def choose(candidates: Sequence[int], rng: np.random.Generator) -> int:
    """One of `candidates`: the only one, or ``candidates[floor(u * k)]`` for one draw ``u``."""
    if len(candidates) == 1:
        return candidates[0]
    return candidates[min(int(rng.random() * len(candidates)), len(candidates) - 1)]


@dataclass(frozen=True)
class TowardsGoal:
    """Rule 2, "try to move towards the target point": applies in open space only.

    With no blocked neighbour, step towards the goal along the axis with the larger distance;
    when ``|dx| == |dy|`` pick one of the two goal-ward moves at random (the y move is listed
    first, as in action order).
    """

    code: ClassVar[int] = 1

    def __call__(self, grid: Grid, state: int, prev: int, rng: np.random.Generator) -> int | None:
        if grid.blocked_count[state] != 0:
            return None
        x, y = grid.cell(state)
        dx, dy = grid.goal[0] - x, grid.goal[1] - y
        x_move = RIGHT if dx > 0 else LEFT
        y_move = UP if dy > 0 else DOWN
        if abs(dx) > abs(dy):
            return x_move
        if abs(dy) > abs(dx):
            return y_move
        return choose((y_move, x_move), rng)


@dataclass(frozen=True)
class NoBacktrack:
    """Rule 1, "try not to move backwards": always applies.

    In a dead end (three blocked neighbours) take the only free direction; otherwise a
    uniformly random free direction whose next cell is not `prev`.
    """

    code: ClassVar[int] = 2

    def __call__(self, grid: Grid, state: int, prev: int, rng: np.random.Generator) -> int | None:
        free = grid.free_actions(state)
        if len(free) == 1:
            return free[0]
        options = [a for a in free if grid.next_state[state, a] != prev]
        return choose(options, rng) if options else None


@dataclass(frozen=True)
class RuleChain:
    """The first action offered by `rules`, asked in order; None when none applies."""

    rules: tuple[Rule, ...]

    def __call__(self, grid: Grid, state: int, prev: int, rng: np.random.Generator) -> int | None:
        for rule in self.rules:
            action = rule(grid, state, prev, rng)
            if action is not None:
                return action
        return None

    def codes(self) -> tuple[int, ...] | None:
        """The built-in rule codes for the fast engine, or None if any rule is user code."""
        codes = tuple(getattr(rule, "code", 0) for rule in self.rules)
        return None if 0 in codes else codes


PAPER_RULES = RuleChain((TowardsGoal(), NoBacktrack()))
"""The paper's combination: Rule 2 in open space, Rule 1 everywhere else."""


def as_chain(rule: Rule) -> RuleChain:
    """Any rule as a chain (a chain is returned as it is)."""
    return rule if isinstance(rule, RuleChain) else RuleChain((rule,))


BUILTIN_RULES: dict[str, Rule] = {"paper": PAPER_RULES}
"""The rules a configuration can name (``rules = "paper"``); any other is an import path."""
