"""Table I from the runs' own metadata, the outcome table, and replays of stored runs."""

from __future__ import annotations

from pathlib import Path

import pytest

from rsrl.execution.registry import select
from rsrl.execution.runner import Settings, run_experiments
from rsrl.execution.runs import greedy_path, replay_run
from rsrl.execution.store import read_metadata, read_table
from rsrl.paper import STUDY
from rsrl.paper.table1 import outcome_table, parameter_table
from rsrl.statistics import summaries


@pytest.fixture(scope="module")
def fig5(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("data")
    settings = Settings(seeds=3, episodes=40, root_seed=0, jobs=1, out=out)
    (path,) = run_experiments(select(STUDY.registry(), ["fig5"]), settings)
    return path


def test_parameter_table_is_table_i_as_the_runs_used_it(fig5: Path):
    table = parameter_table(read_metadata(fig5))
    assert list(table.columns) == ["map_a", "map_b"]
    assert table.loc["α"].tolist() == ["0.6", "0.12"]
    assert table.loc["Ep_rule"].tolist() == ["40", "150"]
    assert table.loc["R_rule-step"].tolist() == ["1", "0.1"]
    assert table.loc["R_learning-step"].tolist() == ["-1", "-1"]


def test_outcome_table_has_a_row_per_map_and_method(fig5: Path):
    episodes = read_table(fig5)
    runs = summaries.run_convergence(episodes)
    table = outcome_table(episodes, runs, n_boot=20)
    assert sorted(zip(table["map"], table["method"], strict=True)) == [
        ("map_a", "qlearning"), ("map_a", "rsrl"), ("map_b", "qlearning"), ("map_b", "rsrl"),
    ]  # fmt: skip
    rsrl_b = table[(table["map"] == "map_b") & (table["method"] == "rsrl")].iloc[0]
    rows = episodes[episodes["config_id"] == "fig5/map_b/method=rsrl"]
    assert rsrl_b["env steps per run (incl. shallow trials)"] == pytest.approx(
        rows["steps"].sum() / 3
    )
    assert rsrl_b["L*"] == 42


def test_a_replay_is_the_stored_run_and_notices_a_change(fig5: Path):
    episodes, meta = read_table(fig5), read_metadata(fig5)
    replay = replay_run(episodes, meta, "fig5/map_a/method=rsrl", run=1)
    assert replay.matches and replay.grid.name == "map_a"
    path = greedy_path(replay.grid, replay.q)
    assert path[0] == replay.grid.start
    altered = episodes.copy()
    altered.loc[altered.index[(altered["config_id"] == "fig5/map_a/method=rsrl")][0], "steps"] += 1
    assert not replay_run(altered, meta, "fig5/map_a/method=rsrl", run=0).matches
