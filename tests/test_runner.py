"""The runner: cache hits and misses, --force, damaged files, resume after a kill, job counts
and backends giving identical tables, quiet progress without a terminal."""

from __future__ import annotations

import os
import pickle
import select as select_module
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
from conftest import ROOM, write_sweep

import rsrl.execution.runner as runner
import rsrl.execution.units as units
from rsrl.cli import main
from rsrl.execution.cache import Cache
from rsrl.execution.registry import select
from rsrl.execution.runner import Settings, run_experiments
from rsrl.execution.runs import Chunk, run_chunk
from rsrl.execution.store import read_metadata
from rsrl.files import remove_stale_temporaries
from rsrl.model.config import LearnerConfig
from rsrl.model.grid import parse_map
from rsrl.paper import STUDY

SWEEP = (
    "[base.room]\nep_rule = 3\n"
    '[[experiment]]\nname = "small"\ntitle = "A small sweep"\n'
    'panels = [{ map = "room.txt", '
    'vary = { alpha = [0.3, 0.6], method = ["rsrl", "qlearning"] } }]\n'
    '[[experiment]]\nname = "other"\n'
    'panels = [{ map = "room.txt", set = { alpha = 0.6 } }]\n'
)


@pytest.fixture
def sweep(tmp_path: Path) -> Path:
    return write_sweep(tmp_path, SWEEP)


def settings(out: Path, **changes) -> Settings:
    base = {"seeds": 30, "episodes": 20, "root_seed": 0, "jobs": 1, "out": out}
    return Settings(**(base | changes))


def experiments(sweep: Path, names=("small", "other")):
    return select(STUDY.registry([sweep]), names)


@pytest.fixture
def count_units(monkeypatch):
    calls = []
    original = runner.run_chunk

    def counting(*args, **kwargs):
        calls.append(args[2])
        return original(*args, **kwargs)

    for module in (units, runner):  # in a worker's unit, and the runner's own fallback
        monkeypatch.setattr(module, "run_chunk", counting)
    return calls


def test_tables_have_every_configuration_seed_and_episode(sweep, tmp_path):
    small, _ = run_experiments(experiments(sweep), settings(tmp_path / "out"))
    table = pd.read_parquet(small)
    assert table["config_id"].nunique() == 4
    sizes = table.groupby("config_id").size()
    assert sizes["small/room/alpha=0.3,method=rsrl"] == 30 * (3 + 20)
    assert sizes["small/room/alpha=0.3,method=qlearning"] == 30 * 20
    assert (table["experiment"] == "small").all()
    meta = read_metadata(small)
    assert set(meta["configurations"]) == set(table["config_id"])
    assert meta["configurations"]["small/room/alpha=0.6,method=rsrl"]["swept"] == {
        "alpha": 0.6, "method": "rsrl"
    }  # fmt: skip
    assert meta["seeds"] == 30 and meta["root_seed"] == 0 and "git_commit" in meta


def test_tables_are_compressed_with_zstd_and_carry_statistics_but_for_text(sweep, tmp_path):
    small, _ = run_experiments(experiments(sweep), settings(tmp_path / "out"))
    derived = sorted((tmp_path / "out" / "derived").glob("small.*.parquet"))
    assert [path.name for path in derived] == ["small.curves.parquet", "small.runs.parquet"]
    for path in (small, *derived):
        layout = pq.ParquetFile(path).metadata
        chunks = [
            layout.row_group(group).column(column)
            for group in range(layout.num_row_groups)
            for column in range(layout.num_columns)
        ]
        assert {chunk.compression for chunk in chunks} == {"ZSTD"}, path
        with_statistics = {chunk.path_in_schema for chunk in chunks if chunk.is_stats_set}
        text = {chunk.path_in_schema for chunk in chunks if chunk.physical_type == "BYTE_ARRAY"}
        assert with_statistics == {chunk.path_in_schema for chunk in chunks} - text, path
        assert {"config_id", "learner"} <= text and {"alpha", "shortest_path"} <= with_statistics


