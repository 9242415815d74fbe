"""Notebooks to HTML reports, the CSV tables, and the index page, for any experiment.

A `Report` (`rsrl.publish.study`) names a notebook file, the experiment tables it reads and
the parameters it is executed with. Any experiment gets one from the generic sweep notebook
(`sweep_report`), which ships in this package (`study.NOTEBOOKS`); a client such as the paper
(`rsrl.paper.reports`) adds notebooks of its own from its own package folder. So a page renders
from an installed package as from the checkout, whose top-level `notebooks/` only links to
these files for a person to open. Each notebook is executed headlessly with nbclient on the
project's kernel (`KERNEL`, installed by `make install`; where it is not installed, as after
`pip install`, on ipykernel's kernel of the interpreter running rsrl), with a timeout per cell;
values for its cell tagged ``parameters`` are injected in a cell right after it, as papermill
does. The HTML hides code and ends with the provenance of what it shows.

A page records a fingerprint of everything it was computed from (the notebook, the package code
it runs: the modules it imports, transitively, not the rest of the package; the data files'
contents and the analysis version of their derived tables, the parameters, the dependency
versions); rendering a page whose fingerprint is unchanged does nothing. Independent pages
render in parallel processes.
"""

from __future__ import annotations

import asyncio
import atexit
import contextlib
import hashlib
import html
import json
import os
import re
import sys
import tempfile
import threading
import time
from collections import Counter
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from functools import cache
from multiprocessing import get_context
from pathlib import Path
from typing import TYPE_CHECKING, Any

import nbformat
import pandas as pd
from tqdm import tqdm

from rsrl.execution import derived, results, sources
from rsrl.execution.registry import Experiment
from rsrl.execution.store import read_metadata
from rsrl.execution.verify import verify_table
from rsrl.files import atomic_write, file_digest
from rsrl.provenance import dependency_versions, git_commit, package_version
from rsrl.publish import figure_files, reading
from rsrl.publish.study import Report, Study, sweep_report
from rsrl.statistics import claims, comparisons, endpoints, inference, summaries

if TYPE_CHECKING:
    from nbclient import NotebookClient
    from nbconvert import HTMLExporter
    from traitlets.config import Config

KERNEL = "rsrl"
CELL_TIMEOUT = 600
FAILED_DIR = Path(tempfile.gettempdir()) / "rsrl-failed"
"""Where a notebook that failed is saved, executed up to the failing cell."""
PACKAGE = Path(__file__).resolve().parents[1]
"""The installed `rsrl` package folder, whose files are what a page's code is."""
TABLE_FILES = ("convergence.csv", "claims.csv", "claims_sensitivity.csv")
"""What `write_report_tables` writes under the tables folder."""
STAMP = ".inputs"
"""The fingerprint of the tables' inputs, beside them."""
FINGERPRINT = re.compile(r'<meta name="rsrl-inputs" content="([0-9a-f]+)">')
REMOVE_TAG = "remove"
INDEX = "index"
"""The index page's name (`reports/index.html`), which no other page may take."""
TITLE = re.compile(r'<meta name="rsrl-title" content="([^"]*)">')
SECONDS = re.compile(r'<meta name="rsrl-seconds" content="([0-9.]+)">')
"""How long a page's last rendering took: when pages are rendered in parallel, the longest
start first (`render_all`)."""
EXTERNAL_SCRIPT = re.compile(r'<script src="https?://[^"]*">\s*</script>\n?')
"""A script the HTML template loads from the web."""


def resolve(
    names: Iterable[str],
    named: Mapping[str, Report],
    experiments: Mapping[str, Experiment],
    data: Path,
) -> list[Report]:
    """The reports called `names`: a named report, else the sweep report of that experiment.

    An experiment is one of the registry's, or any results table ``data/NAME.parquet`` (a run
    of ``rsrl run --map``, say), titled as its metadata says.
    """
    chosen = []
    for name in names:
        table = Path(data) / f"{name}.parquet"
        if name in named:
            chosen.append(named[name])
        elif name in experiments:
            chosen.append(sweep_report(name, experiments[name].title))
        elif table.is_file():
            title = verify_table(table, name, experiments).metadata.get("title", name)
            chosen.append(sweep_report(name, str(title)))
        else:
            found = sorted(p.stem for p in Path(data).glob("*.parquet"))
            allowed = ", ".join(dict.fromkeys([*named, *experiments, *found]))
            raise KeyError(f"unknown report {name!r}; allowed: {allowed}")
    return chosen


MARKDOWN_SPECIAL = re.compile(r"([\\`*_{}\[\]()#+\-.!|~<>$])")
"""ASCII punctuation that Markdown may read as markup (``$`` opens math in a notebook's page):
escaped by a backslash in plain text."""


def markdown_text(text: object) -> str:
    """`text` (a user's title, a map name) as plain inline Markdown: HTML's special characters
    as entities, Markdown's escaped, line breaks as one space, so it shows as written and
    runs as nothing."""
    plain = html.escape(" ".join(str(text).split()), quote=False)
    return MARKDOWN_SPECIAL.sub(r"\\\1", plain)


def markdown_block(text: object) -> str:
    """`text` declared as Markdown (an experiment's description): its Markdown kept, any raw
    HTML in it shown as text rather than run."""
    return html.escape(str(text), quote=False)


def markdown_rows(frame: pd.DataFrame) -> pd.DataFrame:
    """`frame` with every text cell as `markdown_text`, for Markdown made from its rows."""
    text = [c for c in frame.columns if pd.api.types.is_string_dtype(frame[c].dtype)]
    return frame.assign(**{c: frame[c].map(markdown_text, na_action="ignore") for c in text})


