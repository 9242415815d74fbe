"""The fast engine equals the reference exactly, and both equal an independent implementation."""

from __future__ import annotations

import contextlib

import independent
import numpy as np
import pytest
from conftest import TINY_MAPS
from hypothesis import given, settings
from hypothesis import strategies as st

from rsrl.execution.runs import greedy_path
from rsrl.model import engine
from rsrl.model.config import LEARNERS, RULE_PHASE_METHODS, LearnerConfig
from rsrl.model.engine import rule_walk_lengths, run_fast
from rsrl.model.families import MapFamily, generate
from rsrl.model.grid import MapError, load_map, parse_map
from rsrl.model.learner import RuleError, run_generator
from rsrl.model.mapstats import walk_lengths
from rsrl.model.reference import run_reference
from rsrl.model.rules import DOWN, PAPER_RULES, RuleChain
from rsrl.model.rulespec import resolve_rules
from rsrl.paper import STUDY

FIELDS = ("steps", "returns", "reached_goal", "truncated", "q", "tables", "route_length")


def assert_identical(a, b):
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


METHOD_CASES = [
    ("rsrl", "wall-follow"),
    ("rsrl", "tabu"),
    ("random-trials", "paper"),
    ("heuristic-init", "paper"),
    ("optimistic-init", "paper"),
]


def method_config(method, rules, ep_rule, **changes):
    trials = method in RULE_PHASE_METHODS
    return LearnerConfig(method=method, rules=rules, ep_rule=ep_rule if trials else 0, **changes)


CONFIGS = [
    LearnerConfig(alpha=0.6, epsilon=0.01, ep_rule=5),
    LearnerConfig(alpha=0.3, epsilon=0.3, ep_rule=3, r_rule_step=0.1, gamma=0.8),
    LearnerConfig(method="qlearning", alpha=0.9, epsilon=0.05, ep_rule=0),
    LearnerConfig(method="qlearning", alpha=0.5, epsilon=1.0, ep_rule=0, max_steps=7),
]


@pytest.mark.parametrize("config", CONFIGS, ids=range(len(CONFIGS)))
def test_engine_equals_reference_on_tiny_maps(tiny_grid, config):
    for run in range(3):
        expected = run_reference(tiny_grid, config, 30, run_generator(7, run))
        actual = run_fast(tiny_grid, config, 30, run_generator(7, run))
        assert_identical(actual, expected)


def route_of_greedy_path(grid, q):
    path = greedy_path(grid, q)
    return len(path) - 1 if path[-1] == grid.goal else -1


@pytest.mark.parametrize("case", METHOD_CASES, ids=lambda case: "/".join(case))
def test_methods_and_memory_rules_compiled_equal_reference_on_tiny_maps(tiny_grid, case):
    for run in range(2):
        config = method_config(*case, ep_rule=4, epsilon=0.1, max_steps=200)
        rule = resolve_rules(config.rules)
        expected = run_reference(tiny_grid, config, 20, run_generator(5, run), rule)
        actual = run_fast(tiny_grid, config, 20, run_generator(5, run), rule)
        assert_identical(actual, expected)
        assert actual.route_length == route_of_greedy_path(tiny_grid, actual.q)


PAPER_CASES = [("rsrl", "paper"), ("qlearning", "paper")]
LEARNER_CASES = [(learner, *case) for learner in LEARNERS for case in PAPER_CASES + METHOD_CASES]
"""Every learner with every rule phase (the paper's rules, the memory rules, random trials)
and none, and from every initial Q."""
GENERATED = {
    family: generate(MapFamily(family, count=1, seed=3, walks=100))[0]
    for family in ("blocks", "pockets")
}
"""One map of each random family (22 x 22, as the beyond study draws them)."""


def bundled_or_generated(name):
    return GENERATED[name] if name in GENERATED else load_map(name)


