"""Fault injection against `rsrl run` as a process: kills of the main process and of single
workers at seeded random points, damaged and misplaced cache units and tables, a full disk.

What must hold after every fault: no worker outlives its run, no temporary file is left, the
error is one line, and a rerun ends with tables equal to those of a clean run.
"""

from __future__ import annotations

import functools
import os
import shutil
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from conftest import write_sweep
from faults import descendants, flip_bit, running

from rsrl.execution.registry import select
from rsrl.execution.runner import Settings, run_experiments
from rsrl.paper import STUDY

SWEEP = (
    "[base.room]\nep_rule = 3\n"
    '[[experiment]]\nname = "faulty"\n'
    'panels = [{ map = "room.txt", vary = { alpha = [0.3, 0.6], epsilon = [0.01, 0.1] } }]\n'
    '[[experiment]]\nname = "second"\n'
    'panels = [{ map = "room.txt", set = { alpha = 0.6, epsilon = 0.1 } }]\n'
)
SEEDS, EPISODES = 150, 1500
"""4 distinct configurations x 6 units of 25 runs: about a second of work on two cores, after
the workers' start (two to four seconds). With 400 episodes the units all finished within a
few tenths of a second of the first, and a signal meant for "while the run works" often landed
after the work, while the command was finishing (where, by design, Ctrl-C no longer stops it)."""
NAMES = ("faulty", "second")
GONE_WITHIN = 5.0
"""Seconds within which every process of a killed run must have ended."""


@pytest.fixture(scope="module")
def workload(tmp_path_factory) -> tuple[Path, dict[str, pd.DataFrame]]:
    """The sweep file and its tables from a clean run (in-process, one job)."""
    folder = tmp_path_factory.mktemp("workload")
    sweep = write_sweep(folder, SWEEP)
    settings = Settings(seeds=SEEDS, episodes=EPISODES, root_seed=0, jobs=1, out=folder / "clean")
    paths = run_experiments(select(STUDY.registry([sweep]), NAMES), settings)
    return sweep, {path.stem: pd.read_parquet(path) for path in paths}


ATTEMPTS = 3
"""Tries of a test whose fault lands at a moment the machine's load decides (see `retried`)."""


def retried(test):
    """Run `test` up to ATTEMPTS times, each in a fresh folder, until one attempt passes.

    A signal sent "while the run works" can land at a moment the load of the machine decides
    (before a worker has started, during the pool's exit); such an attempt proves nothing
    either way. Every failed attempt is reported as a warning with its message, so a retry is
    never silent, and the test fails when every attempt does.
    """

    @functools.wraps(test)
    def wrapper(*args, tmp_path, **kwargs):
        for attempt in range(1, ATTEMPTS + 1):
            folder = tmp_path / f"attempt-{attempt}"
            folder.mkdir()
            try:
                return test(*args, tmp_path=folder, **kwargs)
            except AssertionError as error:
                if attempt == ATTEMPTS:
                    raise
                warnings.warn(
                    f"{test.__name__}: attempt {attempt} failed, retrying: {error}", stacklevel=1
                )
        return None

    return wrapper


def start(
    sweep: Path, out: Path, *extra: str, group: bool = False
) -> tuple[subprocess.Popen, Path]:
    """`rsrl run` of the workload in its own process (and process group, if `group`, as a shell
    starts a command); stderr goes to a file (not a pipe, which an orphan would keep open)."""
    err = out.parent / f"{out.name}.err"
    with err.open("w") as handle:
        process = subprocess.Popen(
            [sys.executable, "-m", "rsrl", "run", *NAMES, "--experiments", str(sweep),
             "--seeds", str(SEEDS), "--episodes", str(EPISODES), "--out", str(out), *extra],
            stdout=subprocess.DEVNULL, stderr=handle, start_new_session=group,
        )  # fmt: skip
    return process, err


def wait_for_work(process: subprocess.Popen, out: Path, workers: int) -> list[int] | None:
    """Wait until the run has `workers` busy workers and one unit cached: its processes then,
    or None if it finished first."""
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and process.poll() is None:
        found = descendants(process.pid)
        if len(found) >= workers and any((out / ".cache").rglob("*.npz")):
            return found
        time.sleep(0.05)
    if process.poll() == 0:
        return None
    said = (out.parent / f"{out.name}.err").read_text()  # where `start` sends stderr
    pytest.fail(f"the run failed or stalled before it could be interrupted:\n{said[-3000:]}")


