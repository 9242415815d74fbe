"""Hostile input and damaged state, one test per class of failure: a unit in another unit's
place, a flipped bit in a table, a table of another definition, tables that disagree,
overflowing parameters, special and huge files, arguments argparse or the terminal choke on."""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from conftest import write_sweep
from faults import flip_bit

import rsrl.execution.runner as runner
from rsrl.cli import main
from rsrl.execution.cache import Cache
from rsrl.execution.registry import select
from rsrl.execution.runner import Settings, backend_problem, run_experiments
from rsrl.execution.store import read_metadata, record_path
from rsrl.execution.verify import VerifyError, check_combinable, unverified
from rsrl.limits import MAX_INPUT_BYTES, InputError, max_table_rows, read_text
from rsrl.model.config import MAX_MAGNITUDE, ConfigError, LearnerConfig
from rsrl.model.engine import run_fast
from rsrl.model.grid import parse_map
from rsrl.model.learner import NumericError, run_generator
from rsrl.model.reference import run_reference
from rsrl.paper import STUDY

SWEEP = (
    "[base.room]\nep_rule = 3\n"
    '[[experiment]]\nname = "small"\n'
    'panels = [{ map = "room.txt", vary = { alpha = [0.3, 0.6] } }]\n'
)


@pytest.fixture
def sweep(tmp_path: Path) -> Path:
    return write_sweep(tmp_path, SWEEP)


def small(sweep: Path):
    return select(STUDY.registry([sweep]), ["small"])


def settings(out: Path, **changes) -> Settings:
    base = {"seeds": 50, "episodes": 20, "root_seed": 0, "jobs": 1, "out": out}
    return Settings(**(base | changes))


def cli(*argv: str) -> int:
    try:
        return main(list(argv))
    except SystemExit as stop:
        return int(stop.code)


def one_line_error(capfd, fragment: str) -> str:
    err = capfd.readouterr().err
    assert err.startswith("rsrl: error: ") and err.count("\n") == 1, err
    assert fragment in err, err
    return err


# --- Cache units prove what they are ---------------------------------------------------------


def test_a_unit_copied_into_another_units_place_is_rejected_and_recomputed(sweep, tmp_path, capsys):
    clean = pd.read_parquet(run_experiments(small(sweep), settings(tmp_path / "clean"))[0])
    out = tmp_path / "out"
    run_experiments(small(sweep), settings(out))
    folder = sorted((out / ".cache").iterdir())[0]
    # Same configuration and shape, a valid digest inside: only its label says seeds 0-25.
    shutil.copyfile(folder / "0-25.npz", folder / "25-50.npz")
    (out / "small.parquet").unlink()
    run_experiments(small(sweep), settings(out))
    assert "25-50.npz is damaged (it holds another unit (key " in capsys.readouterr().err
    pd.testing.assert_frame_equal(clean, pd.read_parquet(out / "small.parquet"))


def test_a_unit_of_another_configuration_under_its_key_is_rejected(sweep, tmp_path, capsys):
    out = tmp_path / "out"
    run_experiments(small(sweep), settings(out))
    first, second = sorted((out / ".cache").iterdir())
    (first / "0-25.npz").replace(second / "0-25.npz")
    (out / "small.parquet").unlink()
    run_experiments(small(sweep), settings(out))
    assert f"cache file {second / '0-25.npz'} is damaged (it holds another unit" in (
        capsys.readouterr().err
    )
    clean = run_experiments(small(sweep), settings(tmp_path / "clean"))[0]
    pd.testing.assert_frame_equal(pd.read_parquet(clean), pd.read_parquet(out / "small.parquet"))


def test_a_damaged_header_asking_for_a_huge_array_is_refused_without_allocating(tmp_path, capsys):
    cache = Cache(tmp_path)
    learner = LearnerConfig(ep_rule=0)
    path = cache.path("k", range(0, 2))
    path.parent.mkdir()
    huge = {"descr": "<i8", "fortran_order": False, "shape": (2**40, 2**12)}  # 32 PiB
    with zipfile.ZipFile(path, "w") as archive, archive.open("steps.npy", "w") as member:
        np.lib.format.write_array_header_1_0(member, huge)
        member.write(b"\0" * 64)
    assert cache.load("k", range(0, 2), 3, learner) is None
    assert "steps has shape (1099511627776, 4096); expected (2, 3)" in capsys.readouterr().err
    assert not path.exists()


