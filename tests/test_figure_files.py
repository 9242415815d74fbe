"""Figures handed over by a page's kernel are written by the rendering process, byte for byte
as the kernel would have written them, in the order they were handed over, by one writer or
several; a failure to write one is raised when the page is done, an interrupted page leaves no
job behind and a killed one no helper."""

from __future__ import annotations

import inspect
import os
import pickle
import signal
import subprocess
import sys
import time
from pathlib import Path

import matplotlib.pyplot as plt
import pytest
from faults import running

from rsrl.publish import figure_files, figures, plots, style


def draw(level: float):
    fig, ax = plt.subplots(figsize=(4, 3), layout="constrained")
    ax.plot([0, 1, 2], [0, level, 4], label="a run")
    ax.fill_between([0, 1, 2], [0, 0.5, 3], [1, 2, 5], alpha=0.25)
    ax.set(xlabel="learning episode", ylabel="steps", title="α = 0.5")
    ax.legend()
    return fig


@pytest.fixture(autouse=True)
def agg_backend():
    plt.switch_backend("Agg")
    yield
    plt.close("all")


def files(folder: Path) -> dict[str, bytes]:
    return {path.name: path.read_bytes() for path in sorted(folder.iterdir())}


def test_a_kernels_figures_are_written_beside_it_as_it_would_write_them(tmp_path, monkeypatch):
    monkeypatch.delenv(figure_files.JOBS_VARIABLE, raising=False)
    for level, stem in ((2.0, "first"), (3.0, "second")):
        figures.save(draw(level), tmp_path / "in place", stem)
    kernel = "\n".join([
        "import matplotlib; matplotlib.use('Agg')",
        "import matplotlib.pyplot as plt",
        "from rsrl.publish import figures",
        inspect.getsource(draw),
        "for level, stem in ((2.0, 'first'), (3.0, 'second')):",
        f"    figures.save(draw(level), {str(tmp_path / 'handed over')!r}, stem)",
    ])  # fmt: skip
    saver = figure_files.Saver()  # not started: the kernel's jobs wait for it
    subprocess.run([sys.executable, "-c", kernel], env=saver.environment, check=True)
    assert len(list(saver.folder.glob(f"*{figure_files.JOB_SUFFIX}"))) == 2
    assert not (tmp_path / "handed over").exists()
    with saver:
        pass
    assert not saver.folder.exists()
    written = files(tmp_path / "handed over")
    assert sorted(written) == sorted(
        f"{s}.{f}" for s in ("first", "second") for f in figure_files.FIGURE_FORMATS
    )
    assert written == files(tmp_path / "in place")


@pytest.mark.parametrize("writers", [1, 2, 3])
def test_jobs_are_written_in_the_order_they_were_handed_over(tmp_path, writers):
    with figure_files.Saver(writers) as saver:
        for level in (1.0, 2.0, 3.0):
            fig = draw(level)
            area = plots.settle(fig, dpi=figure_files.PNG_DPI)
            metadata = plots.save_metadata()
            job = figure_files.FigureJob(
                fig, tmp_path / "out", "same", area, style.SAVE_RC, metadata
            )
            figure_files.hand_over(job, saver.folder)
    last = plots.save_figure(draw(3.0), tmp_path / "last", "same")
    assert files(tmp_path / "out") == {path.name: path.read_bytes() for path in last}


def hand_over_to(folder: Path, saver: figure_files.Saver) -> None:
    fig = draw(1.0)
    area = plots.settle(fig, dpi=figure_files.PNG_DPI)
    job = figure_files.FigureJob(fig, folder, "fig", area, style.SAVE_RC, plots.save_metadata())
    figure_files.hand_over(job, saver.folder)


