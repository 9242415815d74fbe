"""The grid as an environment one agent steps through, and the rules as a policy it can follow.

The semantics of docs/semantics.md, one step at a time and in plain Python, for agents other
than the package's own learners: `GridWorld` moves, rewards, terminates and truncates exactly
as the reference loop and the engine do (the tests replay the engine's runs through it), and
`RulePolicy` is the shallow trials' behaviour with the episode memory that wall following and
tabu keep. `rsrl.gym` offers both through the Gymnasium API; this module imports no RL library.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rsrl.model.config import PARAMETERS
from rsrl.model.families import map_text
from rsrl.model.grid import Grid, load_map, parse_map
from rsrl.model.reference import rule_action
from rsrl.model.rules import ALL_ACTIONS, Rule, observe, private_copy, start_episode
from rsrl.model.rulespec import resolve_rules

AGENT = "@"
"""The agent's character in the text picture (over the start or the goal when it stands there)."""
COLOURS = {
    "free": (255, 255, 255),
    "obstacle": (64, 64, 64),
    "start": (120, 170, 230),
    "goal": (90, 180, 90),
    "agent": (220, 60, 40),
}
"""The RGB colour of each kind of cell in the picture, and of the agent's square."""
CELL_PIXELS = 16
"""Side of a cell in the RGB picture; the agent is the middle half of its cell."""
ACTIONS_ALLOWED = "0 up, 1 down, 2 left, 3 right"


class EpisodeOver(RuntimeError):
    """A step after the episode ended (terminated or truncated), or before any reset."""


def grid_of(map: Grid | str | Path) -> Grid:
    """The grid `map` names: a `Grid`, a bundled name, a map file, or map text (with a newline)."""
    if isinstance(map, Grid):
        return map
    if isinstance(map, str) and "\n" in map:
        return parse_map(map, source="<map text>", name="map")
    return load_map(map)


class GridWorld:
    """One agent on `grid`: its cell, the steps of its episode, and the rewards of a step.

    `reset` puts the agent on the start cell. `step(action)` moves it (a blocked move leaves it
    in place and is still a step) and returns ``(next_state, reward, terminated, truncated)``:
    the step that enters the goal earns `r_goal` and terminates; every other step earns
    `r_step`, and the `max_steps`-th step of an episode that has not terminated truncates it.
    States are numbered ``y·width + x``, (x, y) from the lower-left cell. The rewards and the
    cap are validated as the learner parameters `r_goal`, `r_learn_step` and `max_steps` are.
    """

    def __init__(
        self, grid: Grid, r_goal: float = 1000.0, r_step: float = -1.0, max_steps: int = 10_000
    ) -> None:
        self.grid = grid
        self.r_goal = PARAMETERS["r_goal"].check(r_goal)
        self.r_step = PARAMETERS["r_learn_step"].check(r_step)
        self.max_steps = PARAMETERS["max_steps"].check(max_steps)
        self.state = grid.start_state
        self.steps = 0
        self.over = True

    def reset(self) -> int:
        """Start an episode: the agent on the start cell, no steps taken."""
        self.state, self.steps, self.over = self.grid.start_state, 0, False
        return self.state

    def step(self, action: int) -> tuple[int, float, bool, bool]:
        """Take `action`; (next state, reward, terminated, truncated)."""
        if action not in ALL_ACTIONS:
            raise ValueError(f"action = {action!r} is not an action; allowed: {ACTIONS_ALLOWED}")
        if self.over:
            raise EpisodeOver("the episode is over (or never started): reset first")
        self.state = int(self.grid.next_state[self.state, action])
        self.steps += 1
        terminated = self.state == self.grid.goal_state
        truncated = not terminated and self.steps >= self.max_steps
        self.over = terminated or truncated
        return self.state, self.r_goal if terminated else self.r_step, terminated, truncated

    def text(self) -> str:
        """The map as its file shows it (top row first), the agent as ``@``."""
        grid = self.grid
        rows = map_text(grid.obstacles, grid.start, grid.goal).splitlines()
        x, y = grid.cell(self.state)
        row = grid.height - 1 - y
        rows[row] = rows[row][:x] + AGENT + rows[row][x + 1 :]
        return "".join(line + "\n" for line in rows)

    def image(self) -> np.ndarray:
        """The map as an RGB picture, shape (height·16, width·16, 3), uint8, top row first."""
        grid = self.grid
        kinds = np.where(grid.obstacles[::-1], 1, 0)
        for kind, (x, y) in ((2, grid.start), (3, grid.goal)):
            kinds[grid.height - 1 - y, x] = kind
        palette = np.array(
            [COLOURS[name] for name in ("free", "obstacle", "start", "goal")], dtype=np.uint8
        )
        picture = palette[kinds].repeat(CELL_PIXELS, axis=0).repeat(CELL_PIXELS, axis=1)
        x, y = grid.cell(self.state)
        quarter = CELL_PIXELS // 4
        top, left = (grid.height - 1 - y) * CELL_PIXELS + quarter, x * CELL_PIXELS + quarter
        picture[top : top + 2 * quarter, left : left + 2 * quarter] = COLOURS["agent"]
        return picture


class RulePolicy:
    """The behaviour rules as a policy: a state in, an action out, with the episode's memory.

    `rules` is a rules specification (``"paper"``, ``"wall-follow"``, ``"tabu"``, an import
    path) or a rule. Call `reset` at each episode's start, ``policy(state, rng)`` for the
    action in `state`, and `observe(state, action, next_state)` after every step: the rules
    then know the cell the agent came from and, for tabu, the visits (the policy keeps its own
    copy of a rule with memory). The draws from `rng` are those of the shallow trials.
    """

    def __init__(self, grid: Grid, rules: str | Rule = "paper") -> None:
        self.grid = grid
        rule = resolve_rules(rules) if isinstance(rules, str) else rules
        self.rules: Rule = private_copy(rule)
        self.prev = -1

    def reset(self) -> None:
        """Forget the last episode: no cell before the first, the rules' memory cleared."""
        start_episode(self.rules, self.grid)
        self.prev = -1

    def __call__(self, state: int, rng: np.random.Generator) -> int:
        return rule_action(self.rules, self.grid, state, self.prev, rng)

    def observe(self, state: int, action: int, next_state: int) -> None:
        """Tell the rules the step just taken."""
        observe(self.rules, state, action, next_state)
        self.prev = state