@pytest.mark.parametrize("name", ["map_a", "map_b", *GENERATED])
@pytest.mark.parametrize("case", LEARNER_CASES, ids=lambda case: "/".join(case))
def test_engine_equals_reference_on_the_bundled_and_generated_maps(name, case):
    grid = bundled_or_generated(name)
    learner, method, rules = case
    config = STUDY.base_config(grid.name, method).with_changes(
        max_steps=3000, rules=rules, learner=learner
    )
    if method in RULE_PHASE_METHODS:
        config = config.with_changes(ep_rule=10)
    rule = resolve_rules(rules)
    expected = run_reference(grid, config, 25, run_generator(11, 0), rule)
    actual = run_fast(grid, config, 25, run_generator(11, 0), rule)
    assert_identical(actual, expected)
    assert actual.tables.shape == (2 if learner == "double-q" else 1, grid.n_states, 4)
    assert (actual.steps[actual.truncated] == config.max_steps).all()
    assert (actual.steps[~actual.truncated] <= config.max_steps).all()
    assert actual.route_length == route_of_greedy_path(grid, actual.q)
    assert actual.route_length == -1 or actual.route_length >= grid.shortest_path


def test_heuristic_init_learns_the_shortest_route_of_map_a_at_once():
    grid = load_map("map_a")
    config = STUDY.base_config("map_a", "heuristic-init")
    routes = [run_fast(grid, config, 20, run_generator(0, i)).route_length for i in range(5)]
    assert routes == [grid.shortest_path] * 5


def test_engine_leaves_the_generator_where_the_reference_does():
    grid = parse_map(TINY_MAPS["detour"])
    config = LearnerConfig(ep_rule=4, epsilon=0.2)
    a, b = run_generator(3, 0), run_generator(3, 0)
    run_reference(grid, config, 10, a)
    run_fast(grid, config, 10, b)
    assert a.random() == b.random()


def test_a_user_rule_runs_in_python_then_the_learning_phase_compiled():
    def down_first(grid, state, prev, rng):
        return DOWN if grid.next_state[state, DOWN] != state else None

    rules = RuleChain((down_first, *PAPER_RULES.rules))
    grid = parse_map(TINY_MAPS["room"])
    config = LearnerConfig(ep_rule=6, epsilon=0.1)
    expected = run_reference(grid, config, 20, run_generator(0, 1), rules=rules)
    actual = run_fast(grid, config, 20, run_generator(0, 1), rules=rules)
    assert_identical(actual, expected)
    paper = run_fast(grid, config, 20, run_generator(0, 1))
    assert not np.array_equal(paper.q, actual.q)


def test_a_rule_with_no_answer_is_an_error_in_the_engine_too():
    grid = parse_map(TINY_MAPS["room"])
    with pytest.raises(RuleError):
        run_fast(grid, LearnerConfig(ep_rule=1), 0, run_generator(0, 0), rules=lambda *_: None)


def test_same_seed_same_run_other_seed_other_run():
    grid = load_map("map_a")
    config = STUDY.base_config("map_a")
    first = run_fast(grid, config, 50, run_generator(0, 4))
    again = run_fast(grid, config, 50, run_generator(0, 4))
    other = run_fast(grid, config, 50, run_generator(0, 5))
    assert_identical(first, again)
    assert not np.array_equal(first.steps, other.steps)


def test_rule_walks_compiled_equal_rule_walks_in_python():
    grid = load_map("map_b")

    def rule1_then_rule2(grid, state, prev, rng):  # the paper's rules as user code
        return PAPER_RULES(grid, state, prev, rng)

    compiled = rule_walk_lengths(grid, run_generator(1, 0), n_walks=40)
    python = rule_walk_lengths(grid, run_generator(1, 0), n_walks=40, rules=rule1_then_rule2)
    np.testing.assert_array_equal(compiled, python)
    assert (compiled >= grid.shortest_path).all()


def test_unfinished_rule_walks_count_as_cap_plus_one():
    grid = load_map("map_b")
    lengths = rule_walk_lengths(grid, run_generator(0, 0), n_walks=20, max_steps=5)
    assert (lengths == 6).all()


@st.composite
def random_maps(draw):
    width = draw(st.integers(2, 7))
    height = draw(st.integers(1, 6))
    cells = draw(st.lists(st.sampled_from(".#"), min_size=width * height, max_size=width * height))
    start = draw(st.integers(0, width * height - 1))
    goal = draw(st.integers(0, width * height - 1))
    cells[start], cells[goal] = "S", "G"
    text = "\n".join("".join(cells[r * width : (r + 1) * width]) for r in range(height)) + "\n"
    try:
        parse_map(text)
    except MapError:
        draw(st.nothing())
    return text