def busy(process: subprocess.Popen, out: Path, workers: int) -> list[int]:
    found = wait_for_work(process, out, workers)
    assert found is not None, "the run finished before it could be interrupted"
    return found


def assert_all_gone(pids: list[int]) -> None:
    deadline = time.monotonic() + GONE_WITHIN
    while running(pids) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert running(pids) == [], f"orphaned processes {running(pids)}"


def assert_no_temporaries(out: Path, of: int | None = None) -> None:
    """No temporary file under `out` (of process `of` only: a worker killed mid-write leaves
    its own, which the next run removes)."""
    mine = f".rsrl-{of}-" if of is not None else ".rsrl-"
    assert [p for p in out.rglob("*") if p.name.endswith(".tmp") and mine in p.name] == []


def assert_clean_tables(out: Path, clean: dict[str, pd.DataFrame]) -> None:
    for name, table in clean.items():
        pd.testing.assert_frame_equal(pd.read_parquet(out / f"{name}.parquet"), table)


def finish(sweep: Path, out: Path) -> str:
    """Run the workload to completion after a fault; its stderr."""
    process, err = start(sweep, out, "--jobs", "2")
    assert process.wait(timeout=300) == 0, err.read_text()
    return err.read_text()


@pytest.mark.slow
@pytest.mark.parametrize(
    ("signum", "backend", "status", "group"),
    [
        (signal.SIGKILL, "loky", -signal.SIGKILL, False),
        (signal.SIGTERM, "loky", 143, False),
        (signal.SIGINT, "loky", 130, True),
        (signal.SIGKILL, "dask", -signal.SIGKILL, False),
        (signal.SIGTERM, "dask", 143, False),
        (signal.SIGINT, "dask", 130, True),
    ],
    ids=["kill-loky", "term-loky", "ctrl-c-loky", "kill-dask", "term-dask", "ctrl-c-dask"],
)
@retried
def test_a_killed_run_leaves_no_worker_and_resumes_to_a_clean_table(
    workload, tmp_path, signum, backend, status, group
):
    """Ctrl-C in a terminal signals the whole process group, workers included."""
    if backend == "dask":
        pytest.importorskip("distributed")
    sweep, clean = workload
    out = tmp_path / "data"
    delay = np.random.default_rng(np.random.SeedSequence(7, spawn_key=(signum,))).random()
    for _ in range(3):  # on a loaded machine the run may end before the signal lands: again
        process, err = start(sweep, out, "--jobs", "2", "--backend", backend, group=group)
        processes = busy(process, out, workers=2)
        time.sleep(0.2 * delay)
        if group:
            os.killpg(process.pid, signum)
        else:
            process.send_signal(signum)
        if process.wait(timeout=60) != 0:
            break
        shutil.rmtree(out)
    assert process.returncode == status, err.read_text()
    assert_all_gone(processes)
    if signum == signal.SIGKILL:  # nothing to say, from the run or from what it leaves behind
        assert err.read_text() == ""
    else:
        assert err.read_text().count("\n") == 1 and "rerun to resume" in err.read_text(), (
            err.read_text()
        )
        assert_no_temporaries(out, of=process.pid)
    finish(sweep, out)
    assert_clean_tables(out, clean)
    assert_no_temporaries(out)


@pytest.mark.slow
@retried
def test_a_killed_worker_is_one_line_and_the_rerun_equals_a_clean_run(workload, tmp_path):
    sweep, clean = workload
    out = tmp_path / "data"
    process, err = start(sweep, out, "--jobs", "2")
    processes = busy(process, out, workers=3)
    workers = [p for p in processes if "LokyProcess" in Path(f"/proc/{p}/cmdline").read_text()]
    os.kill(workers[0], signal.SIGKILL)  # as the OOM killer would
    assert process.wait(timeout=60) == 1
    assert err.read_text().startswith("rsrl: error: a worker process died with exit SIGKILL")
    assert err.read_text().count("\n") == 1, err.read_text()
    assert_all_gone(processes)
    finish(sweep, out)
    assert_clean_tables(out, clean)


