"""`rsrl run` end to end with tiny budgets: the table, its metadata, and refusals of bad input."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import independent
import numpy as np
import pandas as pd
import pytest

from rsrl.cli import main
from rsrl.execution.runs import EPISODE_COLUMNS
from rsrl.execution.store import read_metadata
from rsrl.model.config import FIELD_NAMES, MAX_ROWS, LearnerConfig
from rsrl.model.engine import run_fast
from rsrl.model.grid import load_map
from rsrl.model.learner import run_generator
from rsrl.model.rulespec import resolve_rules

MAP = "S....#....\n..##.#.##.\n...#......\n.#...##.#.\n....#....G\n"


@pytest.fixture
def user_map(tmp_path: Path) -> Path:
    path = tmp_path / "mine.txt"
    path.write_text(MAP)
    return path


def test_run_writes_a_tidy_table_with_metadata(user_map: Path, tmp_path: Path):
    out = tmp_path / "out"
    code = main(["run", "--map", str(user_map), "--seeds", "3", "--episodes", "4", "--ep-rule", "2",
                 "--out", str(out), "--name", "trial"])  # fmt: skip
    assert code == 0
    table = pd.read_parquet(out / "trial.parquet")
    assert tuple(table.columns) == EPISODE_COLUMNS
    assert len(table) == 3 * (2 + 4)
    assert table["episode"].tolist()[:6] == [1, 2, 3, 4, 5, 6]
    assert table["phase"].tolist()[:6] == ["rule", "rule", "learn", "learn", "learn", "learn"]
    assert sorted(table["seed"].unique()) == [0, 1, 2]
    assert (table["map"] == "mine").all()
    assert (table["alpha"] == 0.6).all() and (table["ep_rule"] == 2).all()  # map_a's Table I
    assert table["steps"].dtype == np.int64 and table["reached_goal"].dtype == bool
    meta = read_metadata(out / "trial.parquet")
    assert (table["config_id"] == "trial/mine/rsrl").all()
    assert meta["configurations"]["trial/mine/rsrl"]["ep_rule"] == 2
    assert meta["root_seed"] == 0 and meta["seeds"] == 3 and meta["episodes"] == 4
    assert meta["maps"]["mine"] == MAP
    assert {"package_version", "git_commit", "dependencies"} <= set(meta)


def test_bundled_map_defaults_to_its_table_i_and_qlearning_has_no_rule_phase(tmp_path: Path):
    assert main(["run", "--map", "map_b", "--method", "qlearning", "--seeds", "2",
                 "--episodes", "3", "--max-steps", "50", "--out", str(tmp_path)]) == 0  # fmt: skip
    table = pd.read_parquet(tmp_path / "map_b_qlearning.parquet")
    assert (table["alpha"] == 0.12).all() and (table["ep_rule"] == 0).all()
    assert (table["phase"] == "learn").all() and len(table) == 6
    # A 50-step cap on map_b (L* 42) truncates the first, untrained episodes, exactly at the cap.
    assert table.loc[table["episode"] == 1, "truncated"].all()
    assert (table.loc[table["truncated"], "steps"] == 50).all()
    assert (table["truncated"] != table["reached_goal"]).all()


def test_jobs_do_not_change_the_table(user_map: Path, tmp_path: Path):
    tables = []
    for jobs in ("1", "2"):
        out = tmp_path / jobs
        # 60 seeds are three units of work, so two jobs really run in two processes.
        assert main(["run", "--map", str(user_map), "--seeds", "60", "--episodes", "10",
                     "--jobs", jobs, "--out", str(out)]) == 0  # fmt: skip
        tables.append(pd.read_parquet(out / "mine_rsrl.parquet"))
    pd.testing.assert_frame_equal(tables[0], tables[1])


def test_root_seed_changes_the_runs(user_map: Path, tmp_path: Path):
    steps = []
    for root in ("0", "1"):
        out = tmp_path / root
        assert main(["run", "--map", str(user_map), "--seeds", "2", "--episodes", "10",
                     "--root-seed", root, "--out", str(out)]) == 0  # fmt: skip
        steps.append(pd.read_parquet(out / "mine_rsrl.parquet")["steps"].to_numpy())
    assert not np.array_equal(*steps)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--alpha", "0"], "--alpha: alpha = 0 is out of range; allowed: 0 < alpha <= 1"),
        (["--alpha", "1.5"], "allowed: 0 < alpha <= 1"),
        (["--gamma", "0"], "--gamma: gamma = 0 is out of range; allowed: 0 < gamma <= 1"),
        (["--epsilon", "-0.1"], "--epsilon: epsilon = -0.1 is out of range; allowed: 0 <= epsilon"),
        (["--epsilon", "nan"], "--epsilon: epsilon = nan is not finite"),
        (
            ["--ep-rule", "-1"],
            "--ep-rule: ep_rule = -1 is out of range; allowed: 0 <= ep_rule <= 10,000,000",
        ),
        (["--max-steps", "0"], "--max-steps: max_steps = 0 is out of range"),
        (["--seeds", "0"], "--seeds: seeds = 0 is out of range; allowed: 1 <= seeds <= 1,000,000"),
        (["--episodes", "-2"], "--episodes: episodes = -2 is out of range; allowed: 0 <= episodes"),
        (["--jobs", "0"], "--jobs: jobs = 0 is out of range; allowed: jobs >= 1"),
        (["--method", "sarsa"], "argument --method: invalid choice: 'sarsa'"),
        (["--method", "qlearning", "--ep-rule", "5"], "ep_rule = 5 with method qlearning"),
        (
            ["--method", "heuristic-init", "--ep-rule", "3"],
            "ep_rule = 3 with method heuristic-init",
        ),
        (["--q-init", "5"], "--q-init: q_init = 5 with method rsrl; allowed: 1000 (q_init applies"),
        (
            ["--method", "optimistic-init", "--heuristic-scale", "3"],
            "heuristic_scale = 3 with method optimistic-init",
        ),
        (["--alpha", "abc"], "argument --alpha: invalid float value: 'abc'"),
        (["--name", "../x"], "--name: name = '../x' is not a name; allowed: ASCII letters"),
        (
            ["--root-seed", "-1"],
            "--root-seed: root_seed = -1 is out of range; allowed: root_seed >= 0",
        ),
        (["--max-steps", "100000000000000000000"], "allowed: 1 <= max_steps <= 1,000,000,000"),
        (["--seeds", "100000000000000"], "allowed: 1 <= seeds <= 1,000,000"),
        (["--seeds", "1000000", "--episodes", "1000"], f"allowed: at most {MAX_ROWS:,}"),
        (["--out", "/etc/passwd/x"], "--data = /etc/passwd/x: /etc/passwd is not a folder"),
    ],
)
def test_bad_input_is_one_line_exit_2_and_writes_nothing(user_map, tmp_path, capfd, args, message):
    out = tmp_path / "out"
    code = _run_cli(["run", "--map", str(user_map), "--out", str(out), "--seeds", "2",
                     "--episodes", "2", *args])  # fmt: skip
    err = capfd.readouterr().err
    assert code == 2
    assert message in err
    assert err.count("\n") == 1 and err.startswith("rsrl: error: ")
    assert not out.exists()


def _run_cli(argv: list[str]) -> int:
    try:
        return main(argv)
    except SystemExit as stop:
        return int(stop.code)


def test_bad_maps_are_refused_naming_file_line_and_column(tmp_path, capfd):
    bad = tmp_path / "bad.txt"
    bad.write_text("S..\n.?.\n..G\n")
    assert _run_cli(["run", "--map", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capfd.readouterr().err
    assert err == f"rsrl: error: {bad}:2:2: unknown character '?'; allowed: . # S G\n"
    assert _run_cli(["run", "--map", "map_c", "--out", str(tmp_path / "o")]) == 2
    assert "map_c: no such map file; give a path or one of map_a, map_b" in capfd.readouterr().err
    assert not (tmp_path / "o").exists()


def test_an_existing_table_survives_a_refused_run(user_map: Path, tmp_path: Path):
    assert main(["run", "--map", str(user_map), "--seeds", "1", "--episodes", "1",
                 "--out", str(tmp_path)]) == 0  # fmt: skip
    before = (tmp_path / "mine_rsrl.parquet").read_bytes()
    assert _run_cli(["run", "--map", str(user_map), "--alpha", "7", "--out", str(tmp_path)]) == 2
    assert (tmp_path / "mine_rsrl.parquet").read_bytes() == before
    assert [p.name for p in tmp_path.rglob("*.tmp")] == []


def test_console_script_runs_without_a_traceback(user_map: Path, tmp_path: Path):
    done = subprocess.run(
        [sys.executable, "-m", "rsrl", "run", "--map", str(user_map), "--gamma", "2"],
        capture_output=True, text=True, cwd=tmp_path,
    )  # fmt: skip
    assert done.returncode == 2
    assert (
        done.stderr == "rsrl: error: --gamma: gamma = 2 is out of range; allowed: 0 < gamma <= 1\n"
    )
    assert not (tmp_path / "data").exists()


def test_info_prints_the_provenance(user_map: Path, tmp_path: Path, capsys):
    assert main(["run", "--map", str(user_map), "--seeds", "1", "--episodes", "1",
                 "--out", str(tmp_path)]) == 0  # fmt: skip
    capsys.readouterr()
    assert main(["info", str(tmp_path / "mine_rsrl.parquet")]) == 0
    printed = capsys.readouterr().out
    assert '"root_seed": 0' in printed and '"git_commit"' in printed


def test_rsrl_run_on_a_new_map_agrees_with_an_independent_implementation(tmp_path: Path):
    text = "..#....S\n..#.##..\n......#.\n.###..#.\nG.....#.\n"
    (tmp_path / "new.txt").write_text(text)
    assert main(["run", "--map", str(tmp_path / "new.txt"), "--seeds", "4", "--episodes", "25",
                 "--ep-rule", "5", "--epsilon", "0.1", "--out", str(tmp_path)]) == 0  # fmt: skip
    table = pd.read_parquet(tmp_path / "new_rsrl.parquet")
    for seed, rows in table.groupby("seed"):
        theirs, _, route = independent.run(
            text, 0.6, 0.1, 0.95, 5, 25, 1000.0, 1.0, -1.0, 10_000, run_generator(0, int(seed))
        )
        ours = list(zip(rows["steps"], rows["return"], rows["reached_goal"], rows["truncated"],
                        strict=True))  # fmt: skip
        assert ours == [tuple(t) for t in theirs]
        assert (rows["final_route_length"] == route).all()


@pytest.mark.parametrize(
    ("args", "method", "ep_rule", "rules"),
    [
        (["--method", "random-trials"], "random-trials", 40, "paper"),  # map_a's Table I Ep_rule
        (["--method", "heuristic-init", "--heuristic-scale", "2"], "heuristic-init", 0, "paper"),
        (["--method", "optimistic-init", "--q-init", "50"], "optimistic-init", 0, "paper"),
        (["--rules", "tabu"], "rsrl", 40, "tabu"),
        (["--rules", "wall-follow", "--ep-rule", "3"], "rsrl", 3, "wall-follow"),
    ],
)
def test_baselines_and_memory_rules_run_from_the_command_line(
    tmp_path, args, method, ep_rule, rules
):
    assert main(["run", "--map", "map_a", "--seeds", "2", "--episodes", "15", "--max-steps",
                 "400", "--name", "x", "--out", str(tmp_path), *args]) == 0  # fmt: skip
    table = pd.read_parquet(tmp_path / "x.parquet")
    assert (table["method"] == method).all() and (table["ep_rule"] == ep_rule).all()
    assert (table["rules"] == rules).all()
    assert (table["phase"] == "rule").sum() == 2 * ep_rule
    stored = read_metadata(tmp_path / "x.parquet")["configurations"][f"x/map_a/{method}"]
    learner = LearnerConfig(**{k: v for k, v in stored.items() if k in FIELD_NAMES})
    grid = load_map("map_a")
    for seed, rows in table.groupby("seed"):
        result = run_fast(grid, learner, 15, run_generator(0, int(seed)), resolve_rules(rules))
        assert rows["steps"].tolist() == result.steps.tolist()
        assert (rows["final_route_length"] == result.route_length).all()