@settings(max_examples=60, deadline=None)
@given(
    text=random_maps(),
    epsilon=st.sampled_from([0.0, 0.1, 0.5]),
    ep_rule=st.integers(0, 4),
    seed=st.integers(0, 2**32),
)
def test_engine_agrees_with_an_independent_implementation(text, epsilon, ep_rule, seed):
    grid = parse_map(text)
    method = "rsrl" if ep_rule else "qlearning"
    config = LearnerConfig(
        method=method, alpha=0.4, epsilon=epsilon, gamma=0.9, ep_rule=ep_rule, max_steps=60
    )
    ours = run_fast(grid, config, 8, run_generator(seed, 0))
    theirs = independent.run(
        text, 0.4, epsilon, 0.9, ep_rule, 8, 1000.0, 1.0, -1.0, 60, run_generator(seed, 0)
    )
    assert_agrees_with_independent(grid, ours, theirs)


def assert_agrees_with_independent(grid, ours, theirs):
    episodes, q, route = theirs
    assert list(zip(ours.steps, ours.returns, ours.reached_goal, ours.truncated, strict=True)) == [
        tuple(t) for t in episodes
    ]
    assert len(q) == ours.q.size
    for (cell, action), value in q.items():
        assert ours.q[grid.state(cell), action] == value
    assert ours.route_length == route


@settings(max_examples=50, deadline=None)
@given(
    text=random_maps(),
    case=st.sampled_from(METHOD_CASES),
    epsilon=st.sampled_from([0.0, 0.1, 0.5]),
    ep_rule=st.integers(1, 4),
    seed=st.integers(0, 2**32),
)
def test_methods_and_memory_rules_equal_in_all_three_implementations(
    text, case, epsilon, ep_rule, seed
):
    method, rules = case
    grid = parse_map(text)
    config = method_config(
        method, rules, ep_rule, alpha=0.4, epsilon=epsilon, gamma=0.9, max_steps=60,
        **({"heuristic_scale": 2.5} if method == "heuristic-init" else {}),
        **({"q_init": 50.0} if method == "optimistic-init" else {}),
    )  # fmt: skip
    rule = resolve_rules(rules)
    ours = run_fast(grid, config, 8, run_generator(seed, 0), rule)
    assert_identical(ours, run_reference(grid, config, 8, run_generator(seed, 0), rule))
    theirs = independent.run(
        text, 0.4, epsilon, 0.9, config.ep_rule, 8, 1000.0, 1.0, -1.0, 60,
        run_generator(seed, 0), method=method, rules=rules, scale=2.5, q0=50.0,
    )  # fmt: skip
    assert_agrees_with_independent(grid, ours, theirs)


@settings(max_examples=30, deadline=None)
@given(text=random_maps(), rules=st.sampled_from(["wall-follow", "tabu"]), seed=st.integers(0, 99))
def test_memory_rule_walks_compiled_equal_python(text, rules, seed):
    grid = parse_map(text)
    compiled = rule_walk_lengths(grid, run_generator(seed, 0), 5, rules=resolve_rules(rules))
    python = rule_walk_lengths(grid, run_generator(seed, 0), 5, rules=as_user_code(rules))
    np.testing.assert_array_equal(compiled, python)


def as_user_code(spec):
    """The built-in rule `spec` hidden behind a chain with a user rule, so it runs in Python."""

    def never(grid, state, prev, rng):
        return None

    return RuleChain((never, *resolve_rules(spec).rules))


@pytest.mark.parametrize("python", [False, True], ids=["compiled", "python"])
def test_memory_rule_walks_hand_computed(python):
    # Tabu: the start (0, 1) opens only downwards, away from the goal; there the start (visited
    # once) loses to the unvisited cell on the right although it is nearer the goal: 8 steps.
    pocket = parse_map("G..\n##.\nS#.\n...\n")
    tabu = as_user_code("tabu") if python else resolve_rules("tabu")
    assert list(rule_walk_lengths(pocket, run_generator(0, 0), 3, rules=tabu)) == [8, 8, 8]
    # Wall-follow: down to the wall, left-handed round its end, then goal-ward: 8 steps.
    wall = parse_map("..S..\n.....\n.###.\n.....\n..G..\n")
    follow = as_user_code("wall-follow") if python else resolve_rules("wall-follow")
    assert list(rule_walk_lengths(wall, run_generator(0, 0), 3, rules=follow)) == [8, 8, 8]


