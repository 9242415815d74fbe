"""The fast engine: the loop of `rsrl.model.reference` compiled with numba, equal to it exactly.

The compiled loop draws the same numbers from the same `numpy.random.Generator` (stepping a
copy of its PCG64 state itself, `rsrl.model.pcg64`, and giving it back), in the same order,
with the same arithmetic, so for one seed it returns the same per-episode steps, returns and
flags and the same final Q-table, bit for bit; the tests prove it.

Built-in rules run compiled, their episode memory in a scratch array (`new_memory`, a row per
rule of the chain) reset at each episode's start. A user's own rule runs in Python for the
shallow trials, after which the learning phase continues compiled on the same Q-table and
generator.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

import numba
import numpy as np

from rsrl.model.compiled import CACHE
from rsrl.model.config import LEARNERS, LearnerConfig
from rsrl.model.grid import Grid
from rsrl.model.learner import (
    RuleError,
    RunResult,
    check_finite,
    initial_q,
    new_result,
    table_count,
    trial_rules,
    value_estimate,
)
from rsrl.model.pcg64 import compiled_source, give_back, uniform
from rsrl.model.reference import rule_action, run_episode
from rsrl.model.rules import (
    PAPER_RULES,
    NoBacktrack,
    RandomMove,
    Rule,
    Tabu,
    TowardsGoal,
    WallFollow,
    as_chain,
    observe,
    private_copy,
    start_episode,
)
from rsrl.processes import signals_deferred

TOWARDS_GOAL = TowardsGoal.code
NO_BACKTRACK = NoBacktrack.code
WALL_FOLLOW = WallFollow.code
TABU = Tabu.code
RANDOM_MOVE = RandomMove.code
LEFT_OF = np.array([2, 3, 1, 0], dtype=np.int64)
RIGHT_OF = np.array([3, 2, 0, 1], dtype=np.int64)
BACK_OF = np.array([1, 0, 3, 2], dtype=np.int64)
LEARNER_CODES = {name: code for code, name in enumerate(LEARNERS)}
"""The code of each learner in the compiled loop."""
Q_LEARNING, SARSA, EXPECTED_SARSA, DOUBLE_Q = (LEARNER_CODES[name] for name in LEARNERS)
# Episode memory: one row of `memory` per rule of the chain. Wall-follow keeps
# (following 0/1, heading, hit distance) in its first three cells, tabu the visits per state.
FOLLOWING, HEADING, HIT_DISTANCE = 0, 1, 2


def new_memory(n_codes: int, n_states: int) -> np.ndarray:
    """The scratch array of a chain of `n_codes` compiled rules on a map of `n_states`."""
    return np.zeros((n_codes, n_states + 3), dtype=np.int64)


@numba.njit(cache=CACHE)
def _choose(k: int, rng: np.ndarray | np.random.Generator) -> int:
    """One of `k` options, uniformly, drawn from `rng` (`pcg64.compiled_source`: in the compiled
    loops, `rng` is what they draw from)."""
    if k == 1:
        return 0
    return min(int(uniform(rng) * k), k - 1)


@numba.njit(cache=CACHE)
def _goal_offsets(n_states, width, goal):
    """The goal's offsets (dx, dy) from each state, computed once (no division per step)."""
    goal_dx = np.empty(n_states, dtype=np.int64)
    goal_dy = np.empty(n_states, dtype=np.int64)
    for state in range(n_states):
        goal_dx[state] = goal % width - state % width
        goal_dy[state] = goal // width - state // width
    return goal_dx, goal_dy


@numba.njit(cache=CACHE, inline="always")
def _goalward(next_state, dx, dy, state, rng):
    """As `rsrl.model.rules._goalward` for the goal at (dx, dy) from `state`: a free goal-ward move
    or -1, and the preferred move."""
    x_move = 3 if dx > 0 else 2
    y_move = 0 if dy > 0 else 1
    if abs(dx) > abs(dy):
        preferred, other, other_is_goalward = x_move, y_move, dy != 0
    else:
        preferred, other, other_is_goalward = y_move, x_move, dx != 0
    preferred_free = next_state[state, preferred] != state
    other_free = other_is_goalward and next_state[state, other] != state
    if abs(dx) == abs(dy) and preferred_free and other_free:
        return (y_move if _choose(2, rng) == 0 else x_move), preferred
    if preferred_free:
        return preferred, preferred
    return (other if other_free else -1), preferred