def sweep_heading(sweep: results.Sweep) -> str:
    """A sweep page's heading as Markdown: its title, its description and what its table holds,
    each user string escaped for where it lands."""
    runs, metadata = sweep.runs, sweep.metadata
    maps = ", ".join(markdown_text(name) for name in dict.fromkeys(runs["map"]))
    size = (
        f"{runs['config_id'].nunique()} configurations on {maps}, "
        f"{metadata.get('seeds', '?')} runs each, {metadata.get('episodes', '?')} learning "
        f"episodes per run (root seed {metadata.get('root_seed', '?')})."
    )
    parts = (f"# {markdown_text(sweep.title)}", markdown_block(sweep.description), size)
    return "\n\n".join(part for part in parts if part)


def figures_folder(figures: str | Path | None, experiment: str) -> Path | None:
    """Where a sweep page saves experiment `experiment`'s figures: a folder of its own under
    `figures` (``experiments/NAME``), where no other page's or map's figure can take its name;
    None (nothing saved) when `figures` is None."""
    return None if figures is None else Path(figures) / "experiments" / experiment


def parameters_cell_index(notebook: nbformat.NotebookNode) -> int:
    """Index of the cell tagged ``parameters``."""
    for index, cell in enumerate(notebook.cells):
        if "parameters" in cell.get("metadata", {}).get("tags", []):
            return index
    raise ValueError("the notebook has no cell tagged 'parameters'")


def declared_parameters(path: Path) -> set[str]:
    """The names the notebook's ``parameters`` cell assigns (the values it can be given)."""
    notebook = nbformat.read(path, as_version=4)
    source = notebook.cells[parameters_cell_index(notebook)].source
    return set(re.findall(r"^([A-Za-z_]\w*)\s*=", source, flags=re.MULTILINE))


def inject_parameters(notebook: nbformat.NotebookNode, parameters: Mapping[str, Any]) -> None:
    """Insert a cell assigning `parameters` right after the ``parameters`` cell."""
    if not parameters:
        return
    source = "\n".join(f"{name} = {value!r}" for name, value in parameters.items())
    cell = nbformat.v4.new_code_cell(source, metadata={"tags": ["injected-parameters"]})
    notebook.cells.insert(parameters_cell_index(notebook) + 1, cell)


class NotebookError(RuntimeError):
    """A notebook's cell failed; the message is one line naming the notebook, cell and copy."""


def _failed_cell(notebook: nbformat.NotebookNode) -> tuple[int, str]:
    """(1-based index, "Name: value") of the first cell whose outputs hold an error."""
    for index, cell in enumerate(notebook.cells, start=1):
        for output in cell.get("outputs", []):
            if output.get("output_type") == "error":
                return index, f"{output.get('ename')}: {output.get('evalue')}"
    return 0, "no cell recorded the error"


def _kernel_config(sockets: Path) -> Config:
    """Kernel manager settings: local sockets (IPC) where the OS has them, so nothing is sent
    over TCP in plain text; Windows keeps TCP."""
    from traitlets.config import Config

    if os.name != "posix":
        return Config()
    return Config({"KernelManager": {"transport": "ipc", "ip": str(sockets / "kernel")}})


def kernel_for(name: str) -> str:
    """`name`, or ipykernel's own kernel when `name` is `KERNEL` and that is not installed.

    `make install` registers `KERNEL` for the checkout's environment (so JupyterLab offers
    it); a `pip install` registers none, and ipykernel's kernel (``python3``) runs on the
    interpreter that runs rsrl, which is the one the package was installed into.
    """
    from jupyter_client.kernelspec import NATIVE_KERNEL_NAME, KernelSpecManager

    if name != KERNEL or name in KernelSpecManager().find_kernel_specs():
        return name
    return NATIVE_KERNEL_NAME


def execute(
    path: Path,
    parameters: Mapping[str, Any] | None = None,
    kernel: str = KERNEL,
    timeout: int = CELL_TIMEOUT,
    writers: int = 1,
) -> nbformat.NotebookNode:
    """The notebook at `path`, executed in its own folder with `parameters` injected.

    A failing cell raises `NotebookError` after the partially executed notebook is saved to
    `FAILED_DIR` for inspection. The figures the notebook saves are written by a thread of
    this process while the kernel goes on, with `writers` - 1 helper processes
    (`figure_files.Saver`), and all of them are written when this returns. Ctrl-C or SIGTERM
    meanwhile kills the kernel and is raised as it came (`_drive`).
    """
    from nbclient import NotebookClient  # the notebook machinery loads when a page runs
    from nbclient.exceptions import CellExecutionError, CellTimeoutError

    notebook = nbformat.read(path, as_version=4)
    inject_parameters(notebook, parameters or {})
    # nbconvert's imports and template, for the page, while the kernel starts (about 0.5 s).
    threading.Thread(target=_prepare_html_exporter, name="rsrl-html-exporter", daemon=True).start()
    with (
        tempfile.TemporaryDirectory(prefix="rsrl-kernel-") as sockets,
        figure_files.Saver(writers) as saver,
    ):
        client = NotebookClient(
            notebook, kernel_name=kernel_for(kernel), timeout=timeout,
            config=_kernel_config(Path(sockets)),
            resources={"metadata": {"path": str(path.parent)}},
            shutdown_kernel="immediate",  # its outputs and figures are in hand: nothing to wait for
        )  # fmt: skip
        try:
            _drive(client, saver.environment)
        except (CellExecutionError, CellTimeoutError) as error:
            saved = FAILED_DIR / path.name
            atomic_write(saved, lambda t: nbformat.write(notebook, t))
            index, reason = _failed_cell(notebook)
            if isinstance(error, CellTimeoutError):
                reason = f"no answer within {timeout} s"
            raise NotebookError(
                f"{path.name}: cell {index} failed ({reason}); "
                f"the partially executed notebook is {saved}"
            ) from None
    return notebook


KERNEL_STOP_SECONDS = 30.0
"""How long an interrupted page waits for its kernel client to see the kernel killed."""


