"""SARSA, Expected SARSA and Double Q-learning: each stream protocol by hand, and the learner
parameter through the configuration, the cache key, the registry, the CLI and the API."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from conftest import ScriptedRng

import rsrl
from rsrl.cli import main
from rsrl.execution.cache import unit_key
from rsrl.execution.registry import read_registry
from rsrl.execution.runner import Settings, run_experiments
from rsrl.model.config import (
    FIELD_NAMES,
    LEARNER_NAMES,
    LEARNERS,
    PARAMETERS,
    ConfigError,
    LearnerConfig,
)
from rsrl.model.engine import run_fast
from rsrl.model.grid import load_map, parse_map
from rsrl.model.learner import run_generator
from rsrl.model.reference import run_episode, run_reference
from rsrl.model.rules import PAPER_RULES
from rsrl.paper import STUDY

STRIP = parse_map("SG\n")
LINE = parse_map("S.G\n")  # states 0 (start), 1 (middle), 2 (goal); up and down always blocked


def learning(learner: str, **changes: float) -> LearnerConfig:
    """A learning-phase configuration (no rule phase) of `learner`."""
    return LearnerConfig(method="qlearning", ep_rule=0, learner=learner, **changes)


def scripted(values: list[float]) -> ScriptedRng:
    return ScriptedRng(values)


def test_sarsa_draws_the_next_action_before_the_update():
    config = learning("sarsa", alpha=0.5, gamma=0.9, epsilon=0.0)
    q = np.zeros((3, 4))
    q[0] = [1.0, 0.0, 0.0, 0.5]  # up (blocked) is the start's best
    rng = scripted([0.5, 0.5, 0.5, 0.5, 0.9])
    outcome = run_episode(LINE, config, q, rng, None)
    # Step 1: up, blocked. a' is drawn from Q[0] before the update: up again, so the target is
    # -1 + 0.9·Q[0, up] = -0.1 and Q[0, up] = 0.5·1 + 0.5·(-0.1) = 0.45 (after the update the
    # best would have been right). Step 2: up again; a' = right (0.5 > 0.45), the target is
    # -1 + 0.9·0.5, Q[0, up] = 0.5·0.45 + 0.5·(-0.55) = -0.05. Step 3: right to the middle;
    # a' from an all-zero row: ε draw, then the tie draw 0.9 -> right; Q[0, right] =
    # 0.5·0.5 + 0.5·(-1 + 0) = -0.25. Step 4: right into the goal: no next action is drawn.
    expected = np.zeros((3, 4))
    expected[0] = [-0.05, 0.0, 0.0, -0.25]
    expected[1, 3] = 500.0
    np.testing.assert_allclose(q, expected, rtol=0, atol=1e-15)
    assert outcome == (4, 997.0, True, False)
    assert rng.values == []


def test_sarsa_bootstraps_a_truncated_episode_on_the_action_it_draws_there():
    config = learning("sarsa", alpha=1.0, gamma=0.5, epsilon=0.0, max_steps=1)
    q = np.zeros((3, 4))
    q[0, 3] = 1.0
    q[1] = [0.0, 9.0, 0.0, 8.0]
    rng = scripted([0.5, 0.5])  # the ε test of the first action, then of the drawn next one
    assert run_episode(LINE, config, q, rng, None) == (1, -1.0, False, True)
    assert q[0, 3] == -1.0 + 0.5 * 9.0  # a' = down (the best), drawn although it is not taken
    assert rng.values == []


def test_sarsa_in_a_shallow_trial_bootstraps_on_the_rules_next_action():
    config = LearnerConfig(learner="sarsa", alpha=0.5, gamma=0.9, ep_rule=1, r_rule_step=1.0)
    q = np.zeros((3, 4))
    q[1] = [5.0, 0.0, 0.0, 2.0]
    # The start is a dead end (right); the middle's only move that is not back is right: the
    # rules draw nothing. The target is 1 + 0.9·Q[1, right], not Q-learning's max of 5.
    assert run_episode(LINE, config, q, scripted([]), PAPER_RULES) == (2, 1001.0, True, False)
    assert q[0, 3] == pytest.approx(0.5 * (1.0 + 0.9 * 2.0))
    assert q[1, 3] == pytest.approx(0.5 * 2.0 + 0.5 * 1000.0)


def test_expected_sarsa_bootstraps_on_the_expectation_under_epsilon_greedy():
    config = learning("expected-sarsa", alpha=0.5, gamma=0.9, epsilon=0.2, max_steps=1)
    q = np.zeros((3, 4))
    q[0, 3] = 10.0
    q[1] = [4.0, 8.0, 8.0, 0.0]
    rng = scripted([0.5])  # the ε test only: right is the unique best; the target draws nothing
    run_episode(LINE, config, q, rng, None)
    expectation = 0.8 * 8.0 + 0.2 * (4.0 + 8.0 + 8.0 + 0.0) / 4  # 7.4
    assert q[0, 3] == pytest.approx(0.5 * 10.0 + 0.5 * (-1.0 + 0.9 * expectation))
    assert rng.values == []


@pytest.mark.parametrize("engine", [run_reference, run_fast], ids=["reference", "engine"])
def test_expected_sarsa_at_epsilon_zero_is_q_learning_bit_for_bit(engine):
    grid = load_map("map_b")
    config = STUDY.base_config("map_b").with_changes(epsilon=0.0, ep_rule=10, max_steps=2000)
    expected = engine(grid, config, 10, run_generator(4, 0), PAPER_RULES)
    actual = engine(
        grid, config.with_changes(learner="expected-sarsa"), 10, run_generator(4, 0), PAPER_RULES
    )
    np.testing.assert_array_equal(actual.tables, expected.tables)
    np.testing.assert_array_equal(actual.steps, expected.steps)


def test_double_q_coin_below_one_half_updates_a_from_b_at_a_greedy_action_of_a():
    config = learning("double-q", alpha=0.5, gamma=0.9, epsilon=0.0, max_steps=1)
    a, b = np.zeros((3, 4)), np.zeros((3, 4))
    a[0, 3] = b[0, 3] = 1.0  # right is the best of A + B at the start
    a[1] = [0.0, 3.0, 3.0, 0.0]  # A's best in the middle: down and left tie
    b[1] = [7.0, 1.0, 2.0, 9.0]
    # ε test 0.5, the move, the coin 0.3 (< 0.5: update A), the tie draw 0.7 -> left.
    rng = scripted([0.5, 0.3, 0.7])
    run_episode(LINE, config, a, rng, None, b)
    assert a[0, 3] == pytest.approx(0.5 * 1.0 + 0.5 * (-1.0 + 0.9 * 2.0))  # B[1, left] = 2
    assert b[0, 3] == 1.0
    assert rng.values == []


def test_double_q_coin_from_one_half_updates_b_from_a():
    config = learning("double-q", alpha=0.5, gamma=0.9, epsilon=0.0, max_steps=1)
    a, b = np.zeros((3, 4)), np.zeros((3, 4))
    a[0, 3] = b[0, 3] = 1.0
    a[1] = [0.0, 3.0, 3.0, 0.0]
    b[1] = [7.0, 1.0, 2.0, 9.0]  # B's unique best is right: no tie draw; A[1, right] = 0
    rng = scripted([0.5, 0.5])
    run_episode(LINE, config, a, rng, None, b)
    assert b[0, 3] == pytest.approx(0.5 * 1.0 + 0.5 * (-1.0 + 0.9 * 0.0))
    assert a[0, 3] == 1.0
    assert rng.values == []


def test_double_q_acts_on_the_sum_and_draws_a_coin_but_no_greedy_action_at_the_goal():
    config = learning("double-q", alpha=0.5, gamma=0.9, epsilon=0.0)
    a, b = np.zeros((2, 4)), np.zeros((2, 4))
    a[0] = [3.0, 0.0, 0.0, 2.0]  # A alone would go up; A + B = [-2, 0, 0, 4] goes right
    b[0] = [-5.0, 0.0, 0.0, 2.0]
    rng = scripted([0.5, 0.9])  # ε test, then the coin 0.9: update B; the goal needs no a*
    assert run_episode(STRIP, config, a, rng, None, b) == (1, 1000.0, True, False)
    assert b[0, 3] == pytest.approx(0.5 * 2.0 + 0.5 * 1000.0)
    np.testing.assert_array_equal(a[0], [3.0, 0.0, 0.0, 2.0])
    assert rng.values == []


@pytest.mark.parametrize("engine", [run_reference, run_fast], ids=["reference", "engine"])
def test_double_q_keeps_two_tables_and_reports_their_mean(engine):
    grid = load_map("map_a")
    config = STUDY.base_config("map_a").with_changes(learner="double-q", ep_rule=5)
    result = engine(grid, config, 20, run_generator(0, 0), PAPER_RULES)
    first, second = result.tables
    assert not np.array_equal(first, second)
    np.testing.assert_array_equal(result.q, 0.5 * (first + second))
    single = engine(grid, STUDY.base_config("map_a"), 20, run_generator(0, 0), PAPER_RULES)
    assert single.tables.shape == (1, grid.n_states, 4)
    np.testing.assert_array_equal(single.q, single.tables[0])


def test_learners_differ_on_the_same_seed():
    grid = load_map("map_b")
    config = STUDY.base_config("map_b").with_changes(max_steps=2000, ep_rule=20)
    runs = {
        name: run_fast(grid, config.with_changes(learner=name), 30, run_generator(1, 0))
        for name in LEARNERS
    }
    trials = {name: tuple(r.steps[:20]) for name, r in runs.items()}
    # The rule phase draws alike for every learner but Double Q (its coin).
    assert trials["q-learning"] == trials["expected-sarsa"]
    assert trials["double-q"] != trials["q-learning"]
    learned = {tuple(r.steps[20:]) for r in runs.values()}
    assert len(learned) == len(LEARNERS)


def test_the_learner_is_declared_once_with_its_choices_and_names():
    parameter = PARAMETERS["learner"]
    assert parameter.choices == LEARNERS == tuple(LEARNER_NAMES)
    assert parameter.flag == "--learner"
    assert parameter.label("expected-sarsa") == "Expected SARSA"
    assert LearnerConfig().learner == "q-learning"
    with pytest.raises(ConfigError, match=r"learner = 'td' is unknown; allowed: q-learning, sarsa"):
        LearnerConfig(learner="td")


def test_a_default_learner_keeps_the_cache_key_it_had_before_the_parameter_existed():
    grid = load_map("map_a")
    config = STUDY.base_config("map_a")
    before = {name: getattr(config, name) for name in FIELD_NAMES if name != "learner"}
    assert config.identity() == before
    assert config.with_changes(learner="sarsa").identity() == before | {"learner": "sarsa"}
    keys = {unit_key(grid, config.with_changes(learner=n), 0, 600) for n in LEARNERS}
    assert len(keys) == len(LEARNERS)


SWEEP = """
[[experiment]]
name = "learners"
title = "Every learner with and without the rules"
panels = [{ map = "map_a", set = { max_steps = 500 }, vary = { learner = [
    "q-learning", "sarsa", "expected-sarsa", "double-q"], method = ["rsrl", "qlearning"] } }]