def test_identical_configurations_are_computed_once_and_cached(sweep, tmp_path, count_units):
    run_experiments(experiments(sweep), settings(tmp_path / "out"))
    # 4 distinct configurations ("other" repeats alpha=0.6 rsrl) x 2 units of <= 25 seeds.
    assert len(count_units) == 8
    count_units.clear()
    first = pd.read_parquet(tmp_path / "out" / "other.parquet")
    run_experiments(experiments(sweep), settings(tmp_path / "out"))
    assert count_units == []
    pd.testing.assert_frame_equal(first, pd.read_parquet(tmp_path / "out" / "other.parquet"))
    small = pd.read_parquet(tmp_path / "out" / "small.parquet")
    same = small[small["config_id"] == "small/room/alpha=0.6,method=rsrl"]
    assert same["steps"].tolist() == first["steps"].tolist()


def test_tables_are_built_as_units_arrive_and_complete_ones_first(sweep, tmp_path, monkeypatch):
    out = tmp_path / "out"
    run_experiments(experiments(sweep, ["other"]), settings(out))
    (out / "other.parquet").unlink()  # its units stay cached
    events = []
    computing, building = units.run_chunk, runner.episode_arrow

    def compute(grid, learner, seeds, *args):
        events.append(("unit", learner.alpha, learner.method, seeds.start))
        return computing(grid, learner, seeds, *args)

    def build(grid, learner, chunk, labels):
        events.append(("table", labels.config_id))
        return building(grid, learner, chunk, labels)

    monkeypatch.setattr(units, "run_chunk", compute)
    monkeypatch.setattr(runner, "episode_arrow", build)
    written = []
    run_experiments(experiments(sweep), settings(out), on_written=written.append)
    assert [path.name for path in written] == ["other.parquet", "small.parquet"]
    # "small": each configuration's rows are built once its two units are in, before the
    # units of the next are computed; alpha=0.6 rsrl is "other"'s, cached.
    small = [event[1:] for event in events[1:]]
    assert small == [
        (0.3, "rsrl", 0), (0.3, "rsrl", 25), ("small/room/alpha=0.3,method=rsrl",),
        (0.3, "qlearning", 0), (0.3, "qlearning", 25), ("small/room/alpha=0.3,method=qlearning",),
        ("small/room/alpha=0.6,method=rsrl",),
        (0.6, "qlearning", 0), (0.6, "qlearning", 25), ("small/room/alpha=0.6,method=qlearning",),
    ]  # fmt: skip
    assert events[0] == ("table", "other/room/base")


def test_a_worker_that_shares_the_disk_replies_in_one_whole_write(sweep, tmp_path):
    # A chunk sent back through loky's pipe takes many writes; a worker killed between two
    # left the main process waiting for the rest of it for ever. Stored in the cache, the
    # chunk stays behind and the reply fits in one write of a pipe, which the system makes
    # whole or not at all (at most PIPE_BUF bytes; joblib's wrapping adds a few dozen).
    unit = runner.plan(experiments(sweep, ["other"])[0].configurations, settings(tmp_path))[0]
    common = {"episodes": 200, "root_seed": 0, "parent": None}
    key, seeds, kept = units.compute(unit, cache_root=tmp_path / "cache", **common)
    assert (key, seeds, kept) == (unit.key, unit.seeds, None)
    assert len(pickle.dumps((key, seeds, kept))) < select_module.PIPE_BUF // 4
    stored = Cache(tmp_path / "cache").load(unit.key, unit.seeds, 3 + 200, unit.learner)
    _, _, handed = units.compute(unit, cache_root=None, **common)  # a worker elsewhere
    assert len(pickle.dumps(handed)) > select_module.PIPE_BUF  # what used to travel
    for name in ("steps", "returns", "reached_goal", "truncated", "route_length"):
        np.testing.assert_array_equal(getattr(stored, name), getattr(handed, name))