def _drive(client: NotebookClient, environment: Mapping[str, str]) -> None:
    """`client.execute` in a thread of its own, this thread waiting for it.

    In the main thread nbclient takes SIGINT and SIGTERM for itself, and an interrupt there
    ended in an AssertionError of its clean-up, with a traceback. Off the main thread it takes
    neither, so they reach rsrl's own handling (`rsrl.processes.stopping_signals`): the kernel
    is killed, and the interrupt (KeyboardInterrupt, or Terminated) goes on up.
    """
    failures: list[BaseException] = []

    def work() -> None:
        try:
            client.execute(env=dict(environment))
        except BaseException as failure:  # raised in the waiting thread
            failures.append(failure)
        finally:
            asyncio.get_event_loop().close()  # this thread's own, made for nbclient

    thread = threading.Thread(target=work, name="rsrl-kernel-client", daemon=True)
    thread.start()
    try:
        while thread.is_alive():
            thread.join(0.1)
    except BaseException:
        _kill_kernel(client, thread)
        # nbclient's clean-up of a kernel that died under it can fail before it takes back the
        # clean-up it left for the interpreter's exit, which would then fail again, loudly.
        left_for_exit = getattr(client, "_cleanup_kernel", None)
        if left_for_exit is not None:
            atexit.unregister(left_for_exit)
        raise
    if failures:
        raise failures[0]


def _kill_kernel(client: NotebookClient, thread: threading.Thread) -> None:
    """Kill `client`'s kernel, wait for it to be gone (so that it hands over no figure after
    this) and remove its connection file; if it is still starting, first wait until it has
    started or `thread`, driving it, has ended.

    The signal that stops the page can also end the driving thread (a system call it waits in
    is interrupted) while the kernel goes on, so the kernel is killed whatever the thread does.
    """
    deadline = time.monotonic() + KERNEL_STOP_SECONDS
    while True:
        manager = client.km  # the driving thread's clean-up may drop it meanwhile
        process = getattr(getattr(manager, "provisioner", None), "process", None)
        if process is not None:
            process.kill()
            process.wait()
            manager.cleanup_connection_file()  # nbclient's clean-up, abandoned, would have
            return
        if not thread.is_alive() or time.monotonic() > deadline:
            return
        thread.join(0.1)


def to_html(notebook: nbformat.NotebookNode, title: str, footer: str = "") -> str:
    """HTML of an executed notebook, code cells hidden, `footer` (HTML) at the end.

    Cells tagged ``remove`` (notes for a reader of the notebook itself) are left out, and so
    are the template's scripts from the web (require.js, MathJax), which no page uses: a page
    is whole offline, and a browser shows no failed load.
    """
    notebook.metadata["title"] = title
    body, _ = _html_exporter().from_notebook_node(notebook)
    body = EXTERNAL_SCRIPT.sub("", body)
    return body.replace("</body>", f"{footer}\n</body>", 1)


_exporter_lock = threading.Lock()


def _prepare_html_exporter() -> None:
    """`_html_exporter` ahead of need; a failure is left for `to_html` to raise, once."""
    with contextlib.suppress(Exception):
        _html_exporter()


def _html_exporter() -> HTMLExporter:
    """`to_html`'s exporter, its template compiled: made once a process (`execute` starts it
    in a thread while the kernel starts)."""
    with _exporter_lock:
        return _made_html_exporter()


@cache
def _made_html_exporter() -> HTMLExporter:
    from nbconvert import HTMLExporter
    from nbconvert.preprocessors import TagRemovePreprocessor

    exporter = HTMLExporter(
        exclude_input=True, exclude_input_prompt=True, exclude_output_prompt=True
    )
    exporter.register_preprocessor(
        TagRemovePreprocessor(remove_cell_tags={REMOVE_TAG}, enabled=True), enabled=True
    )
    exporter.template  # noqa: B018  (loads and compiles it)
    return exporter


def page_code(notebook: Path, study: str = "") -> str:
    """A hash of the package code `notebook` runs: the modules its cells import, transitively
    (read with ast, `rsrl.execution.sources`), with the `study` it is given (an import path the
    notebook loads by name) and the study's own modules; the package's other files do not count."""
    cells = nbformat.read(notebook, as_version=4).cells
    roots = sources.notebook_imports(c.source for c in cells if c.cell_type == "code")
    studied = [study.partition(":")[0]] if study else []
    packages = {PACKAGE.name, *(name.split(".")[0] for name in studied)}
    return sources.code_digest(sources.module_files({*roots, *studied}, packages))


def module_code(module: str) -> str:
    """A hash of the package code module `module` runs (its imports, transitively)."""
    return sources.code_digest(sources.module_files([module], [PACKAGE.name]))


def refresh_derived(
    chosen: Sequence[Report], data: Path, registry: Mapping[str, Experiment]
) -> None:
    """Bring the derived tables of every table the `chosen` pages read up to date, here and
    once, before the pages render in parallel (each would otherwise compute them itself)."""
    for path in dict.fromkeys(path for report in chosen for path in page_inputs(report, data)):
        derived.refresh(path, results.derived_kinds(registry.get(path.stem)))


def page_inputs(report: Report, data: Path) -> list[Path]:
    """The experiment tables `report` reads; a missing one is a `FileNotFoundError`."""
    paths = [data / f"{experiment}.parquet" for experiment in report.experiments]
    for path in paths:
        if not path.is_file():
            raise FileNotFoundError(
                f"{data}: no {path.name}; run `rsrl run {' '.join(report.experiments)}` first"
            )
    return paths


def provenance_footer(files: Sequence[Path]) -> str:
    """HTML: package version, git commit (dirty flag), each data file's hash, seeds, episodes."""
    rows = []
    for path in files:
        metadata = read_metadata(path)
        rows.append(
            f"<li><code>{html.escape(path.name)}</code> sha256 {file_digest(path)[:16]}…, "
            f"{metadata.get('seeds', '?')} seeds (root seed {metadata.get('root_seed', '?')}), "
            f"{metadata.get('episodes', '?')} learning episodes, written by rsrl "
            f"{html.escape(str(metadata.get('package_version', '?')))} at commit "
            f"{html.escape(str(metadata.get('git_commit', '?'))[:12])}</li>"
        )
    return (
        "<footer style='margin: 2rem auto; max-width: 75rem; font-size: small; color: #555'>"
        f"<hr>Rendered by rsrl {html.escape(package_version())} at commit "
        f"<code>{html.escape(git_commit())}</code>. Data:<ul>{''.join(rows)}</ul></footer>"
    )