def test_a_unit_file_larger_than_its_unit_is_refused_before_it_is_opened(tmp_path, capsys):
    cache = Cache(tmp_path)
    path = cache.path("k", range(0, 1))
    path.parent.mkdir()
    with path.open("wb") as handle:
        handle.truncate(1 << 30)  # sparse: costs no disk
    assert cache.load("k", range(0, 1), 3, LearnerConfig(ep_rule=0)) is None
    assert "where a unit takes at most" in capsys.readouterr().err


# --- Fresh means verified ----------------------------------------------------------------------


@pytest.mark.parametrize("where", [0.05, 0.5, 0.97])
def test_one_flipped_bit_in_a_table_is_caught_and_the_table_rewritten(
    sweep, tmp_path, where, capsys
):
    out = tmp_path / "out"
    path = run_experiments(small(sweep), settings(out))[0]
    clean = path.read_bytes()
    flip_bit(path, int(where * len(clean) * 8))
    assert unverified(path) == "its bytes differ from those recorded when it was written"
    run_experiments(small(sweep), settings(out))
    assert path.read_bytes() == clean and unverified(path) is None
    assert "; rewriting it" in capsys.readouterr().err  # as damaged, or as unreadable


def test_a_table_whose_damage_renames_its_experiment_is_rewritten(sweep, tmp_path, capsys):
    out = tmp_path / "out"
    path = run_experiments(small(sweep), settings(out))[0]
    clean = path.read_bytes()
    at = clean.rindex(b'"experiment"') + 1  # in the footer's metadata: "experiment" -> "dxperiment"
    flip_bit(path, at * 8)
    assert read_metadata(path).get("experiment") is None
    run_experiments(small(sweep), settings(out))
    assert path.read_bytes() == clean and unverified(path) is None
    assert "its bytes differ from those recorded" in capsys.readouterr().err


def test_a_table_without_its_record_is_rewritten_and_recorded(sweep, tmp_path):
    out = tmp_path / "out"
    path = run_experiments(small(sweep), settings(out))[0]
    record = record_path(path).read_text()
    assert record.endswith("  small.parquet\n") and len(record.split()[0]) == 64
    record_path(path).unlink()
    assert "no content record" in unverified(path)
    run_experiments(small(sweep), settings(out))
    assert record_path(path).read_text() == record


def test_a_table_of_another_definition_is_not_replaced_without_force(sweep, tmp_path, capfd):
    out = tmp_path / "out"
    assert cli("run", "small", "--experiments", str(sweep), "--seeds", "3", "--episodes", "2",
               "--out", str(out)) == 0  # fmt: skip
    before = (out / "small.parquet").read_bytes()
    capfd.readouterr()
    room = str(sweep.parent / "room.txt")
    args = ("run", "--map", room, "--name", "small", "--seeds", "2", "--episodes", "2",
            "--out", str(out))  # fmt: skip
    assert cli(*args) == 2
    one_line_error(capfd, "holds experiment 'small' of")
    assert (out / "small.parquet").read_bytes() == before
    assert cli(*args, "--force") == 0
    assert read_metadata(out / "small.parquet")["source"] == "--map"


def test_a_foreign_file_in_a_tables_place_is_not_replaced(sweep, tmp_path, capfd):
    out = tmp_path / "out"
    out.mkdir()
    pd.DataFrame({"x": [1]}).to_parquet(out / "small.parquet")
    assert cli("run", "small", "--experiments", str(sweep), "--seeds", "2", "--episodes", "2",
               "--out", str(out)) == 2  # fmt: skip
    one_line_error(capfd, "holds a table not made by rsrl")


# --- Reports read only verified tables of one protocol ----------------------------------------


