"""The plain-Python loop of the paper's Algorithm 3: the readable statement of the semantics.

Semantics (docs/semantics.md), shared exactly by the fast engine in `rsrl.model.engine`:

* Every episode starts at the start cell with ``prev = -1``. Each step the agent picks an
  action, moves (a move into an obstacle or off the grid leaves it in place and is still a
  step), is rewarded and updates
  ``Q(s,a) <- (1-α)·Q(s,a) + α·(r + γ·max_a' Q(s',a'))`` with the max taken as 0 when `s'` is
  the goal (terminal).
* The step that enters the goal earns `r_goal` and ends the episode; every other step earns the
  phase's step reward. After `max_steps` steps the episode is truncated; its last update still
  bootstraps.
* Shallow trials (the first `ep_rule` episodes): actions come from the rules, step reward
  `r_rule_step`. Learning episodes: ε-greedy on Q, step reward `r_learn_step`.
* ε-greedy draws ``u = rng.random()`` every step; if ``u < ε`` a uniformly random action
  (blocked ones included), otherwise a greedy one, ties broken uniformly at random. Every choice
  among ``k > 1`` candidates draws one more double (see `rsrl.model.rules.choose`).
* Rules that keep episode memory are reset at each shallow trial's start and told every step
  (see `rsrl.model.rules`); each run works on its own copy of them.
* The baselines differ only in the trial policy or the initial Q-table: random-trials takes
  uniformly random actions (blocked ones included, one draw each) in its `ep_rule` trials;
  heuristic-init and optimistic-init start from `initial_q` (every other method from zeros).
* After the last episode, `route_length` is the length of the greedy route of the final Q from
  the start (`greedy_route_length`), -1 when that route never reaches the goal.
* The learner (`config.learner`) sets the target of the update and what it draws (`backup`):
  Q-learning as above; SARSA bootstraps on ``Q(s',a')`` with `a'` the next action, chosen
  (rules or ε-greedy, drawing as they do) right after the move and before the update, also on
  the last step of a truncated episode, and taken on the next step; Expected SARSA on
  ``(1-ε)·max_a' Q(s',a') + ε·(Q(s',0) + Q(s',1) + Q(s',2) + Q(s',3))/4``, which draws
  nothing; Double Q-learning acts ε-greedily on ``A + B`` and after each move draws a coin
  ``u = rng.random()``: ``u < 0.5`` updates A towards ``r + γ·B(s', a*)``, else B towards
  ``r + γ·A(s', a*)``, `a*` a greedy action of the updated table in `s'`, ties broken
  uniformly (one draw when several); no `a*` is drawn when `s'` is the goal.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from rsrl.model.config import LearnerConfig
from rsrl.model.grid import Grid
from rsrl.model.learner import (
    NumericError,
    RuleError,
    RunResult,
    check_finite,
    initial_q,
    new_result,
    table_count,
    trial_rules,
    value_estimate,
)
from rsrl.model.rules import (
    ALL_ACTIONS,
    PAPER_RULES,
    Rule,
    choose,
    observe,
    private_copy,
    start_episode,
)


def greedy_route_length(grid: Grid, q: np.ndarray) -> int:
    """Steps of the greedy route of `q` from the start to the goal (ties: the first action).

    -1 when the route never gets there: it revisits a cell (a loop, or a blocked move) or has
    taken `grid.n_states` steps. The same route as `rsrl.execution.runs.greedy_path`.
    """
    state, seen = grid.start_state, {grid.start_state}
    steps = 0
    while state != grid.goal_state:
        if steps >= grid.n_states:
            return -1
        state = int(grid.next_state[state, int(np.argmax(q[state]))])
        steps += 1
        if state in seen:
            return -1
        seen.add(state)
    return steps


def epsilon_greedy(q_row: np.ndarray, epsilon: float, rng: np.random.Generator) -> int:
    """An ε-greedy action on one row of Q, drawing as the module docstring says."""
    if rng.random() < epsilon:
        return choose(ALL_ACTIONS, rng)
    return greedy_action(q_row, rng)


def greedy_action(q_row: np.ndarray, rng: np.random.Generator) -> int:
    """An action of largest value in `q_row`, ties broken uniformly (one draw when several)."""
    best = max(q_row)
    greedy = [a for a in ALL_ACTIONS if q_row[a] == best]
    if not greedy:  # NaN compares unequal to everything
        raise NumericError(f"a Q-value became {best}: the rewards overflow double precision")
    return choose(greedy, rng)


def rule_action(rules: Rule, grid: Grid, state: int, prev: int, rng: np.random.Generator) -> int:
    """The rules' action in `state`, refusing an answer that is not an action."""
    action = rules(grid, state, prev, rng)
    if action not in ALL_ACTIONS:
        raise RuleError(
            f"rules gave {action!r} in cell {grid.cell(state)}; "
            "allowed: 0 up, 1 down, 2 left, 3 right"
        )
    return int(action)


