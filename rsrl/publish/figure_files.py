"""A figure's files (PNG, SVG, PDF), written in the kernel or beside it while it goes on.

Writing a figure in three formats is most of a page's figure time (the PDF's font embedding
alone takes a quarter to half a second), and a page's kernel runs on one core. So while a page
is rendered (`rsrl.publish.pages.execute`), `figures.save` lays each figure out in the kernel
(`plots.settle`) and hands it over: pickled with the matplotlib settings of the save, into the
folder that the environment variable `JOBS_VARIABLE` names. A `Saver` thread of the rendering
process writes each job's files as it comes, in the order they were handed over, and the page
is written only once every file is. The files are byte-identical to a save in the kernel. A
notebook run anywhere else (in Jupyter) has no such folder, and writes its figures itself.

Where a core is free besides the kernel's (one page rendered on two jobs), a `Saver` of two
writers hands the PDFs to a process of its own (``python -m rsrl.publish.figure_files``); on
fig2's page the PNG and SVG files take about as long to write as the PDF (1.5 + 0.6 s
against 1.6 s for its six figures). Each file is still written by one writer, in the order
the jobs were handed over.

This module loads matplotlib alone (no pyplot, no seaborn), and only once it writes or hands
over a figure; the saver loads it as the kernel starts, to be ready for the first figure.
"""

from __future__ import annotations

import contextlib
import itertools
import os
import pickle
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from functools import partial
from pathlib import Path
from types import FrameType, TracebackType
from typing import TYPE_CHECKING, Any

from rsrl.files import atomic_write
from rsrl.processes import bind_to_parent

if TYPE_CHECKING:
    from matplotlib.figure import Figure
    from matplotlib.transforms import Bbox

FIGURE_FORMATS = ("png", "svg", "pdf")
"""Formats a figure is saved in, in the order of the paths `write_files` returns."""
WRITER_SHARES: Sequence[Sequence[tuple[str, ...]]] = (
    (FIGURE_FORMATS,),
    (("png", "svg"), ("pdf",)),
    (("png",), ("svg",), ("pdf",)),
)
"""The formats each writer writes, by the number of writers (1 to 3); the first share is the
rendering process's own."""
PNG_DPI = 200
"""Resolution of saved PNG files."""
JOBS_VARIABLE = "RSRL_FIGURE_JOBS"
"""Names the folder a page's kernel hands its figures to; unset, figures are written in place."""
JOB_SUFFIX = ".figure"
POLL_SECONDS = 0.05
"""How often the saver looks for a job handed over."""
HELPER_GRACE = 5.0
"""Seconds a helper asked to stop has to end before it is killed."""
CLOSING = "closing"
"""The file a `Saver` leaves in its folder once the kernel is done: its helpers' last look."""
FAILURE_SUFFIX = ".failure"
"""Marks a writer's failure in the folder: a helper's, pickled, in a file named after its
formats; the thread's, empty (the thread keeps the exception itself)."""
_numbers = itertools.count()
"""Orders the jobs one kernel hands over."""

Settings = Mapping[str, Any]
"""matplotlib rc parameters."""
Metadata = Mapping[str, Mapping[str, Any]]
"""Per format, the metadata written into the file."""


@dataclass(frozen=True)
class FigureJob:
    """A figure's files to write: `fig` as `directory/stem`.png, .svg and .pdf, with the `rc`
    settings in force and each format's `metadata`, showing `area` (inches; None: the whole
    figure)."""

    fig: Figure
    directory: Path
    stem: str
    area: Bbox | None
    rc: Settings
    metadata: Metadata


def write_files(job: FigureJob, formats: Sequence[str] = FIGURE_FORMATS) -> tuple[Path, ...]:
    """Write `job`'s files of `formats`, in that order, each atomically."""
    import matplotlib as mpl

    paths = []
    with mpl.rc_context(dict(job.rc)):
        for fmt in formats:
            write = partial(
                job.fig.savefig, format=fmt, dpi=PNG_DPI, metadata=dict(job.metadata[fmt]),
                bbox_inches=job.area,
            )  # fmt: skip
            paths.append(atomic_write(Path(job.directory) / f"{job.stem}.{fmt}", write))
    return tuple(paths)