@numba.njit(cache=CACHE, inline="always")
def _wall_follow(next_state, goal_dx, goal_dy, state, rng, memory, row):
    """As `rsrl.model.rules.WallFollow`, its memory in `memory[row]` (FOLLOWING, HEADING,
    HIT_DISTANCE).

    Rows are indexed in place, not sliced: a slice would count references at every step."""
    dx = goal_dx[state]
    dy = goal_dy[state]
    distance = abs(dx) + abs(dy)
    if memory[row, FOLLOWING] == 1 and distance < memory[row, HIT_DISTANCE]:
        memory[row, FOLLOWING] = 0
    if memory[row, FOLLOWING] == 0:
        move, preferred = _goalward(next_state, dx, dy, state, rng)
        if move >= 0:
            return move
        memory[row, FOLLOWING] = 1
        memory[row, HIT_DISTANCE] = distance
        memory[row, HEADING] = RIGHT_OF[preferred]
    heading = memory[row, HEADING]
    for turn in (LEFT_OF[heading], heading, RIGHT_OF[heading], BACK_OF[heading]):
        if next_state[state, turn] != state:
            memory[row, HEADING] = turn
            return turn
    return -1


@numba.njit(cache=CACHE, inline="always")
def _tabu(next_state, goal_dx, goal_dy, state, rng, memory, row, options):
    """As `rsrl.model.rules.Tabu`, in one pass: candidates with the least (visits, distance); the
    visits in `memory[row]`."""
    n_options = 0
    fewest = 0
    nearest = 0
    for a in range(4):
        following = next_state[state, a]
        if following == state:
            continue
        count = memory[row, following]
        distance = abs(goal_dx[following]) + abs(goal_dy[following])
        if n_options == 0 or count < fewest or (count == fewest and distance < nearest):
            fewest, nearest = count, distance
            options[0] = a
            n_options = 1
        elif count == fewest and distance == nearest:
            options[n_options] = a
            n_options += 1
    if n_options == 0:
        return -1
    return options[_choose(n_options, rng)]


@numba.njit(cache=CACHE, inline="always")
def _rule_action(
    codes, next_state, blocked_count, goal_dx, goal_dy, state, prev, rng, memory, options,
    stateful,
):  # fmt: skip
    """The chain's action in `state`, or -1; `options` is a scratch array of 4, `goal_dx` and
    `goal_dy` the goal's offsets from each state (`_goal_offsets`).

    `stateful` is a constant of the compiled caller (`_episodes_loop`, `_walks_loop`): False
    leaves out wall-follow and tabu, the rules with episode memory, for chains without them."""
    for i in range(len(codes)):
        code = codes[i]
        if code == TOWARDS_GOAL:
            if blocked_count[state] != 0:
                continue
            dx = goal_dx[state]
            dy = goal_dy[state]
            x_move = 3 if dx > 0 else 2
            y_move = 0 if dy > 0 else 1
            if abs(dx) > abs(dy):
                return x_move
            if abs(dy) > abs(dx):
                return y_move
            return y_move if _choose(2, rng) == 0 else x_move
        if code == NO_BACKTRACK:
            n_free = 0
            only = -1
            for a in range(4):
                if next_state[state, a] != state:
                    n_free += 1
                    only = a
            if n_free == 1:
                return only
            n_options = 0
            for a in range(4):
                following = next_state[state, a]
                if following != state and following != prev:
                    options[n_options] = a
                    n_options += 1
            if n_options > 0:
                return options[_choose(n_options, rng)]
        if stateful:
            if code == WALL_FOLLOW:
                action = _wall_follow(next_state, goal_dx, goal_dy, state, rng, memory, i)
                if action >= 0:
                    return action
            if code == TABU:
                action = _tabu(next_state, goal_dx, goal_dy, state, rng, memory, i, options)
                if action >= 0:
                    return action
        if code == RANDOM_MOVE:
            return _choose(4, rng)
    return -1


@numba.njit(cache=CACHE)
def _start_episode(codes, memory, start):
    """Reset the episode memory of each rule of the chain (as their `reset` methods do)."""
    for i in range(len(codes)):
        if codes[i] == WALL_FOLLOW:
            memory[i, FOLLOWING] = 0
        elif codes[i] == TABU:
            memory[i, :] = 0
            memory[i, start] = 1


@numba.njit(cache=CACHE)
def _observe(codes, memory, following):
    """Tell each rule of the chain the step just taken (as their `observe` methods do)."""
    for i in range(len(codes)):
        if codes[i] == TABU:
            memory[i, following] += 1