def fingerprint(
    code: str, files: Sequence[Path], parameters: Mapping[str, Any], extra: Sequence[Path]
) -> str:
    """A hash of everything a page is computed from: the package `code` it runs (`page_code`),
    the data `files` and the version of the analysis their derived tables hold, the `extra`
    files it reads (registries), its parameters and the dependencies' versions; equal
    fingerprints give equal pages (but for the time a rendering took, `SECONDS`)."""
    identity = {
        "code": code,
        "data": [file_digest(path) for path in files],
        "analysis": derived.analysis_version(),
        "extra": [file_digest(path) for path in extra],
        "parameters": {k: str(v) for k, v in parameters.items()},
        "dependencies": dependency_versions(),
        "version": package_version(),
    }
    return hashlib.sha256(json.dumps(identity, sort_keys=True).encode()).hexdigest()


def _recorded(page: Path, pattern: re.Pattern[str]) -> str | None:
    try:
        head = page.read_text(encoding="utf-8", errors="replace")[:4096]
    except OSError:
        return None
    found = pattern.search(head)
    return found.group(1) if found else None


@dataclass(frozen=True)
class Rendered:
    """What rendering one page did: its path, whether it was already fresh, how long it took."""

    path: Path
    fresh: bool
    seconds: float


def render(
    report: Report,
    reports: Path,
    data: Path,
    parameters: Mapping[str, Any] | None = None,
    registries: Sequence[Path] = (),
    study: str = "",
    kernel: str = KERNEL,
    force: bool = False,
    writers: int = 1,
) -> Rendered:
    """Execute `report`'s notebook into `reports/<name>.html`, unless its inputs are unchanged.

    The notebook gets `report.parameters`, `parameters`, the data and figure folders, the
    registry files and the study's import path (`study`), those of them it declares; the page
    records their fingerprint and ends with their provenance. `force` renders even when the
    fingerprint is unchanged. Its figure files are written by `writers` (`execute`).
    """
    started = time.perf_counter()
    files, values, stamp = _inputs(report, reports, data, parameters, registries, study)
    page = reports / f"{report.name}.html"
    if not force and _recorded(page, FINGERPRINT) == stamp:
        return Rendered(page, True, time.perf_counter() - started)
    notebook = report.notebook
    executed = execute(notebook, values, kernel, writers=writers)
    meta = (
        f'<meta name="rsrl-inputs" content="{stamp}">'
        f'<meta name="rsrl-title" content="{html.escape(report.title)}">'
    )
    text = to_html(executed, report.title, provenance_footer(files))
    seconds = time.perf_counter() - started
    meta += f'<meta name="rsrl-seconds" content="{seconds:.1f}">'
    text = text.replace("<head>", f"<head>\n{meta}", 1)
    atomic_write(page, lambda t: t.write_text(text, encoding="utf-8"))
    return Rendered(page, False, seconds)


def _inputs(
    report: Report,
    reports: Path,
    data: Path,
    parameters: Mapping[str, Any] | None = None,
    registries: Sequence[Path] = (),
    study: str = "",
) -> tuple[list[Path], dict[str, Any], str]:
    """What `render` computes `report`'s page from: its data files, the parameter values its
    notebook declares, and their fingerprint with its notebook's and its code's."""
    files = page_inputs(report, data)
    notebook = report.notebook
    offered = {
        **report.parameters,
        **(parameters or {}),
        "data_dir": str(data.resolve()),
        "figures_dir": str((reports / "figures").resolve()),
        "registries": [str(Path(p).resolve()) for p in registries],
        "study": study,
    }
    declared = declared_parameters(notebook)
    values = {name: value for name, value in offered.items() if name in declared}
    code = page_code(notebook.resolve(), study if "study" in declared else "")
    return files, values, fingerprint(f"{file_digest(notebook)}:{code}", files, values, registries)


def _fresh(report: Report, reports: Path, data: Path, **arguments: Any) -> Rendered | None:
    """`render`'s answer for a page whose inputs are unchanged, without a process of its own;
    None when it is to be rendered."""
    started = time.perf_counter()
    if arguments.get("force"):
        return None
    known = {k: v for k, v in arguments.items() if k in ("parameters", "registries", "study")}
    stamp = _inputs(report, reports, data, **known)[2]
    page = reports / f"{report.name}.html"
    fresh = _recorded(page, FINGERPRINT) == stamp
    return Rendered(page, True, time.perf_counter() - started) if fresh else None


def render_all(
    chosen: Sequence[Report],
    jobs: int,
    on_done: Callable[[Report, Rendered], None],
    progress: bool | None = None,
    **arguments: Any,
) -> list[Rendered]:
    """`render` every report, `jobs` at a time in separate processes; `on_done` as each ends.

    Jobs left over when fewer pages than jobs are stale write figure files (one page on two
    jobs: its PDFs in a process of their own, `figure_files.Saver`). With `progress` (default:
    when stderr is a terminal) a bar on stderr shows the pages done of all, the time taken and
    the time left; `on_done`'s lines are written around it."""
    show = sys.stderr.isatty() if progress is None else progress
    with tqdm(total=len(chosen), unit="page", disable=not show, desc="rsrl report") as bar:

        def finished(report: Report, rendered: Rendered) -> None:
            with bar.external_write_mode():
                on_done(report, rendered)
            bar.update()

        # Fresh pages are known here, without starting a process for them.
        checked = {report.name: _fresh(report, **arguments) for report in chosen}
        stale = [report for report in chosen if checked[report.name] is None]
        spare = jobs // max(len(stale), 1)
        writers = min(max(spare, 1), len(figure_files.WRITER_SHARES))
        if jobs <= 1 or len(stale) <= 1:
            results = []
            for report in chosen:
                results.append(checked[report.name] or render(report, writers=writers, **arguments))
                finished(report, results[-1])
            return results
        workers = min(jobs, len(stale))
        with ProcessPoolExecutor(workers, mp_context=get_context("spawn")) as pool:
            futures = {
                report.name: pool.submit(render, report, writers=writers, **arguments)
                for report in longest_first(stale, arguments["reports"], arguments["data"])
            }
            done = {}
            for report in chosen:  # in order, so that messages read as a list
                done[report.name] = checked[report.name] or futures[report.name].result()
                finished(report, done[report.name])
        return [done[report.name] for report in chosen]