@pytest.mark.parametrize("jobs", [1, 2])
def test_local_workers_store_their_units_and_this_process_reads_them(
    sweep, tmp_path, monkeypatch, jobs
):
    # Workers store each unit under an absolute cache folder (a worker loky kept from an
    # earlier run has that run's working folder) and hand back no chunk; one job computes in
    # this process, which keeps its chunks and stores them itself.
    seen, executing = [], runner._execute

    def spied(units_, settings_, cache_root, workers):
        seen.append(cache_root)
        for reply in executing(units_, settings_, cache_root, workers):
            seen.append(reply[2] is None)
            yield reply

    monkeypatch.setattr(runner, "_execute", spied)
    monkeypatch.chdir(tmp_path)
    run_experiments(experiments(sweep), settings(Path("out"), jobs=jobs))
    cache_root, *handed_nothing = seen
    assert len(handed_nothing) == 8  # 4 distinct configurations x 2 units of 25 runs
    if jobs == 1:
        assert cache_root is None and not any(handed_nothing)
    else:
        assert cache_root == (tmp_path / "out" / ".cache").resolve() and all(handed_nothing)
    assert len(list((tmp_path / "out" / ".cache").rglob("*.npz"))) == 8
    clean = tmp_path / "clean"
    run_experiments(experiments(sweep), settings(clean))
    for name in ("small", "other"):
        pd.testing.assert_frame_equal(
            pd.read_parquet(tmp_path / "out" / f"{name}.parquet"),
            pd.read_parquet(clean / f"{name}.parquet"),
        )


def test_force_recomputes_and_more_seeds_reuse_the_first_units(sweep, tmp_path, count_units):
    run_experiments(experiments(sweep, ["other"]), settings(tmp_path / "out"))
    count_units.clear()
    run_experiments(experiments(sweep, ["other"]), settings(tmp_path / "out", force=True))
    assert len(count_units) == 2
    count_units.clear()
    run_experiments(experiments(sweep, ["other"]), settings(tmp_path / "out", seeds=60))
    assert [(s.start, s.stop) for s in count_units] == [(25, 50), (50, 60)]  # 0-25 was cached


def test_a_damaged_cache_file_is_reported_and_recomputed(sweep, tmp_path, capsys):
    out = tmp_path / "out"
    run_experiments(experiments(sweep, ["other"]), settings(out))
    clean = pd.read_parquet(out / "other.parquet")
    (out / "other.parquet").unlink()
    victim = sorted((out / ".cache").rglob("*.npz"))[0]
    victim.write_bytes(victim.read_bytes()[:100])
    run_experiments(experiments(sweep, ["other"]), settings(out))
    assert "is damaged" in capsys.readouterr().err
    pd.testing.assert_frame_equal(clean, pd.read_parquet(out / "other.parquet"))


def test_job_counts_give_identical_tables(sweep, tmp_path):
    one = run_experiments(experiments(sweep), settings(tmp_path / "one", jobs=1))
    two = run_experiments(experiments(sweep), settings(tmp_path / "two", jobs=2))
    for a, b in zip(one, two, strict=True):
        pd.testing.assert_frame_equal(pd.read_parquet(a), pd.read_parquet(b))


@pytest.mark.slow
def test_dask_on_a_local_cluster_gives_the_same_tables(sweep, tmp_path):
    pytest.importorskip("distributed")
    local = run_experiments(experiments(sweep), settings(tmp_path / "loky", jobs=2))
    dask = run_experiments(experiments(sweep), settings(tmp_path / "dask", jobs=2, backend="dask"))
    for a, b in zip(local, dask, strict=True):
        pd.testing.assert_frame_equal(pd.read_parquet(a), pd.read_parquet(b))


def _cli(*args: str, cwd: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "rsrl", "run", *args], cwd=cwd,
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip


@pytest.mark.slow
def test_a_killed_run_resumes_to_the_tables_of_a_clean_run(sweep, tmp_path):
    args = ("small", "--experiments", str(sweep), "--seeds", "300", "--episodes", "200",
            "--jobs", "1")  # fmt: skip
    killed = _cli(*args, "--out", "data", cwd=tmp_path)
    cache = tmp_path / "data" / ".cache"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and len(list(cache.rglob("*.npz"))) < 3:
        time.sleep(0.05)
    os.kill(killed.pid, signal.SIGKILL)
    killed.wait()
    assert 3 <= len(list(cache.rglob("*.npz"))) < 4 * 12, "killed too late to test resumption"
    assert not (tmp_path / "data" / "small.parquet").exists()
    resumed = _cli(*args, "--out", "data", cwd=tmp_path)
    assert resumed.wait() == 0, resumed.stderr.read()
    clean = _cli(*args, "--out", "clean", cwd=tmp_path)
    assert clean.wait() == 0
    pd.testing.assert_frame_equal(
        pd.read_parquet(tmp_path / "data" / "small.parquet"),
        pd.read_parquet(tmp_path / "clean" / "small.parquet"),
    )
    leftovers = [p for p in (tmp_path / "data").rglob("*") if p.name.endswith(".tmp")]
    assert leftovers == []