@numba.njit(cache=CACHE)
def _observes(codes):
    """True when a rule of the chain needs to be told each step (tabu)."""
    return (codes == TABU).any()


@numba.njit(cache=CACHE)
def _greedy_route_length(next_state, q, start, goal):
    """As `rsrl.model.reference.greedy_route_length`."""
    n_states = next_state.shape[0]
    seen = np.zeros(n_states, dtype=np.bool_)
    seen[start] = True
    state = start
    steps = 0
    while state != goal:
        if steps >= n_states:
            return -1
        best = 0
        for a in range(1, 4):
            if q[state, a] > q[state, best]:
                best = a
        state = next_state[state, best]
        steps += 1
        if seen[state]:
            return -1
        seen[state] = True
    return steps


@numba.njit(cache=CACHE, inline="always")
def _largest(q, state):
    return max(max(q[state, 0], q[state, 1]), max(q[state, 2], q[state, 3]))


@numba.njit(cache=CACHE, inline="always")
def _update(q, state, action, alpha, reward, gamma, future):
    """The update of eq. 2 towards ``reward + gamma * future``, the same in every learner."""
    q[state, action] = (1.0 - alpha) * q[state, action] + alpha * (reward + gamma * future)


@numba.njit(cache=CACHE, inline="always")
def _greedy_of(v0, v1, v2, v3, rng):
    """As `rsrl.model.reference.greedy_action` on the values (v0, v1, v2, v3): the one best
    action, else the tied ones' `_choose` pick in action order; 0 for a NaN row (the run then
    fails its finiteness check). No scratch array: a store and reload per step costs more."""
    best = max(max(v0, v1), max(v2, v3))
    n_ties = (v0 == best) + (v1 == best) + (v2 == best) + (v3 == best)
    if n_ties == 1:
        return 0 if v0 == best else 1 if v1 == best else 2 if v2 == best else 3
    if n_ties == 0:
        return 0
    pick = _choose(n_ties, rng)
    for action, value in enumerate((v0, v1, v2, v3)):
        if value == best:
            if pick == 0:
                return action
            pick -= 1
    return 3


@numba.njit(cache=CACHE, inline="always")
def _greedy(tables, k, state, rng):
    """A greedy action on ``tables[k, state]``."""
    return _greedy_of(
        tables[k, state, 0], tables[k, state, 1], tables[k, state, 2], tables[k, state, 3], rng
    )


@numba.njit(cache=CACHE, inline="always")
def _greedy_on_sum(a, b, state, rng):
    """A greedy action on ``a[state] + b[state]``, Double Q-learning's acting values."""
    return _greedy_of(
        a[state, 0] + b[state, 0], a[state, 1] + b[state, 1], a[state, 2] + b[state, 2],
        a[state, 3] + b[state, 3], rng,
    )  # fmt: skip