def test_report_refuses_tables_of_different_protocols(paper_data, tmp_path, capfd):
    data = tmp_path / "data"
    shutil.copytree(paper_data, data)  # one protocol (the notebook tests report on it)
    fig2 = select(STUDY.registry(), ["fig2"])
    run_experiments(fig2, settings(data, seeds=3, episodes=30))
    capfd.readouterr()
    assert cli("report", "--tables", "--data", str(data), "--reports", str(tmp_path / "r")) == 2
    err = one_line_error(capfd, "has seeds ")
    assert re.search(r"has seeds [34] but \S+ has [34];", err), err


def test_report_refuses_a_table_with_no_learning_episodes(paper_data, tmp_path, capfd):
    data = tmp_path / "data"
    shutil.copytree(paper_data, data)
    fig2 = select(STUDY.registry(), ["fig2"])
    run_experiments(fig2, settings(data, seeds=4, episodes=0, force=True))
    assert cli("report", "--tables", "--data", str(data), "--reports", str(tmp_path / "r")) == 2
    one_line_error(capfd, "the runs have no learning episodes (--episodes 0)")
    assert not (tmp_path / "r").exists()


def test_report_refuses_a_damaged_table_or_a_map_run_under_a_papers_name(
    paper_data, tmp_path, capfd
):
    data = tmp_path / "data"
    data.mkdir()
    for path in paper_data.iterdir():
        if path.is_file():
            (data / path.name).write_bytes(path.read_bytes())
    flip_bit(data / "fig3.parquet", 8 * 4000)
    assert cli("report", "fig3_exploration", "--data", str(data)) == 2
    one_line_error(capfd, "fig3.parquet: not the table rsrl wrote (its bytes differ")
    assert cli("run", "--map", "map_a", "--name", "fig5", "--seeds", "2", "--episodes", "2",
               "--out", str(data), "--force") == 0  # fmt: skip
    capfd.readouterr()
    assert cli("report", "table1", "--data", str(data)) == 2
    one_line_error(capfd, "fig5.parquet holds experiment 'fig5' of '--map', not 'fig5'")


def test_tables_combine_only_under_one_protocol():
    a, b = Path("a.parquet"), Path("b.parquet")
    base = {"root_seed": 0, "seeds": 100, "episodes": 600}
    check_combinable({a: base, b: dict(base)}, set())
    for field, value in (("root_seed", 1), ("seeds", 50), ("episodes", 300)):
        with pytest.raises(VerifyError, match=f"b.parquet has {field} {value} but a.parquet"):
            check_combinable({a: base, b: base | {field: value}}, set())
    # An experiment that declares its own number of runs may differ in seeds, and only in them.
    check_combinable({a: base, b: base | {"seeds": 50}}, {b})
    with pytest.raises(VerifyError, match=r"b\.parquet has episodes 300 but a\.parquet"):
        check_combinable({a: base, b: base | {"episodes": 300}}, {b})


# --- Parameters that overflow ------------------------------------------------------------------


def test_parameters_whose_values_overflow_are_refused():
    with pytest.raises(ConfigError, match=r"r_rule_step = 1e\+308 with gamma = 1") as caught:
        LearnerConfig(alpha=1.0, gamma=1.0, r_rule_step=1e308)
    assert caught.value.field == "r_rule_step"
    # γ < 1: |Q| <= R/(1-γ) = 20 R at γ 0.95; a return <= R·max_steps = 10 000 R: the larger.
    LearnerConfig(r_goal=MAX_MAGNITUDE / 10_000)
    with pytest.raises(ConfigError, match=r"r_goal = 1\.01e\+296 with gamma = 0\.95"):
        LearnerConfig(r_goal=1.01 * MAX_MAGNITUDE / 10_000)
    # At γ 0.999999 the horizon 1/(1-γ) ≈ 10⁶ outgrows max_steps 10: R·10⁶ must stay in bounds.
    LearnerConfig(gamma=0.999999, max_steps=10, r_goal=MAX_MAGNITUDE / 1.1e6)
    with pytest.raises(ConfigError, match="r_goal"):
        LearnerConfig(gamma=0.999999, max_steps=10, r_goal=MAX_MAGNITUDE / 0.9e6)
    # γ = 1: |Q| grows by at most R per update, max_steps·(ep_rule + 10⁷) updates.
    LearnerConfig(gamma=1.0, max_steps=100, ep_rule=0, method="qlearning", r_goal=1e290)
    with pytest.raises(ConfigError, match="r_learn_step"):
        LearnerConfig(gamma=1.0, max_steps=100, ep_rule=0, r_learn_step=-1e292, r_goal=1.0)


