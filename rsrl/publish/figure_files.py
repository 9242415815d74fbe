"""A figure's files (PNG, SVG, PDF), written in the kernel or beside it while it goes on.

Writing a figure in three formats is most of a page's figure time (the PDF's font embedding
alone takes a quarter to half a second), and a page's kernel runs on one core. So while a page
is rendered (`rsrl.publish.pages.execute`), `figures.save` lays each figure out in the kernel
(`plots.settle`) and hands it over: pickled with the matplotlib settings of the save, into the
folder that the environment variable `JOBS_VARIABLE` names. A `Saver` thread of the rendering
process writes each job's files as it comes, in the order they were handed over, and the page
is written only once every file is. The files are byte-identical to a save in the kernel. A
notebook run anywhere else (in Jupyter) has no such folder, and writes its figures itself.

This module loads matplotlib alone (no pyplot, no seaborn), and only once it writes or hands
over a figure; the saver loads it as the kernel starts, to be ready for the first figure.
"""

from __future__ import annotations

import itertools
import os
import pickle
import shutil
import tempfile
import threading
from collections.abc import Mapping
from functools import partial
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING, Any

from rsrl.files import atomic_write

if TYPE_CHECKING:
    from matplotlib.figure import Figure
    from matplotlib.transforms import Bbox

FIGURE_FORMATS = ("png", "svg", "pdf")
"""Formats a figure is saved in, in the order of the paths `write_files` returns."""
PNG_DPI = 200
"""Resolution of saved PNG files."""
JOBS_VARIABLE = "RSRL_FIGURE_JOBS"
"""Names the folder a page's kernel hands its figures to; unset, figures are written in place."""
JOB_SUFFIX = ".figure"
POLL_SECONDS = 0.05
"""How often the saver looks for a job handed over."""
_numbers = itertools.count()
"""Orders the jobs one kernel hands over."""

Settings = Mapping[str, Any]
"""matplotlib rc parameters."""
Metadata = Mapping[str, Mapping[str, Any]]
"""Per format, the metadata written into the file."""


def write_files(
    fig: Figure, directory: Path, stem: str, area: Bbox | None, rc: Settings, metadata: Metadata
) -> tuple[Path, ...]:
    """Write `fig` as `directory/stem`.png, .svg and .pdf (in that order, each atomically) with
    the `rc` settings in force, showing `area` (inches; None: the whole figure)."""
    import matplotlib as mpl

    paths = []
    with mpl.rc_context(dict(rc)):
        for fmt in FIGURE_FORMATS:
            write = partial(
                fig.savefig, format=fmt, dpi=PNG_DPI, metadata=dict(metadata[fmt]), bbox_inches=area
            )
            paths.append(atomic_write(Path(directory) / f"{stem}.{fmt}", write))
    return tuple(paths)


def jobs_folder() -> Path | None:
    """The folder figures are handed to, when a renderer asked for them (else None)."""
    named = os.environ.get(JOBS_VARIABLE)
    return Path(named) if named else None


def hand_over(
    fig: Figure,
    directory: Path,
    stem: str,
    area: Bbox | None,
    rc: Settings,
    metadata: Metadata,
    jobs: Path,
) -> None:
    """Leave `write_files`' job for `fig` in the folder `jobs`, as one whole file.

    `rc` is applied over the settings in force here, all of which go with the job; the
    figure goes without its pyplot window, so that the saver never starts pyplot."""
    import matplotlib as mpl

    settings = {k: v for k, v in mpl.rcParams.items() if k != "backend"} | dict(rc)
    manager, fig.canvas.manager = fig.canvas.manager, None
    try:
        job = pickle.dumps(
            (fig, str(Path(directory).resolve()), stem, area, settings, metadata),
            protocol=pickle.HIGHEST_PROTOCOL,
        )
    finally:
        fig.canvas.manager = manager
    name = f"{os.getpid()}-{next(_numbers):06d}{JOB_SUFFIX}"
    atomic_write(Path(jobs) / name, lambda temporary: temporary.write_bytes(job))


class Saver:
    """Writes the figure jobs handed to a folder of its own, in a thread, as they come.

    Used as a context: on leaving it normally every job handed over is written, and the first
    failure to write one is raised; leaving it on an exception abandons the jobs not started.
    """

    def __init__(self) -> None:
        self.folder = Path(tempfile.mkdtemp(prefix="rsrl-figures-"))
        self._closing = threading.Event()
        self._abandon = threading.Event()
        self._failure: BaseException | None = None
        self._thread = threading.Thread(target=self._work, name="rsrl-figure-saver", daemon=True)

    @property
    def environment(self) -> dict[str, str]:
        """This process's environment, naming the folder: for the kernel that hands over."""
        return {**os.environ, JOBS_VARIABLE: str(self.folder)}

    def __enter__(self) -> Saver:
        self._thread.start()
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        error: BaseException | None,
        trace: TracebackType | None,
    ) -> None:
        if kind is not None:
            self._abandon.set()
        self._closing.set()
        self._thread.join()
        shutil.rmtree(self.folder, ignore_errors=True)
        if kind is None and self._failure is not None:
            raise self._failure

    def _work(self) -> None:
        import matplotlib  # noqa: F401  (while the kernel starts)

        while True:
            closing = self._closing.wait(POLL_SECONDS)  # then a last look finds every job
            for job in sorted(self.folder.glob(f"*{JOB_SUFFIX}"), key=_order):
                if self._abandon.is_set():
                    return
                if self._failure is None:
                    try:
                        write_files(*_read(job))
                    except BaseException as failure:  # raised in the rendering thread
                        self._failure = failure
                job.unlink(missing_ok=True)
            if closing:
                return


def _order(job: Path) -> tuple[str, int]:
    """A job's place: by the kernel that handed it over, then in the order it did."""
    kernel, _, number = job.stem.rpartition("-")
    return kernel, int(number)


def _read(job: Path) -> tuple[Figure, Path, str, Bbox | None, Settings, Metadata]:
    fig, directory, stem, area, settings, metadata = pickle.loads(job.read_bytes())
    return fig, Path(directory), stem, area, settings, metadata