@pytest.mark.parametrize("spec", ["wall-follow", "tabu"])
def test_memory_rules_in_python_trials_equal_the_compiled_ones(spec):
    grid = load_map("map_b")
    config = STUDY.base_config("map_b").with_changes(rules=spec, ep_rule=15, max_steps=2000)
    compiled = run_fast(grid, config, 5, run_generator(2, 0), resolve_rules(spec))
    python = run_fast(grid, config, 5, run_generator(2, 0), as_user_code(spec))
    assert_identical(compiled, python)


@pytest.mark.parametrize("spec", ["wall-follow", "tabu"])
def test_rule_walk_w_is_the_first_shallow_trial_of_run_w(spec):
    grid = load_map("map_b")
    config = STUDY.base_config("map_b").with_changes(rules=spec, ep_rule=1)
    walks = walk_lengths(grid, n_walks=4, rules=resolve_rules(spec))
    trials = [run_fast(grid, config, 0, run_generator(0, w), resolve_rules(spec)).steps[0]
              for w in range(4)]  # fmt: skip
    assert list(walks) == trials


@pytest.mark.parametrize("learner", LEARNERS)
@pytest.mark.parametrize("spec", ["paper", "tabu"])
def test_every_learner_after_user_rules_in_python_equals_the_compiled_run(learner, spec):
    grid = load_map("map_b")
    config = STUDY.base_config("map_b").with_changes(
        learner=learner, rules=spec, ep_rule=10, max_steps=2000
    )
    compiled = run_fast(grid, config, 5, run_generator(2, 0), resolve_rules(spec))
    python = run_fast(grid, config, 5, run_generator(2, 0), as_user_code(spec))
    assert_identical(compiled, python)
    assert_identical(
        compiled, run_reference(grid, config, 5, run_generator(2, 0), as_user_code(spec))
    )


@pytest.mark.parametrize("learner", LEARNERS)
def test_every_learner_leaves_the_generator_where_the_reference_does(learner):
    grid = parse_map(TINY_MAPS["detour"])
    config = LearnerConfig(ep_rule=4, epsilon=0.2, learner=learner, max_steps=30)
    a, b = run_generator(3, 0), run_generator(3, 0)
    run_reference(grid, config, 10, a)
    run_fast(grid, config, 10, b)
    assert a.random() == b.random()


@settings(max_examples=80, deadline=None)
@given(
    text=random_maps(),
    learner=st.sampled_from(LEARNERS),
    case=st.sampled_from(PAPER_CASES + METHOD_CASES),
    epsilon=st.sampled_from([0.0, 0.1, 0.5, 1.0]),
    ep_rule=st.integers(1, 4),
    seed=st.integers(0, 2**32),
)
def test_every_learner_compiled_equals_reference_on_random_maps(
    text, learner, case, epsilon, ep_rule, seed
):
    method, rules = case
    grid = parse_map(text)
    config = method_config(
        method, rules, ep_rule, learner=learner, alpha=0.4, epsilon=epsilon, gamma=0.9,
        max_steps=60, **({"q_init": 50.0} if method == "optimistic-init" else {}),
    )  # fmt: skip
    rule = resolve_rules(rules)
    ours = run_fast(grid, config, 8, run_generator(seed, 0), rule)
    assert_identical(ours, run_reference(grid, config, 8, run_generator(seed, 0), rule))


def test_signals_are_held_only_for_a_call_with_argument_types_not_yet_run(monkeypatch):
    held = []

    @contextlib.contextmanager
    def counting():
        held.append(1)
        yield

    monkeypatch.setattr(engine, "signals_deferred", counting)
    monkeypatch.setattr(engine, "_COMPILED_FOR", set())
    grid, config = load_map("map_a"), LearnerConfig(ep_rule=2)
    first = run_fast(grid, config, 5, run_generator(0, 0))
    again = run_fast(grid, config, 5, run_generator(0, 0))
    assert held == [1]  # the first call may compile; the second runs the machine code
    np.testing.assert_array_equal(first.steps, again.steps)
    run_fast(grid, config, 5, run_generator(0, 1))
    assert held == [1]
    same = engine._argument_types((np.zeros(3), 1, 0.5))
    assert engine._argument_types((np.zeros(3), 2, 0.7)) == same
    for other in ((np.zeros(3, dtype=np.int64), 1, 0.5), (np.zeros((3, 2)).T, 1, 0.5),
                  (np.zeros(3), 1.0, 0.5)):  # fmt: skip
        assert engine._argument_types(other) != same  # another dtype, layout or scalar type
