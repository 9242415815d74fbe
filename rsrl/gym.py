"""rsrl's grid as a Gymnasium environment, and the shallow trials as a wrapper for any agent.

Needs the optional extra ``pip install rsrl[gym]``. Importing this module registers
`ENV_ID` (``rsrl/Grid-v0``)::

    import gymnasium as gym
    import rsrl.gym

    env = rsrl.gym.ShallowTrials(gym.make("rsrl/Grid-v0", map="map_b"))

The semantics are those of `rsrl.model.env` (docs/semantics.md); this module only gives them
Gymnasium's face. The tests replay the engine's runs through it, bit for bit.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, ClassVar, SupportsFloat

import gymnasium
import numpy as np
from gymnasium import spaces

from rsrl.model.config import MAX_EPISODES, PARAMETERS, LearnerConfig, check_count
from rsrl.model.env import GridWorld, RulePolicy, grid_of
from rsrl.model.grid import Grid
from rsrl.model.rules import Rule

ENV_ID = "rsrl/Grid-v0"
"""The id `gymnasium.make` knows the environment by once this module is imported."""


def _base(grid: Grid) -> LearnerConfig:
    """The map's base configuration (Table I for the bundled maps), as ``rsrl run --map`` uses.

    The paper's study is imported here, on first use, as the command line does: it is slow to
    import and only the defaults need it."""
    from rsrl.paper import STUDY

    return STUDY.base_config(grid.name)


class GridEnv(gymnasium.Env):
    """Grid path planning: from the start cell to the goal cell around obstacles.

    ## Description
    A map of free and obstacle cells with one start and one goal, as rsrl's map files give them
    (`.` free, `#` obstacle, `S` start, `G` goal; the bundled `map_a` and `map_b` are 22 x 22).
    The agent moves one cell per step until it enters the goal. The environment is the one the
    package's learners run in (docs/semantics.md); `ShallowTrials` adds the rule phase.

    ## Action Space
    `Discrete(4)`: 0 up (y + 1), 1 down (y - 1), 2 left (x - 1), 3 right (x + 1). A move into
    an obstacle or off the grid leaves the agent where it is; it is still a step.

    ## Observation Space
    `Discrete(width * height)`: the agent's cell (x, y), origin at the lower-left cell, as
    ``y * width + x`` (obstacle cells have numbers too and are never observed).

    ## Starting State
    The start cell.

    ## Rewards
    The step that enters the goal earns `r_goal` and nothing else; every other step earns
    `r_step` (the paper's R_learning-step). Within `ShallowTrials`' trial episodes the other
    steps earn `r_rule_step` instead.

    ## Episode End
    - Termination: the step that enters the goal.
    - Truncation: the `max_steps`-th step of an episode that has not terminated. The
      environment truncates itself, as rsrl's episodes are cut, so a step that enters the goal
      at the cap is terminated, not truncated; it needs no `TimeLimit` wrapper.

    ## Information
    `reset` and `step` return ``{"cell": (x, y)}``.

    ## Seeding
    The environment draws nothing; `reset(seed=...)` seeds `np_random` as Gymnasium's
    convention says, and `ShallowTrials` draws the rules' random choices from it. Setting
    ``env.np_random`` to a run's generator (`rsrl.model.learner.run_generator`) and drawing the
    agent's choices from the same generator replays that run of rsrl's engine.

    ## Arguments
    ```python
    gymnasium.make("rsrl/Grid-v0", map="map_a", r_goal=None, r_step=None, max_steps=None,
                   render_mode=None)
    ```
    - `map`: a bundled map's name, a map file, map text (rows top first) or a `Grid`.
    - `r_goal`, `r_step`, `max_steps`: None takes the map's base configuration (Table I for
      the bundled maps: 1000, -1 and 10 000), as ``rsrl run --map`` does.
    - `render_mode`: ``"ansi"`` (the map's text, the agent as ``@``) or ``"rgb_array"`` (an
      RGB picture, 16 pixels per cell, uint8).

    ## Version History
    - v0: the semantics of rsrl's engine version 2.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["ansi", "rgb_array"], "render_fps": 4}

    def __init__(
        self,
        map: Grid | str | Path = "map_a",
        r_goal: float | None = None,
        r_step: float | None = None,
        max_steps: int | None = None,
        render_mode: str | None = None,
    ) -> None:
        grid = grid_of(map)
        base = _base(grid)
        self.world = GridWorld(
            grid,
            r_goal=base.r_goal if r_goal is None else r_goal,
            r_step=base.r_learn_step if r_step is None else r_step,
            max_steps=base.max_steps if max_steps is None else max_steps,
        )
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(
                f"render_mode = {render_mode!r} is unknown; allowed: None, "
                + ", ".join(self.metadata["render_modes"])
            )
        self.render_mode = render_mode
        self.observation_space = spaces.Discrete(grid.n_states)
        self.action_space = spaces.Discrete(4)

    @property
    def grid(self) -> Grid:
        """The map."""
        return self.world.grid

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[int, dict[str, Any]]:
        super().reset(seed=seed)
        state = self.world.reset()
        return state, {"cell": self.grid.cell(state)}

    def step(self, action: Any) -> tuple[int, float, bool, bool, dict[str, Any]]:
        state, reward, terminated, truncated = self.world.step(int(action))
        return state, reward, terminated, truncated, {"cell": self.grid.cell(state)}

    def render(self) -> str | np.ndarray | None:
        if self.render_mode == "ansi":
            return self.world.text()
        if self.render_mode == "rgb_array":
            return self.world.image()
        return None