def longest_first(chosen: Sequence[Report], reports: Path, data: Path) -> list[Report]:
    """`chosen` in the order to start them on parallel jobs: the longest first, so that the
    last to start is short and no job waits long for another (on two jobs, rendering every
    page of the paper's study took 38 s in the order of the study, where the pages' own times
    add up to 59 s). A page never rendered comes first, by the bytes of its data (the beyond
    page reads every table); then the others, by the seconds their pages record of their last
    rendering."""

    def expected(report: Report) -> tuple[bool, float]:
        recorded = _recorded(Path(reports) / f"{report.name}.html", SECONDS)
        if recorded is not None:
            return False, float(recorded)
        return True, float(sum(path.stat().st_size for path in page_inputs(report, data)))

    return sorted(chosen, key=expected, reverse=True)


def write_report_tables(
    data: Path,
    tables: Path,
    experiments: Sequence[Experiment],
    n_boot: int = inference.N_BOOTSTRAP,
    seed: int = 0,
    jobs: int = 1,
) -> tuple[Path, ...]:
    """`convergence.csv`, `claims.csv` and `claims_sensitivity.csv` over `experiments`.

    Convergence rows for every configuration, and every claim the experiments declare,
    decided on their tables under `data` (Holm within each experiment); the tolerance
    sensitivity for the experiments on named maps (a map-family study would need its claims
    recomputed four times). Nothing is written (and nothing returned) when the
    tables exist and their inputs' fingerprint, kept in `tables/.inputs`, is unchanged.

    Each experiment's part is a derived table kept beside its results; with `jobs` > 1 those
    not kept yet are computed that many experiments at a time, in processes of their own (the
    tables are the same: each part is computed by the same function, whoever computes it).
    """
    files = [data / f"{e.name}.parquet" for e in experiments]
    declared = [claim for experiment in experiments for claim in experiment.claims]
    stamp_path = tables / STAMP
    stamp = fingerprint(
        module_code(__name__), files, {"claims": declared, "n_boot": n_boot, "seed": seed}, ()
    )
    outputs = tuple(tables / name for name in TABLE_FILES)
    if all(p.is_file() for p in outputs) and _read_stamp(stamp_path) == stamp:
        return ()
    if jobs > 1 and len(experiments) > 1:
        _keep_decided(experiments, data, n_boot, seed, jobs)
    configs, decided, sensitivities = [], [], []
    for experiment in experiments:
        table = data / f"{experiment.name}.parquet"
        outcome = results.decide(experiment, table, n_boot=n_boot, seed=seed)
        configs.append(derived.config_summary(table, n_boot=n_boot, seed=seed))
        decided.append(outcome.claims)
        sensitivities.append(outcome.sensitivity)
    frames = {
        "convergence": summaries.convergence_table(pd.concat(configs, ignore_index=True)),
        "claims": pd.concat(decided, ignore_index=True),
        "claims_sensitivity": results.concat_sensitivity(sensitivities),
    }
    paths = []
    for stem, frame in frames.items():
        text = frame.to_csv(index=False)
        paths.append(atomic_write(tables / f"{stem}.csv", lambda t, text=text: t.write_text(text)))
    atomic_write(stamp_path, lambda t: t.write_text(stamp))
    return tuple(paths)


def _keep_decided(
    experiments: Sequence[Experiment], data: Path, n_boot: int, seed: int, jobs: int
) -> None:
    """Decide each experiment's claims, their sensitivity and its summary, `jobs` experiments
    at a time (the largest tables first), each kept beside its table for the reading after."""
    order = sorted(experiments, key=lambda e: -(data / f"{e.name}.parquet").stat().st_size)
    with ProcessPoolExecutor(min(jobs, len(order)), mp_context=get_context("spawn")) as pool:
        for done in [pool.submit(_decide, e, data, n_boot, seed) for e in order]:
            done.result()


def _decide(experiment: Experiment, data: Path, n_boot: int, seed: int) -> None:
    table = data / f"{experiment.name}.parquet"
    results.decide(experiment, table, n_boot=n_boot, seed=seed)
    derived.config_summary(table, n_boot=n_boot, seed=seed)


def _read_stamp(path: Path) -> str | None:
    try:
        return path.read_text().strip()
    except OSError:
        return None


def rendered_pages(reports: Path, order: Sequence[str]) -> list[tuple[str, str]]:
    """(name, title) of every page rendered under `reports`: those in `order` first."""
    found = {
        page.stem: html.unescape(title)
        for page in sorted(reports.glob("*.html"))
        if (title := _recorded(page, TITLE)) is not None
    }
    return [(n, found[n]) for n in order if n in found] + [
        (n, t) for n, t in found.items() if n not in order
    ]