def _unchecked(config: LearnerConfig, **changes) -> LearnerConfig:
    """`config` with fields changed past validation, to reach the engines' own checks."""
    for name, value in changes.items():
        object.__setattr__(config, name, value)
    return config


@pytest.mark.filterwarnings("ignore:overflow:RuntimeWarning", "ignore:invalid:RuntimeWarning")
@pytest.mark.parametrize("engine", [run_reference, run_fast])
def test_both_engines_fail_clearly_on_a_non_finite_value(engine):
    grid = parse_map("S...G\n")
    infinite_return = _unchecked(
        LearnerConfig(method="qlearning", ep_rule=0, epsilon=1.0), r_learn_step=-1e308
    )
    with pytest.raises(NumericError, match="became -inf"):
        engine(grid, infinite_return, 3, run_generator(0, 0))
    not_a_number = _unchecked(LearnerConfig(alpha=1.0, gamma=1.0, ep_rule=5), r_rule_step=1e308)
    with pytest.raises(NumericError, match="a Q-value became"):
        engine(grid, not_a_number, 5, run_generator(0, 0))


# --- Special and huge input files --------------------------------------------------------------


@pytest.fixture
def alarm():
    """Fail a test that blocks (a FIFO read) instead of hanging the suite."""

    def timeout(signum, frame):
        raise TimeoutError("blocked reading a special file")

    previous = signal.signal(signal.SIGALRM, timeout)
    signal.alarm(20)
    yield
    signal.alarm(0)
    signal.signal(signal.SIGALRM, previous)


def special_files(tmp_path: Path) -> dict[str, tuple[Path, str]]:
    fifo = tmp_path / "fifo.txt"
    os.mkfifo(fifo)
    huge = tmp_path / "huge.txt"
    with huge.open("wb") as handle:
        handle.truncate(1 << 30)  # 1 GiB, sparse
    return {
        "fifo": (fifo, "is a FIFO (named pipe); allowed: a regular file"),
        "zero": (Path("/dev/zero"), "is a character device; allowed: a regular file"),
        "urandom": (Path("/dev/urandom"), "is a character device; allowed: a regular file"),
        "folder": (tmp_path, "is a folder; allowed: a regular file"),
        "huge": (huge, f"is larger than allowed ({MAX_INPUT_BYTES:,} bytes)"),
    }


@pytest.mark.parametrize("kind", ["fifo", "zero", "urandom", "folder", "huge"])
def test_special_and_huge_files_are_refused_by_name_without_blocking(kind, tmp_path, capfd, alarm):
    path, message = special_files(tmp_path)[kind]
    out = tmp_path / "out"
    assert cli("run", "--map", str(path), "--out", str(out)) == 2
    one_line_error(capfd, f"{path}: the map file {message}")
    assert cli("run", "x", "--experiments", str(path), "--out", str(out)) == 2
    one_line_error(capfd, f"{path}: the experiments file {message}")
    assert not out.exists()


def test_reading_stops_after_the_limit_even_if_the_file_grows(tmp_path):
    path = tmp_path / "map.txt"
    path.write_text("S.G\n")
    assert read_text(path, "map file", limit=4) == "S.G\n"
    with pytest.raises(InputError, match="larger than allowed"):
        read_text(path, "map file", limit=3)


# --- Arguments ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "value"), [("-1e-3", -0.001), ("-1E+1", -10.0), ("-.5", -0.5), ("-2.", -2.0)]
)
def test_negative_numbers_in_any_notation_are_values(tmp_path, text, value):
    assert cli("run", "--map", "map_a", "--r-learn-step", text, "--seeds", "1", "--episodes",
               "1", "--max-steps", "20", "--out", str(tmp_path)) == 0  # fmt: skip
    assert (pd.read_parquet(tmp_path / "map_a_rsrl.parquet")["r_learn_step"] == value).all()