class ShallowTrials(gymnasium.Wrapper):
    """The first `episodes` episodes are shallow trials: the rules act, the agent watches.

    In a trial episode the action passed to `step` is ignored: the wrapper takes the rules'
    (`RulePolicy`, its random choices drawn from `np_random`), and a step that does not enter
    the goal earns `r_rule_step`. Every later episode passes through unchanged. The info of
    `reset` and `step` says ``shallow_trial`` (True in a trial episode) and, while a trial goes
    on, ``rule_action``: the action the rules take next, drawn as soon as the last step ends,
    so an agent that updates on the next action (SARSA) knows it. The info of `step` says
    ``action``, the action taken, from which any agent learns. `episodes` and `r_rule_step`
    default to the map's base configuration (Table I: 40 and 1 on map_a, 150 and 0.1 on map_b).
    """

    def __init__(
        self,
        env: gymnasium.Env,
        episodes: int | None = None,
        rules: str | Rule = "paper",
        r_rule_step: float | None = None,
    ) -> None:
        super().__init__(env)
        grid = env.unwrapped.grid
        base = _base(grid)
        self.episodes = base.ep_rule if episodes is None else episodes
        check_count("episodes", self.episodes, minimum=0, maximum=MAX_EPISODES)
        self.r_rule_step = PARAMETERS["r_rule_step"].check(
            base.r_rule_step if r_rule_step is None else r_rule_step
        )
        self.policy = RulePolicy(grid, rules)
        self.started = 0
        self.state = grid.start_state
        self.next_action = -1

    @property
    def in_trial(self) -> bool:
        """True while the current episode is a shallow trial."""
        return 0 < self.started <= self.episodes

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[int, dict[str, Any]]:
        state, info = self.env.reset(seed=seed, options=options)
        self.started += 1
        self.state = state
        if self.in_trial:
            self.policy.reset()
            self.next_action = self.policy(state, self.np_random)
            return state, {**info, "shallow_trial": True, "rule_action": self.next_action}
        return state, {**info, "shallow_trial": False}

    def step(self, action: Any) -> tuple[int, SupportsFloat, bool, bool, dict[str, Any]]:
        if not self.in_trial:
            state, reward, terminated, truncated, info = self.env.step(action)
            return state, reward, terminated, truncated, {
                **info, "shallow_trial": False, "action": int(action),
            }  # fmt: skip
        taken = self.next_action
        state, reward, terminated, truncated, info = self.env.step(taken)
        self.policy.observe(self.state, taken, state)
        self.state = state
        info = {**info, "shallow_trial": True, "action": taken}
        if not (terminated or truncated):
            self.next_action = self.policy(state, self.np_random)
            info["rule_action"] = self.next_action
        reward = reward if terminated else self.r_rule_step
        return state, reward, terminated, truncated, info


gymnasium.register(id=ENV_ID, entry_point="rsrl.gym:GridEnv")