def run_episode(
    grid: Grid,
    config: LearnerConfig,
    q: np.ndarray,
    rng: np.random.Generator,
    rules: Rule | None,
    second: np.ndarray | None = None,
) -> tuple[int, float, bool, bool]:
    """One episode updating `q` in place; `rules` None means an ε-greedy learning episode.

    Double Q-learning updates `q` (its table A) and `second` (B). Returns (steps, return,
    reached_goal, truncated).
    """
    step_reward = config.r_rule_step if rules is not None else config.r_learn_step
    goal = grid.goal_state
    state, prev = grid.start_state, -1
    steps, total = 0, 0.0
    if rules is not None:
        start_episode(rules, grid)

    def act(state: int, prev: int) -> int:
        if rules is not None:
            return rule_action(rules, grid, state, prev, rng)
        values = q[state] if second is None else q[state] + second[state]
        return epsilon_greedy(values, config.epsilon, rng)

    action = act(state, prev)
    while True:
        following = int(grid.next_state[state, action])
        if rules is not None:
            observe(rules, state, action, following)
        steps += 1
        terminal = following == goal
        reward = config.r_goal if terminal else step_reward
        after = act(following, state) if config.learner == "sarsa" and not terminal else None
        table, future = backup(config, q, second, following, terminal, after, rng)
        table[state, action] = (1.0 - config.alpha) * table[state, action] + config.alpha * (
            reward + config.gamma * future
        )
        total += reward
        prev, state = state, following
        if terminal:
            return steps, total, True, False
        if steps >= config.max_steps:
            return steps, total, False, True
        action = act(state, prev) if after is None else after


def backup(
    config: LearnerConfig,
    q: np.ndarray,
    second: np.ndarray | None,
    following: int,
    terminal: bool,
    after: int | None,
    rng: np.random.Generator,
) -> tuple[np.ndarray, float]:
    """The table to update and the value of `following` in its target, by `config.learner`.

    `after` is SARSA's next action. The value is 0 when `following` is the goal (terminal).
    """
    if config.learner == "double-q":
        learn, judge = (q, second) if rng.random() < 0.5 else (second, q)
        return learn, 0.0 if terminal else judge[following, greedy_action(learn[following], rng)]
    if terminal:
        return q, 0.0
    row = q[following]
    if config.learner == "sarsa":
        return q, row[after]
    if config.learner == "expected-sarsa":
        epsilon = config.epsilon
        return q, (1.0 - epsilon) * max(row) + epsilon * (
            (((row[0] + row[1]) + row[2]) + row[3]) * 0.25
        )
    return q, max(row)


def run_reference(
    grid: Grid,
    config: LearnerConfig,
    episodes: int,
    rng: np.random.Generator,
    rules: Rule = PAPER_RULES,
) -> RunResult:
    """One run: `config.ep_rule` trials (with `rules` for rsrl), then `episodes` learning ones."""
    n_episodes = config.ep_rule + episodes
    result = new_result(n_episodes, initial_q(grid, config), table_count(config))
    rules = private_copy(trial_rules(config, rules))
    q, *second = result.tables
    for index in range(n_episodes):
        phase_rules = rules if index < config.ep_rule else None
        outcome = run_episode(grid, config, q, rng, phase_rules, *second)
        result.record(index, outcome)
    check_finite(result)
    q = value_estimate(result.tables)
    return replace(result, q=q, route_length=greedy_route_length(grid, q))