def _episodes_loop(stateful: bool) -> Callable[..., int]:
    """The compiled episode loop for chains with (`stateful`) or without wall-follow and tabu.

    Compiled apart because the code of those two rules, even where it never runs, slows every
    rule step of the others: the paper's chain stepped at about 18 M steps/s in a loop that
    holds them and about twice that in one without (the branch on the constant compiles away).
    Learning steps are the same in both.
    """

    @numba.njit(cache=CACHE)
    def run_episodes(
        next_state, blocked_count, width, start, goal, codes, learner,
        first, last, ep_rule, alpha, epsilon, gamma, r_goal, r_rule_step, r_learn_step, max_steps,
        rng, memory, tables, steps_out, returns_out, reached_out, truncated_out,
    ):  # fmt: skip
        """Episodes `first` to `last - 1` (index < ep_rule: shallow trial); -1, or a rule-less
        state.

        `rng` is what the draws come from (`pcg64.compiled_source`). `learner` is a code of
        `LEARNER_CODES`; `tables` holds its Q-table, or Double Q-learning's A and B (the coin
        picks the index of the table to update: no branch on which). The action is chosen in
        one place, at the top of the step (the rules inlined more than once make the loop
        several times slower): SARSA's update therefore waits
        (`pending`) until the next action has been drawn, before anything else changes Q, so its
        draws and arithmetic are the reference's; after the last step of a truncated episode the
        loop turns once more only to draw that action and update.
        """
        goal_dx, goal_dy = _goal_offsets(next_state.shape[0], width, goal)
        observing = _observes(codes)
        double = learner == DOUBLE_Q
        q = tables[0]
        q2 = tables[tables.shape[0] - 1]
        options = np.empty(4, dtype=np.int64)
        for index in range(first, last):
            shallow = index < ep_rule
            step_reward = r_rule_step if shallow else r_learn_step
            state = start
            prev = -1
            steps = 0
            total = 0.0
            pending = False
            last_state = 0
            last_action = 0
            last_reward = 0.0
            if shallow:
                _start_episode(codes, memory, start)
            while True:
                if shallow:
                    action = _rule_action(
                        codes, next_state, blocked_count, goal_dx, goal_dy, state, prev, rng,
                        memory, options, stateful,
                    )  # fmt: skip
                    if action < 0:
                        return state
                elif uniform(rng) < epsilon:
                    action = _choose(4, rng)
                elif double:
                    action = _greedy_on_sum(q, q2, state, rng)
                else:
                    action = _greedy(tables, 0, state, rng)
                if pending:  # SARSA: the update of the step before, on the action just drawn
                    _update(q, last_state, last_action, alpha, last_reward, gamma, q[state, action])
                    pending = False
                    if steps >= max_steps:
                        break
                following = next_state[state, action]
                if shallow and observing:
                    _observe(codes, memory, following)
                steps += 1
                terminal = following == goal
                reward = r_goal if terminal else step_reward
                if double:
                    k = 0 if uniform(rng) < 0.5 else 1
                    future = 0.0
                    if not terminal:
                        future = tables[1 - k, following, _greedy(tables, k, following, rng)]
                    tables[k, state, action] = (1.0 - alpha) * tables[k, state, action] + alpha * (
                        reward + gamma * future
                    )
                elif terminal:
                    _update(q, state, action, alpha, reward, gamma, 0.0)
                elif learner == SARSA:
                    pending = True
                    last_state = state
                    last_action = action
                    last_reward = reward
                elif learner == EXPECTED_SARSA:
                    future = (1.0 - epsilon) * _largest(q, following) + epsilon * (
                        (((q[following, 0] + q[following, 1]) + q[following, 2]) + q[following, 3])
                        * 0.25
                    )
                    _update(q, state, action, alpha, reward, gamma, future)
                else:
                    _update(q, state, action, alpha, reward, gamma, _largest(q, following))
                total += reward
                prev = state
                state = following
                if terminal or (steps >= max_steps and not pending):
                    break
            steps_out[index] = steps
            returns_out[index] = total
            reached_out[index] = terminal
            truncated_out[index] = not terminal
        return -1

    return run_episodes


_EPISODE_LOOPS = {stateful: _episodes_loop(stateful) for stateful in (False, True)}
"""The episode loop by whether the chain has wall-follow or tabu (`chain_keeps_memory`)."""


def _walks_loop(stateful: bool) -> Callable[..., tuple[np.ndarray, int]]:
    """The compiled rule-walk loop for chains with (`stateful`) or without wall-follow and tabu
    (see `_episodes_loop`)."""

    @numba.njit(cache=CACHE)
    def rule_walks(
        next_state, blocked_count, width, start, goal, codes, n_walks, max_steps, rng, memory
    ):  # fmt: skip
        """Steps of `n_walks` rule-only walks, `max_steps + 1` if unfinished; and a failing
        state."""
        goal_dx, goal_dy = _goal_offsets(next_state.shape[0], width, goal)
        lengths = np.empty(n_walks, dtype=np.int64)
        options = np.empty(4, dtype=np.int64)
        for walk in range(n_walks):
            state = start
            prev = -1
            steps = 0
            _start_episode(codes, memory, start)
            while state != goal and steps <= max_steps:
                action = _rule_action(
                    codes, next_state, blocked_count, goal_dx, goal_dy, state, prev, rng, memory,
                    options, stateful,
                )  # fmt: skip
                if action < 0:
                    return lengths, state
                prev = state
                state = next_state[state, action]
                _observe(codes, memory, state)
                steps += 1
            lengths[walk] = steps
        return lengths, -1

    return rule_walks


_WALK_LOOPS = {stateful: _walks_loop(stateful) for stateful in (False, True)}
"""The rule-walk loop by whether the chain has wall-follow or tabu (`chain_keeps_memory`)."""


def chain_keeps_memory(codes: tuple[int, ...]) -> bool:
    """Whether a chain of built-in rule `codes` has wall-follow or tabu, which keep memory over an
    episode: which of the compiled loops runs it."""
    return WALL_FOLLOW in codes or TABU in codes


_COMPILED_FOR: set[tuple[object, ...]] = set()
"""The loops and argument types `_EPISODE_LOOPS` have been called with in this process. numba
compiles (or loads from its cache) on the first call with each; a later call runs the machine code
and needs no `signals_deferred`, whose six signal calls cost about a quarter of a
millisecond, a sixth of a short run."""