@pytest.mark.parametrize("writers", [1, 2])
def test_a_failure_to_write_is_raised_when_the_page_is_done_and_names_the_file(tmp_path, writers):
    taken = tmp_path / "a file"
    taken.write_text("not a folder")
    with pytest.raises(OSError) as raised, figure_files.Saver(writers) as saver:
        hand_over_to(taken, saver)
        hand_over_to(tmp_path / "fine", saver)
    assert str(taken) in str(raised.value)
    assert taken.read_text() == "not a folder"
    assert not (tmp_path / "fine").exists()  # nothing is written after a failure


@pytest.mark.parametrize("writers", [1, 2])
def test_an_interrupted_page_leaves_no_job_and_raises_its_own_exception(tmp_path, writers):
    taken = tmp_path / "a file"
    taken.write_text("not a folder")
    with pytest.raises(KeyboardInterrupt), figure_files.Saver(writers) as saver:
        hand_over_to(taken, saver)
        raise KeyboardInterrupt
    assert not saver.folder.exists()
    assert running(saver.helpers) == []  # stopped, and waited for
    assert os.environ.get(figure_files.JOBS_VARIABLE) is None


def test_a_helpers_failure_is_raised_when_the_page_is_done(tmp_path):
    (tmp_path / "out" / "fig.pdf").mkdir(parents=True)  # only the PDF, the helper's, fails
    with pytest.raises(IsADirectoryError) as raised, figure_files.Saver(2) as saver:
        hand_over_to(tmp_path / "out", saver)
    assert "fig.pdf" in str(raised.value)
    assert (tmp_path / "out" / "fig.pdf").is_dir()
    assert not [p for p in (tmp_path / "out").iterdir() if p.name.endswith(".tmp")]
    assert not saver.folder.exists()


def test_a_killed_rendering_process_leaves_no_helper(tmp_path):
    script = "\n".join([
        "import os, signal",
        "from rsrl.publish import figure_files",
        "with figure_files.Saver(3) as saver:",
        "    print(*saver.helpers, flush=True)",
        "    os.kill(os.getpid(), signal.SIGKILL)",
    ])  # fmt: skip
    environment = {**os.environ, "TMPDIR": str(tmp_path)}  # where its folder is left
    process = subprocess.Popen(
        [sys.executable, "-c", script], stdout=subprocess.PIPE, text=True, env=environment
    )
    helpers = [int(pid) for pid in process.stdout.readline().split()]
    assert process.wait(timeout=60) == -signal.SIGKILL
    assert len(helpers) == 2
    deadline = time.monotonic() + 60  # a helper may still be importing matplotlib
    while running(helpers) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert running(helpers) == []


def test_a_helper_that_cannot_start_leaves_no_process_and_no_folder(monkeypatch):
    started = []
    real = subprocess.Popen

    def popen(*args, **kwargs):
        if started:
            raise OSError(11, "Resource temporarily unavailable")  # as fork refuses at a limit
        started.append(real(*args, **kwargs))
        return started[-1]

    monkeypatch.setattr(figure_files.subprocess, "Popen", popen)
    saver = figure_files.Saver(3)
    with pytest.raises(OSError, match="temporarily unavailable"), saver:
        pytest.fail("the saver was entered")
    assert started[0].returncode is not None  # killed and waited for
    assert not saver.folder.exists()


def test_after_a_writers_failure_no_writer_starts_a_job(tmp_path):
    saver = figure_files.Saver(2)  # not started: its job waits, and so does the failure's mark
    hand_over_to(tmp_path / "out", saver)
    (saver.folder / f"thread{figure_files.FAILURE_SUFFIX}").write_bytes(b"")
    with saver:
        pass
    assert not (tmp_path / "out").exists()


def test_a_failure_that_does_not_unpickle_reaches_the_saver_in_words():
    class Odd(Exception):
        def __init__(self, first, second):
            super().__init__(f"{first} and {second}")

    recorded = pickle.loads(figure_files._pickled(Odd(1, 2)))
    assert type(recorded) is RuntimeError and str(recorded) == "Odd: 1 and 2"
    assert isinstance(pickle.loads(figure_files._pickled(OSError(2, "gone", "f"))), OSError)