def jobs_folder() -> Path | None:
    """The folder figures are handed to, when a renderer asked for them (else None)."""
    named = os.environ.get(JOBS_VARIABLE)
    return Path(named) if named else None


def hand_over(job: FigureJob, jobs: Path) -> None:
    """Leave `job` in the folder `jobs`, as one whole file, for a `Saver` to write.

    Its `rc` is applied over the settings in force here, all of which go with it; the figure
    goes without its pyplot window, so that the saver never starts pyplot."""
    import matplotlib as mpl

    settings = {k: v for k, v in mpl.rcParams.items() if k != "backend"} | dict(job.rc)
    whole = replace(job, directory=Path(job.directory).resolve(), rc=settings)
    fig = job.fig
    manager, fig.canvas.manager = fig.canvas.manager, None
    try:
        pickled = pickle.dumps(whole, protocol=pickle.HIGHEST_PROTOCOL)
    finally:
        fig.canvas.manager = manager
    name = f"{os.getpid()}-{next(_numbers):06d}{JOB_SUFFIX}"
    atomic_write(Path(jobs) / name, lambda temporary: temporary.write_bytes(pickled))


class Saver:
    """Writes the figure jobs handed to a folder of its own, in a thread, as they come.

    Used as a context: on leaving it normally every job handed over is written, and a failure
    to write one is raised (the thread's own, else a helper's); after a failure no writer starts
    another job. Leaving it on an exception abandons the jobs not started. With `writers` 2 or
    3, helper processes write a share of the formats (`WRITER_SHARES`). The jobs stay in the
    folder until the context is left, when it is removed.
    """

    def __init__(self, writers: int = 1) -> None:
        if not 1 <= writers <= len(WRITER_SHARES):
            raise ValueError(f"writers must be 1 to {len(WRITER_SHARES)}, not {writers}")
        self.folder = Path(tempfile.mkdtemp(prefix="rsrl-figures-"))
        self._formats, *self._helper_formats = WRITER_SHARES[writers - 1]
        self._helpers: list[subprocess.Popen[bytes]] = []
        self._closing = threading.Event()
        self._abandon = threading.Event()
        self._failure: BaseException | None = None
        self._thread = threading.Thread(target=self._work, name="rsrl-figure-saver", daemon=True)

    @property
    def environment(self) -> dict[str, str]:
        """This process's environment, naming the folder: for the kernel that hands over."""
        return {**os.environ, JOBS_VARIABLE: str(self.folder)}

    @property
    def helpers(self) -> list[int]:
        """The process ids of the helpers writing a share of the formats."""
        return [helper.pid for helper in self._helpers]

    def __enter__(self) -> Saver:
        try:
            for formats in self._helper_formats:
                command = [sys.executable, "-m", __name__, str(os.getpid()), str(self.folder)]
                self._helpers.append(
                    subprocess.Popen([*command, *formats], stdin=subprocess.DEVNULL)
                )
        except BaseException:  # no process to start (a limit reached): leave nothing behind
            self._stop_helpers()
            shutil.rmtree(self.folder, ignore_errors=True)
            raise
        self._thread.start()
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        error: BaseException | None,
        trace: TracebackType | None,
    ) -> None:
        failures: list[BaseException | None] = []
        try:
            if kind is not None:
                self._abandon.set()
                self._stop_helpers()
            else:
                atomic_write(self.folder / CLOSING, lambda temporary: temporary.write_bytes(b""))
            self._closing.set()
            self._thread.join()
            failures.append(self._failure)
            for helper, formats in zip(self._helpers, self._helper_formats, strict=True):
                failures.append(_helper_failure(self.folder, formats, helper.wait()))
        finally:  # also when interrupted while waiting for the last files
            self._abandon.set()
            self._stop_helpers()
            shutil.rmtree(self.folder, ignore_errors=True)
        failure = next((f for f in failures if f is not None), None)
        if kind is None and failure is not None:
            raise failure

    def _stop_helpers(self) -> None:
        """Stop the helpers still running: asked first (SIGTERM: the file being written is
        removed), killed if they do not end within `HELPER_GRACE` seconds."""
        for helper in self._helpers:
            if helper.poll() is None:
                helper.terminate()
        for helper in self._helpers:
            try:
                helper.wait(HELPER_GRACE)
            except subprocess.TimeoutExpired:
                helper.kill()
                helper.wait()

    def _work(self) -> None:
        import matplotlib  # noqa: F401  (while the kernel starts)

        def abandoned() -> bool:
            return self._abandon.is_set() or _failed(self.folder)

        try:
            write_jobs(self.folder, self._formats, self._closing.wait, abandoned)
        except BaseException as failure:  # raised in the rendering thread
            self._failure = failure
            with contextlib.suppress(OSError):  # the mark only stops the helpers sooner
                atomic_write(self.folder / f"thread{FAILURE_SUFFIX}", lambda t: t.write_bytes(b""))