def write_index(
    reports: Path,
    tables: Path,
    study: Study,
    data_files: Sequence[Path],
    families: Mapping[str, str] | None = None,
    registry: Mapping[str, Experiment] | None = None,
    force: bool = False,
) -> Rendered:
    """`reports/index.html`: the study's title and introduction, then its verdicts drawn.

    First the verdict matrix: a row per claim and map (its statement beside it, linked to the
    page section that shows its evidence), a column per endpoint and count, each cell coloured
    and named by its verdict, the effect and its horizon on hover. Claims tested map by map on
    a family of maps (`families`: map name -> family) get a strip per claim and family, a mark
    per map, sorted by verdict. Then a link to every page rendered (the study's in its order,
    then the others), and, folded, the verdicts' sensitivity to the convergence tolerance
    drawn the same way and every claim row as a table. The full tables are under `tables/`
    (`claims.csv`, `claims_sensitivity.csv`, and `FAMILY_SHARES`, written here). `registry`
    (default: the study's) gives the claims' statements and the experiments' titles.

    Like a page, the index records the fingerprint of what it is drawn from (the claim tables,
    the data files, the pages' titles and evidence anchors, the statements, the code) and is
    left alone while that is unchanged, unless `force`.
    """
    started = time.perf_counter()
    families = dict(families or {})
    registry = study.registry() if registry is None else registry
    texts = claims.claim_texts(c for e in registry.values() for c in e.claims)
    listed = rendered_pages(reports, list(study.pages))
    words = _Words(
        texts, {n: e.title for n, e in registry.items()}, _evidence_links(reports, listed)
    )
    claim_tables = [tables / "claims.csv", tables / "claims_sensitivity.csv"]
    drawn_from = {
        "study": (study.title, study.introduction),
        "families": sorted(families.items()),
        "words": [sorted(w.items()) for w in (words.texts, words.titles, words.links)],
        "pages": listed,
    }
    stamp = fingerprint(module_code(__name__), [*claim_tables, *data_files], drawn_from, ())
    index = reports / f"{INDEX}.html"
    all_rows = pd.read_csv(claim_tables[0])
    on_family = all_rows["map"].isin(list(families))
    whole = not on_family.any() or (tables / FAMILY_SHARES).is_file()
    if not force and whole and _recorded(index, FINGERPRINT) == stamp:
        return Rendered(index, True, time.perf_counter() - started)
    rows, per_map = all_rows[~on_family], all_rows[on_family]
    columns = _matrix_columns(all_rows)
    sensitivity = pd.read_csv(claim_tables[1])
    strips = ""
    if not per_map.empty:
        shares = comparisons.verdict_shares(per_map, families.get, texts)
        atomic_write(tables / FAMILY_SHARES, lambda t: t.write_text(shares.to_csv(index=False)))
        strips = FAMILY_TEMPLATE.format(
            matrix=_family_matrix(per_map, families, columns, words),
            table=_reading_html(shares),
            shares=FAMILY_SHARES,
        )
    page = INDEX_TEMPLATE.format(
        stamp=stamp,
        title=html.escape(study.title),
        introduction=study.introduction,
        legend=_legend(),
        matrix=_matrix(rows, columns, words),
        families=strips,
        rows=_reading_html(rows[list(INDEX_COLUMNS)]),
        links="\n".join(
            f"<li><a href='{html.escape(name)}.html'>{html.escape(title)}</a></li>"
            for name, title in listed
        ),
        sensitivity=_sensitivity_matrix(sensitivity, columns, words),
        tolerances=", ".join(c.removeprefix("tolerance ") for c in _tolerances(sensitivity)),
        footer=provenance_footer(data_files),
        alpha=claims.ALPHA,
        window=endpoints.WINDOW,
        tolerance=endpoints.TOLERANCE,
        plateau=endpoints.TAIL,
        correction=claims.CORRECTION,
    )
    atomic_write(index, lambda t: t.write_text(page, encoding="utf-8"))
    return Rendered(index, False, time.perf_counter() - started)


FAMILY_SHARES = "family_verdict_shares.csv"
"""The share of maps by verdict per family claim, written beside the claim tables."""
INDEX_COLUMNS = (
    "claim", "map", "endpoint", "count", "verdict", "test", "p_supports_holm", "p_opposes_holm",
    "wins", "losses", "undecidable", "effect", "criterion", "evidence",
)  # fmt: skip
"""The columns of the claim rows shown on the index (claims.csv has the raw p-values too)."""
EVIDENCE = re.compile(r"""id=["']evidence-([^"']+)["']""")
"""The anchor a page puts where it shows an experiment's claims decided (``evidence-NAME``)."""

Column = tuple[str, str]
"""A column of the verdict matrix: (endpoint, count)."""


@dataclass(frozen=True)
class _Words:
    """What the matrices say beside the verdicts: each claim's statement, each experiment's
    title, and the link to the page section with each experiment's evidence."""

    texts: Mapping[str, str]
    titles: Mapping[str, str]
    links: Mapping[str, str]


def _evidence_links(reports: Path, listed: Sequence[tuple[str, str]]) -> dict[str, str]:
    """Experiment -> ``page.html#evidence-NAME``: the first of the `listed` pages (name, title)
    that holds the anchor where that experiment's claims are shown."""
    links: dict[str, str] = {}
    for name, _ in listed:
        text = (reports / f"{name}.html").read_text(encoding="utf-8", errors="replace")
        for anchor in EVIDENCE.findall(text):
            links.setdefault(html.unescape(anchor), f"{name}.html#evidence-{anchor}")
    return links


def _matrix_columns(rows: pd.DataFrame) -> list[Column]:
    """The (endpoint, count) pairs of `rows`, grouped by endpoint in order of appearance, the
    three counts of a time first within each."""
    pairs = list(dict.fromkeys(zip(rows["endpoint"], rows["count"], strict=True)))
    order = list(dict.fromkeys(endpoint for endpoint, _ in pairs))
    rank = {count: k for k, count in enumerate(claims.COUNTS)}
    return sorted(
        pairs, key=lambda p: (order.index(p[0]), rank.get(p[1], len(rank)), pairs.index(p))
    )


COUNT_HEADERS = {"runs": "runs that reach it"}
"""Matrix headers for the counts whose name in the claim rows is terse."""