@pytest.mark.parametrize(
    "argv",
    [
        ["run", "--map", "map_a", "--name", "caf\udce9"],
        ["run", "--map", "m\udcff.txt"],
        ["maps", "--out", "figs\udcff"],
    ],
)
def test_arguments_that_are_not_utf8_are_refused(argv, tmp_path, capfd, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert cli(*argv) == 2
    one_line_error(capfd, "is not valid UTF-8; allowed: UTF-8 text")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "address", ["notanaddress", "", "foo://x:1", "tcp://host:99999", "tcp://host", "tcp://:1"]
)
def test_malformed_scheduler_addresses_are_refused(address, tmp_path, capfd):
    pytest.importorskip("distributed")
    assert cli("run", "fig5", "--backend", "dask", "--scheduler", address,
               "--out", str(tmp_path / "o")) == 2  # fmt: skip
    one_line_error(capfd, f"--scheduler = {address!r} is not a scheduler address")


def test_wellformed_scheduler_addresses_pass():
    pytest.importorskip("distributed")
    for address in ("tcp://10.0.0.5:8786", "127.0.0.1:8786", "tls://[::1]:8786", None):
        assert backend_problem("dask", address) is None


def test_dask_backend_without_dask_is_one_line(tmp_path, capfd, monkeypatch):
    monkeypatch.setitem(sys.modules, "dask.distributed", None)  # as if not installed
    assert cli("run", "fig5", "--backend", "dask", "--out", str(tmp_path / "o")) == 2
    one_line_error(capfd, "--backend dask needs dask and distributed: pip install 'rsrl[dask]'")


def test_a_dangling_output_symlink_is_named(tmp_path, capfd):
    link = tmp_path / "out"
    link.symlink_to(tmp_path / "gone")
    assert cli("run", "--map", "map_a", "--out", str(link)) == 2
    one_line_error(capfd, f"--data = {link}: a symbolic link to {tmp_path / 'gone'}, which is gone")


def test_walks_are_bounded(tmp_path, capfd):
    assert cli("maps", "--walks", "1000000000", "--out", str(tmp_path / "o")) == 2
    one_line_error(
        capfd, "--walks: walks = 1000000000 is out of range; allowed: 1 <= walks <= 100,000"
    )


def test_jobs_are_capped_at_the_number_of_units(sweep, tmp_path, monkeypatch):
    asked = []
    original = runner.Parallel

    def recording(*args, **kwargs):
        asked.append(kwargs["n_jobs"])
        return original(*args, **kwargs)

    monkeypatch.setattr(runner, "Parallel", recording)
    # 2 configurations x 2 units of 25 seeds: at most 4 processes however many are asked for.
    run_experiments(small(sweep), settings(tmp_path / "a", jobs=16))
    run_experiments(small(sweep), settings(tmp_path / "b", jobs=16, seeds=25))
    assert asked == [4, 2]


def test_row_limits_follow_the_measured_bytes_per_row():
    assert max_table_rows(16 << 30) == (8 << 30) // 128
    assert max_table_rows(0) == (1 << 29) // 128  # a system that does not say: assume 1 GiB


@pytest.mark.slow
def test_a_read_only_compile_cache_falls_back_with_a_notice(tmp_path):
    # numba then finds no place to cache: as in a read-only installation with a read-only home.
    environment = os.environ | {"NUMBA_CACHE_LOCATOR_CLASSES": "ZipCacheLocator"}
    done = subprocess.run(
        [sys.executable, "-m", "rsrl", "run", "--map", "map_a", "--seeds", "1",
         "--episodes", "1", "--out", str(tmp_path)],
        capture_output=True, text=True, env=environment, timeout=300,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert done.stderr.startswith("rsrl: notice: compiled code will not be cached")
    assert done.stderr.count("\n") == 1
    assert json.loads(json.dumps(read_metadata(tmp_path / "map_a_rsrl.parquet")))["seeds"] == 1