def test_progress_is_quiet_without_a_terminal_and_shown_when_asked(sweep, tmp_path, capsys):
    done = _cli("other", "--experiments", str(sweep), "--seeds", "5", "--episodes", "5",
                "--out", "data", cwd=tmp_path)  # fmt: skip
    assert done.wait() == 0
    assert done.stderr.read() == ""
    assert "wrote data/other.parquet" in done.stdout.read()
    run_experiments(experiments(sweep, ["other"]), settings(tmp_path / "x", progress=True))
    assert "30/30" in capsys.readouterr().err


def test_cli_refuses_mixed_and_missing_targets(sweep, tmp_path, capfd):
    def code(*args):
        try:
            return main(["run", *args, "--out", str(tmp_path / "o")])
        except SystemExit as stop:
            return stop.code

    assert code() == 2
    assert "name experiments to run" in capfd.readouterr().err
    assert code("fig2", "--map", "map_a") == 2
    assert code("fig2", "--alpha", "0.3") == 2
    assert "--alpha applies to --map runs" in capfd.readouterr().err
    assert code("fig9") == 2
    assert "unknown experiment 'fig9'" in capfd.readouterr().err
    assert code("fig2", "--backend", "ray") == 2
    assert "--backend: backend = 'ray' is unknown; allowed: loky, dask" in capfd.readouterr().err
    assert code("fig2", "--scheduler", "tcp://127.0.0.1:1") == 2
    assert not (tmp_path / "o").exists()


def test_only_rsrls_own_temporaries_of_dead_processes_are_removed(sweep, tmp_path):
    out = tmp_path / "out"
    (out / "sub").mkdir(parents=True)
    mine = [out / ".notes.tmp", out / "sub" / ".important.tmp", out / "x.rsrl-1-y.tmp"]
    for path in mine:
        path.write_text("keep")
    alive = out / f".rsrl-{os.getpid()}-other.parquet.abc.tmp"
    alive.write_text("a write in progress")
    dead = out / ".rsrl-999999999-fig2.parquet.abc.tmp"
    dead.write_text("left by a killed run")
    # Left by a process whose number a later process (this one) was given: written in 2001.
    reused = out / f".rsrl-{os.getpid()}-fig3.parquet.def.tmp"
    reused.write_text("left by a killed run, long ago")
    os.utime(reused, (1e9, 1e9))
    run_experiments(experiments(sweep, ["other"]), settings(out, seeds=2, episodes=2))
    assert all(path.read_text() == "keep" for path in mine)
    assert alive.exists() and not dead.exists() and not reused.exists()


def test_a_temporary_of_a_finished_but_unreaped_writer_is_removed(tmp_path):
    """A worker killed with its run is a zombie until something reaps it; it writes no more."""
    writer = subprocess.Popen(["true"])
    os.waitid(os.P_PID, writer.pid, os.WEXITED | os.WNOWAIT)  # exited, left unreaped
    left = tmp_path / f".rsrl-{writer.pid}-125-150.npz.abc.tmp"
    left.write_text("half a unit")
    try:
        remove_stale_temporaries(tmp_path)
        assert not left.exists()
    finally:
        writer.wait()


def test_the_cache_keeps_each_runs_route_length_and_checks_its_shape(tmp_path, capsys):
    grid = parse_map(ROOM)
    config = LearnerConfig(ep_rule=3)
    chunk = run_chunk(grid, config, range(2, 5), 10)
    assert chunk.route_length.shape == (3,)
    cache = Cache(tmp_path)
    cache.save("k", chunk, config)
    loaded = cache.load("k", range(2, 5), 13, config)
    assert loaded.route_length.tolist() == chunk.route_length.tolist()
    assert Chunk.join([loaded, run_chunk(grid, config, range(5, 6), 10)]).route_length.shape == (4,)
    path = cache.path("k", range(2, 5))
    with np.load(path) as stored:
        arrays = {name: stored[name] for name in stored.files}
    arrays["route_length"] = arrays["route_length"][:2]
    with path.open("wb") as handle:
        np.savez(handle, **arrays)
    assert cache.load("k", range(2, 5), 13, config) is None
    assert "is damaged" in capsys.readouterr().err
