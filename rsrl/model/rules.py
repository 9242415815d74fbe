"""Behaviour rules of the shallow trials (paper Algorithms 1 and 2) and how they compose.

A rule is any callable ``rule(grid, state, prev, rng) -> action | None``: it returns an action
(0 up, 1 down, 2 left, 3 right) or None when it does not apply in `state`. `prev` is the state
the agent was in before its last step (-1 at the start of an episode). A `RuleChain` asks its
rules in order and takes the first action offered; it is itself a rule.

Random choices draw from the generator passed in, one uniform double ``u = rng.random()`` per
choice among ``k > 1`` candidates, taking candidate ``floor(u * k)`` of the candidates listed in
action order; a forced choice draws nothing. The fast engine draws identically.

A rule may keep memory over one episode. It then has a method ``reset(grid)``, called at the
start of each episode (and of each rule-only walk), and may have ``observe(state, action,
next_state)``, called after every step of the episode with the action taken, whichever rule of
a chain chose it. The engines give each run its own copy of such a rule (`private_copy`), so
one rule object can be shared by runs in threads and processes. A rule without ``reset`` is
stateless, and any plain callable still is a rule.

The built-in rules carry a `code` so the fast engine can run them compiled (with a per-episode
scratch array as their memory); a user's own rule (any callable) works too and runs in Python.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from rsrl.model.grid import Grid

Rule = Callable[[Grid, int, int, np.random.Generator], "int | None"]

UP, DOWN, LEFT, RIGHT = 0, 1, 2, 3
ALL_ACTIONS = (UP, DOWN, LEFT, RIGHT)
LEFT_OF = (LEFT, RIGHT, DOWN, UP)
"""The heading after a quarter turn to the left (counter-clockwise), by heading."""
RIGHT_OF = (RIGHT, LEFT, UP, DOWN)
"""The heading after a quarter turn to the right (clockwise), by heading."""
BACK_OF = (DOWN, UP, RIGHT, LEFT)
"""The opposite heading, by heading."""


def choose(candidates: Sequence[int], rng: np.random.Generator) -> int:
    """One of `candidates`: the only one, or ``candidates[floor(u * k)]`` for one draw ``u``."""
    if len(candidates) == 1:
        return candidates[0]
    return candidates[min(int(rng.random() * len(candidates)), len(candidates) - 1)]


def goal_distance(grid: Grid, state: int) -> int:
    """Manhattan distance from the cell of `state` to the goal."""
    x, y = grid.cell(state)
    return abs(grid.goal[0] - x) + abs(grid.goal[1] - y)


def start_episode(rule: Rule, grid: Grid) -> None:
    """Tell `rule` that an episode starts on `grid` (a stateless rule ignores it)."""
    reset = getattr(rule, "reset", None)
    if reset is not None:
        reset(grid)


def observe(rule: Rule, state: int, action: int, next_state: int) -> None:
    """Tell `rule` the step just taken (a rule without memory ignores it)."""
    seen = getattr(rule, "observe", None)
    if seen is not None:
        seen(state, action, next_state)


def keeps_memory(rule: Rule) -> bool:
    """True when `rule` (or a rule of its chain) keeps memory over an episode."""
    if isinstance(rule, RuleChain):
        return any(keeps_memory(member) for member in rule.rules)
    return hasattr(rule, "reset")


def private_copy(rule: Rule) -> Rule:
    """A copy of `rule` for one run if it keeps episode memory, else `rule` itself."""
    return copy.deepcopy(rule) if keeps_memory(rule) else rule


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


def _goalward(grid: Grid, state: int, rng: np.random.Generator) -> tuple[int | None, int]:
    """A free goal-ward move (None if both are blocked) and the preferred goal-ward move.

    The preferred move is along the axis with the larger distance (the y move when equal). It is
    taken when free, else the other goal-ward move when free. When both distances are equal and
    both moves free, one of the two at random (the y move listed first), as Rule 2 does.
    """
    x, y = grid.cell(state)
    dx, dy = grid.goal[0] - x, grid.goal[1] - y
    x_move = RIGHT if dx > 0 else LEFT
    y_move = UP if dy > 0 else DOWN
    preferred, other = (x_move, y_move) if abs(dx) > abs(dy) else (y_move, x_move)
    other_is_goalward = (dy if preferred == x_move else dx) != 0
    preferred_free = grid.next_state[state, preferred] != state
    other_free = other_is_goalward and grid.next_state[state, other] != state
    if abs(dx) == abs(dy) and preferred_free and other_free:
        return choose((y_move, x_move), rng), preferred
    if preferred_free:
        return preferred, preferred
    return (other if other_free else None), preferred


def _follow_wall(grid: Grid, state: int, heading: int) -> int | None:
    """The left-hand wall follower's move: left of `heading`, ahead, right, back; first free."""
    for turn in (LEFT_OF[heading], heading, RIGHT_OF[heading], BACK_OF[heading]):
        if grid.next_state[state, turn] != state:
            return turn
    return None