def _legend() -> str:
    """The three verdicts as coloured marks with their meaning, and the mark of a row that
    describes."""
    meaning = {
        claims.REPRODUCED: "the test supports the claim",
        claims.CONTRADICTED: "it supports the opposite",
        claims.INCONCLUSIVE: "neither",
    }
    return (
        "<p class='legend'>"
        + " ".join(f"<span class='mark {v}'></span> <b>{v}</b>: {m}" for v, m in meaning.items())
        + "; <span class='mark reproduced descriptive'></span> pale and slanted: a row that"
        " describes rather than decides (the settling endpoint, each map of a family)</p>"
    )


def _header(columns: Sequence[Column], first: str) -> str:
    """Two header rows: the endpoints over their counts."""
    groups = [
        (e, sum(1 for c in columns if c[0] == e)) for e in dict.fromkeys(c[0] for c in columns)
    ]
    top = "".join(f"<th colspan='{n}' class='endpoint'>{html.escape(e)}</th>" for e, n in groups)
    below = "".join(
        f"<th class='count'>{html.escape(COUNT_HEADERS.get(c, c))}</th>" for _, c in columns
    )
    return (
        f"<thead><tr><th rowspan='2' class='claim'>{first}</th>{top}</tr><tr>{below}</tr></thead>"
    )


def _row_head(claim: str, where: str, experiment: str, words: _Words) -> str:
    """The first cell of a matrix row: claim and map, linked to its evidence, and the claim's
    statement."""
    name = f"{html.escape(claim)} · {html.escape(where)}"
    link = words.links.get(experiment)
    named = f"<a href='{html.escape(link)}'>{name}</a>" if link else name
    text = words.texts.get(claim, "")
    statement = (
        f"<span class='statement'>{html.escape(text)}</span>" if text and text != claim else ""
    )
    return f"<th class='claim' scope='row'>{named}{statement}</th>"


def _group_row(experiment: str, words: _Words, width: int) -> str:
    """A row naming the experiment whose claims follow."""
    title = words.titles.get(experiment, experiment)
    return f"<tr class='group'><th colspan='{width}'>{html.escape(title)}</th></tr>"


def _cell_title(row: Mapping[str, Any]) -> str:
    """What a cell says on hover: verdict, effect with its horizon, and the paired outcomes."""
    parts = [f"{row['verdict']}: {row.get('effect', '')}"]
    if pd.notna(row.get("horizon", float("nan"))):
        parts.append(f"horizon {row['horizon']:g}")
    if isinstance(row.get("evidence"), str):
        parts.append(row["evidence"])
    return html.escape("; ".join(str(p) for p in parts if p), quote=True)


def _verdict_cell(row: Mapping[str, Any] | None) -> str:
    """A matrix cell: the verdict, coloured, with its effect on hover (empty: not tested)."""
    if row is None:
        return "<td class='none'></td>"
    marked = row.get("descriptive", False)
    descriptive = " descriptive" if pd.notna(marked) and bool(marked) else ""
    verdict = html.escape(str(row["verdict"]))
    return f"<td class='{verdict}{descriptive}' title='{_cell_title(row)}'>{verdict}</td>"


def _matrix(
    rows: pd.DataFrame,
    columns: Sequence[Column],
    words: _Words,
    cell: Callable[[Mapping[str, Any] | None], str] = _verdict_cell,
) -> str:
    """A row per claim and map of `rows`, under a row naming each experiment, a cell per
    column drawn by `cell` from that column's row (None where the claim has none)."""
    present = set(zip(rows["endpoint"], rows["count"], strict=True))
    used = [c for c in columns if c in present]
    body, experiment = [], None
    for (claim, map_name), group in rows.groupby(["claim", "map"], sort=False):
        if group["experiment"].iloc[0] != experiment:
            experiment = group["experiment"].iloc[0]
            body.append(_group_row(experiment, words, len(used) + 1))
        cells = {(r["endpoint"], r["count"]): r for r in group.to_dict("records")}
        tds = "".join(cell(cells.get(column)) for column in used)
        body.append(f"<tr>{_row_head(claim, map_name, experiment, words)}{tds}</tr>")
    return (
        f"<table class='matrix'>{_header(used, 'claim · map')}<tbody>{''.join(body)}"
        "</tbody></table>"
    )


_ORDER = {claims.REPRODUCED: 0, claims.INCONCLUSIVE: 1, claims.CONTRADICTED: 2}


def _family_matrix(
    rows: pd.DataFrame, families: Mapping[str, str], columns: Sequence[Column], words: _Words
) -> str:
    """A strip per claim and family in each matrix column: a mark per map, sorted by verdict,
    the counts of each verdict under it."""
    frame = rows.assign(family=rows["map"].map(families))
    used = [c for c in columns if c in set(zip(frame["endpoint"], frame["count"], strict=True))]
    # Each strip's marks in verdict order (stable: the claim table's order within a verdict).
    ranked = frame.assign(rank=frame["verdict"].map(_ORDER)).sort_values("rank", kind="stable")
    strips: dict[tuple, list[dict[str, Any]]] = {}
    for record in ranked.to_dict("records"):
        place = (record["claim"], record["family"], record["endpoint"], record["count"])
        strips.setdefault(place, []).append(record)
    body, experiment = [], None
    for (claim, family), group in frame.groupby(["claim", "family"], sort=False):
        if group["experiment"].iloc[0] != experiment:
            experiment = group["experiment"].iloc[0]
            body.append(_group_row(experiment, words, len(used) + 1))
        tds = []
        for endpoint, count in used:
            chosen = strips.get((claim, family, endpoint, count), [])
            marks = "".join(
                f"<span class='{html.escape(str(r['verdict']))}' "
                f"title='{html.escape(r['map'])}: {_cell_title(r)}'>"
                "</span>"
                for r in chosen
            )
            tally = Counter(r["verdict"] for r in chosen)
            counts = " · ".join(
                f"<span class='n {v}'>{tally[v]}</span>" for v in _ORDER if v in tally
            )
            tds.append(
                f"<td><div class='strip'>{marks}</div><div class='tally'>{counts}</div></td>"
            )
        where = f"{family} ({group['map'].nunique()} maps)"
        body.append(f"<tr>{_row_head(claim, where, experiment, words)}{''.join(tds)}</tr>")
    return (
        f"<table class='matrix families'>{_header(used, 'claim · family')}<tbody>"
        f"{''.join(body)}</tbody></table>"
    )