def _argument_types(arguments: tuple[object, ...]) -> tuple[object, ...]:
    """What numba's choice of compiled code depends on: each array's dtype, dimensions and
    layout, each other value's type."""
    return tuple(
        (a.dtype, a.ndim, a.flags.c_contiguous) if isinstance(a, np.ndarray) else type(a)
        for a in arguments
    )


def run_fast(
    grid: Grid,
    config: LearnerConfig,
    episodes: int,
    rng: np.random.Generator,
    rules: Rule = PAPER_RULES,
) -> RunResult:
    """One run, as `rsrl.model.reference.run_reference`, on the compiled loop."""
    n_episodes = config.ep_rule + episodes
    result = new_result(n_episodes, initial_q(grid, config), table_count(config))
    rules = trial_rules(config, rules)
    codes = as_chain(rules).codes()
    first = 0
    if codes is None:
        rules = private_copy(rules)
        q, *second = result.tables
        for index in range(config.ep_rule):
            result.record(index, run_episode(grid, config, q, rng, rules, *second))
        first, codes = config.ep_rule, ()
    source = compiled_source(rng)
    arguments = (
        grid.next_state, grid.blocked_count, grid.width, grid.start_state, grid.goal_state,
        np.asarray(codes, dtype=np.int64), LEARNER_CODES[config.learner], first, n_episodes,
        config.ep_rule, config.alpha, config.epsilon, config.gamma, config.r_goal,
        config.r_rule_step, config.r_learn_step, config.max_steps, source,
        new_memory(len(codes), grid.n_states), result.tables, result.steps, result.returns,
        result.reached_goal, result.truncated,
    )  # fmt: skip
    stateful = chain_keeps_memory(codes)
    run_episodes = _EPISODE_LOOPS[stateful]
    types = (stateful, *_argument_types(arguments))
    if types in _COMPILED_FOR:
        failed_state = run_episodes(*arguments)
    else:
        with signals_deferred():  # this call compiles or loads the code: see `signals_deferred`
            failed_state = run_episodes(*arguments)
        _COMPILED_FOR.add(types)
    give_back(rng, source)
    if failed_state >= 0:
        _no_rule_applies(grid, failed_state)
    check_finite(result)
    q = value_estimate(result.tables)
    route = _greedy_route_length(grid.next_state, q, grid.start_state, grid.goal_state)
    return replace(result, q=q, route_length=int(route))


def rule_walk_lengths(
    grid: Grid,
    rng: np.random.Generator,
    n_walks: int = 1000,
    max_steps: int | None = None,
    rules: Rule = PAPER_RULES,
) -> np.ndarray:
    """Steps that rule-only walks (no learning) take from start to goal.

    A walk still short of the goal after `max_steps` (default 100·L*) counts as
    ``max_steps + 1``. These are the map statistics of docs/semantics.md.
    """
    cap = 100 * grid.shortest_path if max_steps is None else max_steps
    codes = as_chain(rules).codes()
    if codes is None:
        return _python_walks(grid, rng, n_walks, cap, rules)
    source = compiled_source(rng)
    with signals_deferred():  # the first call compiles: see `signals_deferred`
        lengths, failed_state = _WALK_LOOPS[chain_keeps_memory(codes)](
            grid.next_state, grid.blocked_count, grid.width, grid.start_state, grid.goal_state,
            np.asarray(codes, dtype=np.int64), n_walks, cap, source,
            new_memory(len(codes), grid.n_states),
        )  # fmt: skip
    give_back(rng, source)
    if failed_state >= 0:
        _no_rule_applies(grid, failed_state)
    return lengths


def _python_walks(
    grid: Grid, rng: np.random.Generator, n_walks: int, cap: int, rules: Rule
) -> np.ndarray:
    rules = private_copy(rules)
    lengths = np.empty(n_walks, dtype=np.int64)
    for walk in range(n_walks):
        state, prev, steps = grid.start_state, -1, 0
        start_episode(rules, grid)
        while state != grid.goal_state and steps <= cap:
            action = rule_action(rules, grid, state, prev, rng)
            prev, state = state, int(grid.next_state[state, action])
            observe(rules, prev, action, state)
            steps += 1
        lengths[walk] = steps
    return lengths


def _no_rule_applies(grid: Grid, state: int) -> None:
    raise RuleError(f"no rule gives an action in cell {grid.cell(state)}")
