"""Ctrl-C at every phase of a command: while Python imports rsrl, while numba compiles the
engine, and while the interpreter finishes after the command. (During the work itself:
`test_faults.py`.) Each ends in one line and exit status 130, or, once the command has
returned, in the command's own outcome; never in a traceback or a half-built engine.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from rsrl.processes import signals_deferred


def test_a_held_ctrl_c_is_raised_when_the_block_ends_not_inside_it():
    reached_the_end = False
    with pytest.raises(KeyboardInterrupt), signals_deferred():
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.05)  # a Python handler would have run by now
        reached_the_end = True
    assert reached_the_end
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_a_held_sigterm_reaches_the_python_handler_that_was_there_once():
    received = []
    before = signal.signal(signal.SIGTERM, lambda signum, frame: received.append(signum))
    try:
        with signals_deferred():
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(0.05)
            assert received == []
        time.sleep(0.05)
        assert received == [signal.SIGTERM]
    finally:
        signal.signal(signal.SIGTERM, before)


def test_an_ignored_ctrl_c_stays_ignored():
    before = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        with signals_deferred():
            assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.05)
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, before)


def python(script: str, tmp_path: Path, **environment: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", textwrap.dedent(script)], capture_output=True, text=True,
        cwd=tmp_path, env=os.environ | environment, timeout=300,
    )  # fmt: skip


@pytest.mark.slow
def test_ctrl_c_while_numba_compiles_leaves_an_engine_equal_to_the_reference(tmp_path):
    # With an empty compile cache the first run compiles for seconds; the signal lands then.
    # numba calls back into Python from C while compiling: an exception raised there was
    # "ignored" and the compile went on half-built (a RuntimeError later, or a crash). So a
    # signal is held until the compile is whole, and raised then.
    done = python(
        """
        import os, signal, threading
        import numpy as np
        from rsrl.model import engine
        from rsrl.model.config import LearnerConfig
        from rsrl.model.grid import load_map
        from rsrl.model.reference import run_reference

        grid, config = load_map("map_b"), LearnerConfig(ep_rule=3)
        compiled_when_signalled = []

        def interrupt():
            compiled_when_signalled.append(len(engine._EPISODE_LOOPS[False].signatures))
            os.kill(os.getpid(), signal.SIGINT)

        threading.Timer(0.3, interrupt).start()
        try:
            engine.run_fast(grid, config, 20, np.random.default_rng(5))
        except KeyboardInterrupt:
            print("compiled when raised:", len(engine._EPISODE_LOOPS[False].signatures))
        fast = engine.run_fast(grid, config, 20, np.random.default_rng(5))
        reference = run_reference(grid, config, 20, np.random.default_rng(5))
        assert (fast.steps == reference.steps).all() and (fast.q == reference.q).all()
        print("compiled when signalled:", compiled_when_signalled[0])
        """,
        tmp_path,
        NUMBA_CACHE_DIR=str(tmp_path / "numba"),
    )
    assert done.returncode == 0, done.stderr
    # Held while compiling, raised once the compile was whole.
    assert done.stdout == "compiled when raised: 1\ncompiled when signalled: 0\n"
    assert done.stderr == ""


IMPORT_TIME = "import time:"


@pytest.mark.parametrize(
    ("signum", "status", "said"),
    [(signal.SIGINT, 130, "interrupted"), (signal.SIGTERM, 143, "stopped by SIGTERM")],
)
def test_a_signal_while_python_imports_rsrl_is_one_line(tmp_path, signum, status, said):
    # -X importtime writes a line to stderr as each module's import finishes: the signal is
    # sent on the first module of the package (the package itself is imported before its
    # __main__ runs), which `rsrl.__main__.main` imports with the command, while the rest of
    # the command and everything the run needs (numpy, pandas, numba...) is still to come.
    process = subprocess.Popen(
        [sys.executable, "-X", "importtime", "-m", "rsrl", "run", "--map", "map_a", "--seeds",
         "1", "--out", str(tmp_path / "data")],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    said_before = []
    for line in process.stderr:
        said_before.append(line)
        if line.startswith(IMPORT_TIME) and line.rsplit("|", 1)[-1].strip().startswith("rsrl."):
            break
    process.send_signal(signum)
    _, rest = process.communicate(timeout=60)
    stderr = "".join(line for line in [*said_before, *rest.splitlines(keepends=True)]
                     if not line.startswith(IMPORT_TIME))  # fmt: skip
    assert process.returncode == status, stderr
    assert stderr == f"rsrl: {said}; no file is half-written: rerun to resume\n"
    assert not (tmp_path / "data").exists()


def test_ctrl_c_while_the_interpreter_finishes_keeps_the_commands_outcome(tmp_path):
    # As a pool joined at exit would be: the command is done when the signal comes.
    done = python(
        """
        import atexit, os, signal, sys, time
        import rsrl.cli
        from rsrl.__main__ import main

        def finishing():
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.1)

        atexit.register(finishing)
        sys.argv = ["rsrl", "maps", "--walks", "10", "--map", "map_a", "--out", "maps"]
        sys.exit(main())
        """,
        tmp_path,
    )
    assert done.returncode == 0, done.stderr
    assert done.stderr == ""
    assert "map_a" in done.stdout