@dataclass
class WallFollow:
    """Goal-ward when possible, else follow the wall with the left hand (a "bug" algorithm).

    Memory over an episode: whether it is following a wall, its heading, and the distance to
    the goal where it hit the wall. Heading for the goal, it takes a free goal-ward move (see
    `_goalward`; in open space exactly Rule 2's). When both goal-ward moves are blocked it has
    hit a wall: it remembers the distance and turns right, so that the wall is on its left,
    then follows the wall (at each step the first free move of: left of its heading, ahead,
    right, back). It heads for the goal again on reaching a cell closer to the goal (Manhattan)
    than where it hit the wall. Random draws happen only at Rule 2's ties. `prev` is not used.
    """

    code: ClassVar[int] = 3
    following: bool = False
    heading: int = UP
    hit_distance: int = 0

    def reset(self, grid: Grid) -> None:
        self.following = False

    def __call__(self, grid: Grid, state: int, prev: int, rng: np.random.Generator) -> int | None:
        distance = goal_distance(grid, state)
        if self.following and distance < self.hit_distance:
            self.following = False
        if not self.following:
            move, preferred = _goalward(grid, state, rng)
            if move is not None:
                return move
            self.following, self.hit_distance = True, distance
            self.heading = RIGHT_OF[preferred]
        move = _follow_wall(grid, state, self.heading)
        if move is not None:
            self.heading = move
        return move


@dataclass
class Tabu:
    """The least-visited free neighbour this episode, ties towards the goal, then at random.

    Memory over an episode: the visits of each cell, counted as the steps that ended there
    plus one for the start cell. Among the free moves whose next cell has the fewest visits,
    those whose next cell is nearest the goal (Manhattan); one of them at random when several.
    `prev` is not used.
    """

    code: ClassVar[int] = 4
    visits: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64), repr=False)

    def reset(self, grid: Grid) -> None:
        self.visits = np.zeros(grid.n_states, dtype=np.int64)
        self.visits[grid.start_state] = 1

    def observe(self, state: int, action: int, next_state: int) -> None:
        self.visits[next_state] += 1

    def __call__(self, grid: Grid, state: int, prev: int, rng: np.random.Generator) -> int | None:
        free = grid.free_actions(state)
        if not free:
            return None
        fewest = min(self.visits[grid.next_state[state, a]] for a in free)
        least = [a for a in free if self.visits[grid.next_state[state, a]] == fewest]
        nearest = min(goal_distance(grid, int(grid.next_state[state, a])) for a in least)
        return choose(
            [a for a in least if goal_distance(grid, int(grid.next_state[state, a])) == nearest],
            rng,
        )


@dataclass(frozen=True)
class RandomMove:
    """One of the four actions uniformly, blocked ones included: the random-trials baseline."""

    code: ClassVar[int] = 5

    def __call__(self, grid: Grid, state: int, prev: int, rng: np.random.Generator) -> int:
        return choose(ALL_ACTIONS, rng)


@dataclass(frozen=True)
class RuleChain:
    """The first action offered by `rules`, asked in order; None when none applies.

    It passes `reset` and `observe` on to the rules that keep memory.
    """

    rules: tuple[Rule, ...]

    def reset(self, grid: Grid) -> None:
        for rule in self.rules:
            start_episode(rule, grid)

    def observe(self, state: int, action: int, next_state: int) -> None:
        for rule in self.rules:
            observe(rule, state, action, next_state)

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


WALL_FOLLOW_RULES = RuleChain((WallFollow(),))
"""Goal-ward moves, and the left-hand wall follower when both are blocked."""
TABU_RULES = RuleChain((Tabu(),))
"""The least-visited free neighbour this episode, ties towards the goal."""
RANDOM_TRIALS = RuleChain((RandomMove(),))
"""The trial policy of the random-trials baseline."""

BUILTIN_RULES: dict[str, Rule] = {
    "paper": PAPER_RULES,
    "wall-follow": WALL_FOLLOW_RULES,
    "tabu": TABU_RULES,
}
"""The rules a configuration can name (``rules = "tabu"``); any other is an import path."""