def write_jobs(
    folder: Path,
    formats: Sequence[str],
    closing: Callable[[float], bool],
    abandoned: Callable[[], bool],
) -> None:
    """Write `formats` of each job in `folder`, in the order they were handed over, until
    `closing(seconds)` (which waits up to that long) says the last job is in; then one last
    look. Stops at the first failure (raised) or once `abandoned()`."""
    written: set[str] = set()
    while True:
        last = closing(POLL_SECONDS)
        for job in sorted(folder.glob(f"*{JOB_SUFFIX}"), key=_order):
            if abandoned():
                return
            if job.name not in written:
                write_files(pickle.loads(job.read_bytes()), formats)
                written.add(job.name)
        if last:
            return


def help_write(parent: int, folder: Path, formats: Sequence[str]) -> int:
    """A helper's work: `formats` of every job in `folder` until its saver closes. It ends with
    the saver's process `parent` (`processes.bind_to_parent`, which also leaves Ctrl-C to it),
    stops at another writer's failure, and on SIGTERM removes the file it is writing. Its own
    failure is left pickled in the folder for the saver to raise. Returns the exit status."""
    bind_to_parent(parent)
    signal.signal(signal.SIGTERM, _exit_on_request)
    # At the kernel's priority: lowered (nice 10), it got little of the cores while the kernel
    # ran, and its PDFs were a page's last 1.3-1.5 s, one core idle (fig2's page, six pairs:
    # 6.6-7.4 s lowered, 6.3-6.6 s not).
    import matplotlib  # noqa: F401  (while the kernel starts)

    def stopped() -> bool:
        return not folder.is_dir() or _failed(folder)

    def closing(seconds: float) -> bool:
        if not (folder / CLOSING).exists() and not stopped():
            time.sleep(seconds)
        return (folder / CLOSING).exists() or stopped()

    try:
        write_jobs(folder, formats, closing, stopped)
    except Exception as failure:
        recorded = _pickled(failure)
        atomic_write(_failure_file(folder, formats), lambda t: t.write_bytes(recorded))
        return 1
    return 0


def _exit_on_request(signum: int, frame: FrameType | None) -> None:
    raise SystemExit(128 + signum)


def _pickled(failure: Exception) -> bytes:
    """`failure` pickled so that it unpickles; else its words, as a RuntimeError."""
    try:
        recorded = pickle.dumps(failure)
        pickle.loads(recorded)
    except Exception:  # e.g. an exception whose arguments do not rebuild it
        recorded = pickle.dumps(RuntimeError(f"{type(failure).__name__}: {failure}"))
    return recorded


def _failed(folder: Path) -> bool:
    """Whether a writer of `folder` has failed: then the others start no other job."""
    return any(folder.glob(f"*{FAILURE_SUFFIX}"))


def _failure_file(folder: Path, formats: Sequence[str]) -> Path:
    return folder / f"{'-'.join(formats)}{FAILURE_SUFFIX}"


def _helper_failure(folder: Path, formats: Sequence[str], status: int) -> BaseException | None:
    """What stopped the helper writing `formats`, as an exception; None when it did them all."""
    if status == 0:
        return None
    stopped = RuntimeError(
        f"the process writing the figures' {', '.join(formats)} files stopped (status {status})"
    )
    try:
        return pickle.loads(_failure_file(folder, formats).read_bytes())
    except (OSError, pickle.UnpicklingError, EOFError):
        return stopped


def _order(job: Path) -> tuple[str, int]:
    """A job's place: by the kernel that handed it over, then in the order it did."""
    kernel, _, number = job.stem.rpartition("-")
    return kernel, int(number)


if __name__ == "__main__":
    sys.exit(help_write(int(sys.argv[1]), Path(sys.argv[2]), sys.argv[3:]))