def corrupt(rng: np.random.Generator, out: Path) -> str:
    """Damage the run's files in one of several ways, chosen by `rng`; what was done."""
    units = sorted((out / ".cache").rglob("*.npz"))
    tables = sorted(out.glob("*.parquet"))
    choice = rng.integers(5)
    if choice == 0 and units:
        victim = units[rng.integers(len(units))]
        flip_bit(victim, int(rng.integers(8 * victim.stat().st_size)))
        return f"flipped a bit of {victim.name}"
    if choice == 1 and units:
        victim = units[rng.integers(len(units))]
        victim.write_bytes(victim.read_bytes()[: int(rng.integers(victim.stat().st_size))])
        return f"truncated {victim.name}"
    if choice == 2 and len(units) > 1:
        source, target = (units[i] for i in rng.choice(len(units), 2, replace=False))
        shutil.copyfile(source, target)
        return f"copied {source.parent.name}/{source.name} over {target.parent.name}/{target.name}"
    if choice == 3 and tables:
        victim = tables[rng.integers(len(tables))]
        flip_bit(victim, int(rng.integers(8 * victim.stat().st_size)))
        return f"flipped a bit of {victim.name}"
    if choice == 4 and units:
        victim = units[rng.integers(len(units))]
        victim.rename(victim.with_name(f"{victim.stem}-moved.npz"))
        return f"moved {victim.name} away"
    return "nothing to damage yet"


@pytest.mark.slow
@retried
def test_random_kills_and_corruptions_end_in_clean_tables(workload, tmp_path):
    sweep, clean = workload
    out = tmp_path / "data"
    rng = np.random.default_rng(np.random.SeedSequence(2024))
    done = []
    for _ in range(3):
        process, _err = start(sweep, out, "--jobs", "2")
        processes = wait_for_work(process, out, workers=2)
        if processes is not None:  # else it finished first: the damage below still counts
            time.sleep(rng.random())
            process.send_signal([signal.SIGKILL, signal.SIGTERM, signal.SIGINT][rng.integers(3)])
            process.wait(timeout=60)
            assert_all_gone(processes)
        done.append(corrupt(rng, out))
        done.append(corrupt(rng, out))
    finish(sweep, out)
    assert_clean_tables(out, clean)
    assert_no_temporaries(out)
    assert "nothing to damage yet" not in done[-2:], done


@pytest.mark.slow
@retried
def test_ctrl_c_is_one_line_exit_130_and_leaves_the_cache_intact(workload, tmp_path):
    sweep, clean = workload
    out = tmp_path / "data"
    process, err = start(sweep, out, "--jobs", "2")
    busy(process, out, workers=2)
    process.send_signal(signal.SIGINT)
    assert process.wait(timeout=60) == 130, err.read_text()
    assert err.read_text() == (
        "rsrl: interrupted; finished units are cached and no file is half-written: "
        "rerun to resume\n"
    )
    assert_no_temporaries(out, of=process.pid)
    units = len(list((out / ".cache").rglob("*.npz")))
    stderr = finish(sweep, out)
    assert "damaged" not in stderr and units >= 1
    assert_clean_tables(out, clean)


@pytest.fixture
def small_disk(tmp_path: Path):
    """A folder on a tmpfs of its own, resized by the test; skipped where mounting is refused."""
    mount = tmp_path / "disk"
    mount.mkdir()
    tried = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(mount)], capture_output=True
    )
    if tried.returncode != 0:
        pytest.skip("mounting a small tmpfs needs root (CAP_SYS_ADMIN); not permitted here")

    def resize(size: str) -> Path:
        shutil.rmtree(mount / "data", ignore_errors=True)
        subprocess.run(["mount", "-o", f"remount,size={size}", str(mount)], check=True)
        return mount / "data"

    yield resize
    subprocess.run(["umount", str(mount)], check=True)


@pytest.mark.parametrize("size", ["12k", "40k", "100k"])  # a unit, a later unit, the table
def test_a_full_disk_is_one_line_naming_the_file_and_leaves_nothing_half_written(
    small_disk, size, capfd
):
    out = small_disk(size)
    from rsrl.cli import main

    code = main(["run", "--map", "map_a", "--seeds", "60", "--episodes", "30", "--jobs", "1",
                 "--out", str(out)])  # fmt: skip
    err = capfd.readouterr().err
    assert code == 2
    assert err.startswith(f"rsrl: error: {out}/") and err.endswith(": No space left on device\n")
    assert err.count("\n") == 1
    assert_no_temporaries(out)