def _tolerances(sensitivity: pd.DataFrame) -> list[str]:
    return [c for c in sensitivity.columns if str(c).startswith("tolerance")]


def _sensitivity_matrix(sensitivity: pd.DataFrame, columns: Sequence[Column], words: _Words) -> str:
    """The verdict matrix again, each cell a mark per convergence tolerance (in order)."""
    tolerances = _tolerances(sensitivity)

    def marks(row: Mapping[str, Any] | None) -> str:
        shown = "" if row is None else "".join(
            f"<span class='{html.escape(str(row[t]))}' title='{html.escape(f'{t}: {row[t]}')}'>"
            "</span>"
            for t in tolerances
        )  # fmt: skip
        return f"<td><div class='strip tolerances'>{shown}</div></td>"

    return _matrix(sensitivity, columns, words, marks)


def _reading_html(frame: pd.DataFrame) -> str:
    """`frame` as a whole table for reading (`rsrl.publish.reading.table_view`): headers in
    words, numbers rounded to what they mean, verdicts in their colours."""
    return reading.table_view(frame, drop=(), shown=len(frame))._repr_html_()


FAMILY_TEMPLATE = """<h3>On map families, map by map</h3>
<p>Each claim tested on every map of a family: a mark per map, sorted by verdict (hover for the
map, its effect and paired outcomes), and the number of maps with each verdict under it.</p>
{matrix}
<details><summary>the share of maps by verdict, as a table (also
<code>tables/{shares}</code>)</summary>
{table}
</details>
"""

INDEX_TEMPLATE = """<!doctype html>
<html lang="en"><head><meta charset="utf-8">
<meta name="rsrl-inputs" content="{stamp}">
<meta name="viewport" content="width=device-width, initial-scale=1"><title>{title}</title>
<style>
body {{ font-family: system-ui, sans-serif; max-width: 80rem; margin: 2rem auto; padding: 0 1rem;
  line-height: 1.4; }}
table {{ border-collapse: collapse; font-size: small; }}
td, th {{ border: 1px solid #ccc; padding: .2rem .4rem; vertical-align: top; text-align: left; }}
.reproduced {{ background: #0072b2; color: white; }}
.contradicted {{ background: #d55e00; color: white; }}
.inconclusive {{ background: #e4e4e4; color: #333; }}
td.descriptive, .mark.descriptive {{ opacity: .6; font-style: italic; }}
table.matrix {{ width: 100%; table-layout: fixed; }}
table.matrix th.claim {{ width: 26%; font-weight: normal; }}
table.matrix th.claim a {{ font-weight: bold; }}
table.matrix th.endpoint {{ text-align: center; }}
table.matrix th.count {{ font-weight: normal; font-size: x-small; }}
table.matrix td {{ text-align: center; vertical-align: middle; font-size: x-small;
  overflow-wrap: anywhere; }}
table.matrix td.none {{ background: white; }}
table.matrix tr.group th {{ background: #f4f4f4; font-weight: bold; }}
.statement {{ display: block; color: #444; font-size: x-small; }}
.strip {{ display: flex; height: 1.1rem; }}
.strip span {{ flex: 1 1 0; min-width: 1px; }}
.strip.tolerances span {{ margin: 0 1px; }}
.tally {{ font-size: x-small; }}
.tally .n {{ background: none; color: #333; }}
.tally .n.reproduced {{ color: #0072b2; }} .tally .n.contradicted {{ color: #d55e00; }}
.legend .mark {{ display: inline-block; width: .9rem; height: .9rem; vertical-align: middle; }}
details {{ margin: 1rem 0; }} summary {{ cursor: pointer; }}
details > table {{ display: block; overflow-x: auto; max-width: 100%; }}
</style></head><body>
<h1>{title}</h1>
<p>{introduction} Each claim is tested per map, under two endpoints (<i>near-optimal</i>:
{window} consecutive learning episodes within ⌈{tolerance}·L*⌉ steps; <i>settling</i>: the same
window against the run's own final plateau, the most frequent step count of its last {plateau}
learning episodes; descriptive, since that plateau depends on what the run does last) and three
counts (learning episodes; episodes and environment steps including the shallow trials). A
verdict is <b>reproduced</b> when the test supports the claim, <b>contradicted</b> when it
supports the opposite, <b>inconclusive</b> otherwise, at a familywise error rate of {alpha}
within each set corrected together: {correction}.
The tests and definitions are in the repository's <code>docs/statistics.md</code>; the numbers
are in <code>tables/claims.csv</code>.</p>
<h2 id="claims">Claims</h2>
{legend}
<p>A row per claim and map, linked to the page section with its evidence; hover over a cell for
the effect, its horizon and the paired outcomes.</p>
{matrix}
{families}
<h2>Reports</h2>
<ul>
{links}
</ul>
<h2>Sensitivity of the verdicts to the convergence tolerance</h2>
<details><summary>the same tests when a window's episodes must reach the goal within
⌈tolerance·L*⌉ steps (⌈tolerance·P⌉ for settling): a mark per tolerance ({tolerances}); the
verdicts above use {tolerance}</summary>
{sensitivity}
<p>As a table: <code>tables/claims_sensitivity.csv</code>.</p>
</details>
<h2>Every claim row</h2>
<details><summary>tests, corrected p-values, paired outcomes, effects</summary>
{rows}
</details>
{footer}
</body></html>
"""
