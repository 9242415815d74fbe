"""The grid as a Gymnasium environment: the checker, the card's semantics, the rule policy and
wrapper, and the proof that it is the engine's environment: Q-learning written against the
Gymnasium API alone replays the engine's episode table bit for bit."""

# ruff: noqa: E402 (the imports that need gymnasium follow its importorskip)

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

gym = pytest.importorskip("gymnasium")

from gymnasium.utils.env_checker import check_env

import rsrl.gym
from rsrl.execution.runs import Labels, episode_table, run_chunk
from rsrl.model.config import ConfigError
from rsrl.model.engine import rule_walk_lengths, run_fast
from rsrl.model.env import CELL_PIXELS, COLOURS, EpisodeOver, GridWorld, RulePolicy
from rsrl.model.grid import MapError, load_map, parse_map
from rsrl.model.learner import run_generator
from rsrl.model.reference import greedy_route_length
from rsrl.model.rulespec import resolve_rules
from rsrl.paper import STUDY

ROOM = "S....\n.....\n..#..\n.....\n....G\n"


def make(map_spec="map_a", **kwargs):
    return gym.make(rsrl.gym.ENV_ID, map=map_spec, **kwargs)


@pytest.mark.parametrize("map_spec", ["map_a", "map_b", ROOM])
def test_the_environment_passes_gymnasiums_checker_without_a_warning(map_spec):
    env = make(map_spec)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)
    assert env.observation_space == gym.spaces.Discrete(env.unwrapped.grid.n_states)
    assert env.action_space == gym.spaces.Discrete(4)


def test_map_is_a_bundled_name_a_file_or_text(tmp_path: Path):
    (tmp_path / "mine.txt").write_text(ROOM)
    for spec in (ROOM, str(tmp_path / "mine.txt")):
        grid = make(spec).unwrapped.grid
        assert (grid.width, grid.height, grid.start, grid.goal) == (5, 5, (0, 4), (4, 0))
    assert make("map_b").unwrapped.grid.shortest_path == load_map("map_b").shortest_path
    with pytest.raises(MapError, match="map_c"):
        make("map_c")
    with pytest.raises(MapError, match=r"<map text>:1:2: unknown character 'x'"):
        make("Sx\n.G\n")


def test_moves_rewards_termination_and_truncation_follow_the_card():
    env = make("S.G\n", r_goal=50.0, r_step=-2.0, max_steps=4)
    state, info = env.reset()
    assert (state, info) == (0, {"cell": (0, 0)})
    assert env.step(0) == (0, -2.0, False, False, {"cell": (0, 0)})  # up: off the grid, stays
    assert env.step(3) == (1, -2.0, False, False, {"cell": (1, 0)})
    assert env.step(3) == (2, 50.0, True, False, {"cell": (2, 0)})  # enters the goal
    env.reset()
    outcomes = [env.step(2)[1:4] for _ in range(4)]  # left, blocked, four times
    assert outcomes == [(-2.0, False, False)] * 3 + [(-2.0, False, True)]


def test_a_step_that_enters_the_goal_at_the_cap_is_terminated_not_truncated():
    env = make("S.G\n", max_steps=2)
    env.reset()
    env.step(3)
    assert env.step(3)[2:4] == (True, False)


def test_the_defaults_are_the_maps_base_configuration():
    world = make("map_b").unwrapped.world
    base = STUDY.base_config("map_b")
    assert (world.r_goal, world.r_step, world.max_steps) == (
        base.r_goal, base.r_learn_step, base.max_steps,
    )  # fmt: skip
    wrapped = rsrl.gym.ShallowTrials(make("map_b"))
    assert (wrapped.episodes, wrapped.r_rule_step) == (150, 0.1)