"""


def test_a_registry_sweeps_the_learner_and_runs_it(tmp_path: Path):
    (experiment,) = read_registry(SWEEP, "learners.toml", tmp_path, STUDY.bases).values()
    ids = [c.config_id for c in experiment.configurations]
    assert ids[:2] == ["learners/map_a/learner=q-learning,method=rsrl",
                       "learners/map_a/learner=q-learning,method=qlearning"]  # fmt: skip
    assert [(c.learner.learner, c.learner.ep_rule) for c in experiment.configurations] == [
        (name, ep_rule) for name in LEARNERS for ep_rule in (40, 0)
    ]
    settings = Settings(seeds=2, episodes=3, root_seed=0, jobs=1, out=tmp_path, progress=False)
    (path,) = run_experiments([experiment], settings)
    table = pd.read_parquet(path)
    assert table.groupby("learner")["config_id"].nunique().to_dict() == dict.fromkeys(LEARNERS, 2)
    grid = load_map("map_a")
    for c in experiment.configurations:
        expected = run_fast(grid, c.learner, 3, run_generator(0, 1))
        rows = table[(table["config_id"] == c.config_id) & (table["seed"] == 1)]
        np.testing.assert_array_equal(rows["steps"].to_numpy(), expected.steps)


def test_the_cli_runs_a_learner_and_names_its_table(tmp_path: Path):
    assert main(["run", "--map", "map_a", "--learner", "double-q", "--seeds", "2", "--episodes",
                 "3", "--max-steps", "300", "--out", str(tmp_path)]) == 0  # fmt: skip
    table = pd.read_parquet(tmp_path / "map_a_rsrl_double-q.parquet")
    assert set(table["learner"]) == {"double-q"}
    expected = run_fast(
        load_map("map_a"),
        STUDY.base_config("map_a").with_changes(learner="double-q", max_steps=300),
        3,
        run_generator(0, 0),
    )
    np.testing.assert_array_equal(table[table["seed"] == 0]["steps"].to_numpy(), expected.steps)


def test_the_cli_refuses_an_unknown_learner_in_one_line(tmp_path: Path, capfd):
    with pytest.raises(SystemExit) as stop:
        main(["run", "--map", "map_a", "--learner", "td", "--out", str(tmp_path / "o")])
    assert stop.value.code == 2
    err = capfd.readouterr().err
    assert err.count("\n") == 1 and "--learner" in err and "expected-sarsa" in err
    assert not (tmp_path / "o").exists()


def test_the_api_runs_a_learner(tmp_path: Path):
    table = rsrl.run("map_a", learner="sarsa", method="qlearning", seeds=2, episodes=4,
                     max_steps=400, data=tmp_path, progress=False)  # fmt: skip
    assert set(table["learner"]) == {"sarsa"} and set(table["phase"]) == {"learn"}
    assert (tmp_path / "map_a_qlearning_sarsa.parquet").exists()


def test_the_readme_sweep_over_learners_is_a_valid_registry(tmp_path: Path):
    readme = (Path(__file__).parents[1] / "README.md").read_text()
    section = readme.split("## Other learners, and your own agent", 1)[1]
    block = section.split("```toml", 1)[1].split("```", 1)[0]
    (experiment,) = read_registry(block, "README.md", tmp_path, STUDY.bases).values()
    found = {(c.grid.name, c.learner.learner, c.learner.ep_rule) for c in experiment.configurations}
    assert found == {
        (name, learner, ep_rule)
        for name, trials in (("map_a", 40), ("map_b", 150))
        for learner in LEARNERS
        for ep_rule in (trials, 0)
    }