def test_bad_arguments_and_steps_are_refused_naming_what_is_allowed():
    with pytest.raises(ConfigError, match="max_steps = 0 is out of range"):
        make(max_steps=0)
    with pytest.raises(ValueError, match="render_mode = 'human' is unknown; allowed: None, ansi"):
        rsrl.gym.GridEnv(render_mode="human")
    with pytest.raises(ConfigError, match="episodes = -1 is out of range"):
        rsrl.gym.ShallowTrials(make(), episodes=-1)
    world = GridWorld(parse_map("SG\n"))
    with pytest.raises(EpisodeOver):
        world.step(3)
    world.reset()
    with pytest.raises(ValueError, match="action = 4 is not an action; allowed: 0 up"):
        world.step(4)
    world.step(3)
    with pytest.raises(EpisodeOver, match="reset first"):
        world.step(3)


def test_render_as_text_and_as_an_rgb_picture():
    text = make("S.#\n..G\n", render_mode="ansi")
    text.reset()
    assert text.render() == "@.#\n..G\n"
    text.step(1)  # down
    assert text.render() == "S.#\n@.G\n"
    picture = make("S.#\n..G\n", render_mode="rgb_array")
    picture.reset()
    picture.step(3)
    image = picture.render()
    assert image.shape == (32, 48, 3) and image.dtype == np.uint8
    cell = CELL_PIXELS
    assert tuple(image[0, 0]) == COLOURS["start"]  # the start, top left: the agent left it
    assert tuple(image[0, 2 * cell]) == COLOURS["obstacle"]
    assert tuple(image[cell, 2 * cell]) == COLOURS["goal"]
    assert tuple(image[cell, 0]) == COLOURS["free"]
    assert tuple(image[cell // 2, cell + cell // 2]) == COLOURS["agent"]  # the middle of (1, 1)
    assert tuple(image[0, cell]) == COLOURS["free"]  # the agent fills the middle of its cell
    quiet = make()
    quiet.reset()
    assert quiet.render() is None


def test_reset_seed_makes_the_rules_draws_repeat_and_another_seed_changes_them():
    def trial_actions(seed):
        env = rsrl.gym.ShallowTrials(make(ROOM), episodes=1, rules="paper")
        _, info = env.reset(seed=seed)
        actions = []
        done = False
        while not done:
            _, _, terminated, truncated, info = env.step(0)
            actions.append(info["action"])
            done = terminated or truncated
        return actions

    runs = {seed: trial_actions(seed) for seed in range(6)}
    assert trial_actions(3) == runs[3]
    assert len({tuple(a) for a in runs.values()}) > 1


@pytest.mark.parametrize("spec", ["paper", "wall-follow", "tabu"])
def test_the_rule_policy_walks_as_the_compiled_rule_walks(spec):
    grid = load_map("map_b")
    policy = RulePolicy(grid, spec)
    rng = run_generator(1, 0)
    cap = 100 * grid.shortest_path
    lengths = []
    for _ in range(5):
        policy.reset()
        state, steps = grid.start_state, 0
        while state != grid.goal_state and steps <= cap:
            action = policy(state, rng)
            following = int(grid.next_state[state, action])
            policy.observe(state, action, following)
            state, steps = following, steps + 1
        lengths.append(steps)
    expected = rule_walk_lengths(grid, run_generator(1, 0), 5, rules=resolve_rules(spec))
    assert lengths == list(expected)


def test_the_wrapper_gives_the_rules_actions_and_rewards_for_k_episodes_then_steps_aside():
    env = rsrl.gym.ShallowTrials(make("S.G\n"), episodes=2, r_rule_step=0.5)
    for _ in range(2):
        _, info = env.reset()
        assert info == {"cell": (0, 0), "shallow_trial": True, "rule_action": 3}  # dead end
        # Whatever the agent asks (up), the rules move right; rule step reward, then the goal.
        assert env.step(0) == (1, 0.5, False, False, {
            "cell": (1, 0), "shallow_trial": True, "action": 3, "rule_action": 3,
        })  # fmt: skip
        assert env.step(0) == (2, 1000.0, True, False, {
            "cell": (2, 0), "shallow_trial": True, "action": 3,
        })  # fmt: skip
    _, info = env.reset()
    assert info == {"cell": (0, 0), "shallow_trial": False}
    assert env.step(0) == (0, -1.0, False, False, {
        "cell": (0, 0), "shallow_trial": False, "action": 0,
    })  # fmt: skip


def pick(options, rng):
    """One of `options`: the only one, or options[floor(u·k)] for one draw u (rsrl's rule)."""
    return options[0] if len(options) == 1 else options[min(int(rng.random() * len(options)),
                                                            len(options) - 1)]  # fmt: skip


def q_learning_on_gymnasium(env, alpha, epsilon, gamma, n_episodes, rng):
    """Q-learning as the reference loop writes it, on the Gymnasium API alone: the wrapped
    environment, its info, and the run's random stream (the rules draw from it too)."""
    env.np_random = rng
    n_actions = env.action_space.n
    q = np.zeros((env.observation_space.n, n_actions))
    rows = []
    for _ in range(n_episodes):
        state, info = env.reset()
        steps, total, done = 0, 0.0, False
        while not done:
            if info["shallow_trial"]:
                action = info["rule_action"]
            elif rng.random() < epsilon:
                action = pick(range(n_actions), rng)
            else:
                best = max(q[state])
                action = pick([a for a in range(n_actions) if q[state, a] == best], rng)
            following, reward, terminated, truncated, info = env.step(action)
            assert info["action"] == action
            future = 0.0 if terminated else max(q[following])
            q[state, action] = (1.0 - alpha) * q[state, action] + alpha * (reward + gamma * future)
            steps, total, state, done = (
                steps + 1,
                total + reward,
                following,
                terminated or truncated,
            )
        rows.append((steps, total, terminated, truncated))
    return rows, q


def engine_run(grid, config, episodes, seed):
    return run_fast(grid, config, episodes, run_generator(5, seed), resolve_rules(config.rules))


CASES = [("map_a", "rsrl", "paper"), ("map_b", "rsrl", "paper"), ("map_b", "rsrl", "wall-follow"),
         ("map_a", "rsrl", "tabu"), ("map_a", "qlearning", "paper")]  # fmt: skip


@pytest.mark.parametrize("case", CASES, ids=lambda case: "/".join(case))
def test_q_learning_on_the_gymnasium_api_replays_the_engines_episode_table(case):
    name, method, rules = case
    grid = load_map(name)
    config = STUDY.base_config(name, method).with_changes(rules=rules, max_steps=1500)
    if method == "rsrl":
        config = config.with_changes(ep_rule=12)
    episodes, seeds = 15, range(3)
    chunk = run_chunk(grid, config, seeds, episodes, root_seed=5)
    table = episode_table(grid, config, chunk, Labels("gym", f"gym/{name}/{method}"))
    for seed in seeds:
        env = rsrl.gym.ShallowTrials(
            make(name, max_steps=config.max_steps), episodes=config.ep_rule, rules=rules,
            r_rule_step=config.r_rule_step,
        )  # fmt: skip
        rows, q = q_learning_on_gymnasium(
            env, config.alpha, config.epsilon, config.gamma, config.ep_rule + episodes,
            run_generator(5, seed),
        )  # fmt: skip
        ours = pd.DataFrame(rows, columns=["steps", "return", "reached_goal", "truncated"])
        engine = table[table["seed"] == seed][list(ours.columns)].reset_index(drop=True)
        pd.testing.assert_frame_equal(ours, engine, check_exact=True, check_dtype=False)
        np.testing.assert_array_equal(q, engine_run(grid, config, episodes, seed).q)
        assert chunk.route_length[seed] == greedy_route_length(grid, q)


def test_the_readme_agent_example_runs():
    readme = (Path(__file__).parents[1] / "README.md").read_text()
    section = readme.split("## Other learners, and your own agent", 1)[1]
    block = section.split("```python", 1)[1].split("```", 1)[0]
    namespace: dict = {}
    exec(compile(block.replace("range(400)", "range(3)"), "README.md", "exec"), namespace)
    env = namespace["env"]
    assert env.started == 3 and env.in_trial  # three of map_b's 150 shallow trials
    assert (namespace["q"] != 0).any()
