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

A page records a fingerprint of everything it was computed from (the notebook, the package's
source, the data files' contents, the parameters, the dependency versions); rendering a page
whose fingerprint is unchanged does nothing. Independent pages render in parallel processes.
"""

from __future__ import annotations

import hashlib
import html
import json
import os
import re
import tempfile
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from functools import cache
from multiprocessing import get_context
from pathlib import Path
from typing import Any

import nbformat
import pandas as pd
from jupyter_client.kernelspec import NATIVE_KERNEL_NAME, KernelSpecManager
from nbclient import NotebookClient
from nbclient.exceptions import CellExecutionError, CellTimeoutError
from nbconvert import HTMLExporter
from nbconvert.preprocessors import TagRemovePreprocessor
from traitlets.config import Config

from rsrl.execution import results
from rsrl.execution.registry import Experiment
from rsrl.execution.store import read_metadata, read_table
from rsrl.execution.verify import verify_table
from rsrl.files import atomic_write, file_digest
from rsrl.provenance import dependency_versions, git_commit, package_version
from rsrl.publish.study import Report, Study, sweep_report
from rsrl.statistics import claims, comparisons, endpoints, summaries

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
    episodes, metadata = sweep.episodes, sweep.metadata
    maps = ", ".join(markdown_text(name) for name in dict.fromkeys(episodes["map"]))
    size = (
        f"{episodes['config_id'].nunique()} configurations on {maps}, "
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
    if os.name != "posix":
        return Config()
    return Config({"KernelManager": {"transport": "ipc", "ip": str(sockets / "kernel")}})


def kernel_for(name: str) -> str:
    """`name`, or ipykernel's own kernel when `name` is `KERNEL` and that is not installed.

    `make install` registers `KERNEL` for the checkout's environment (so JupyterLab offers
    it); a `pip install` registers none, and ipykernel's kernel (``python3``) runs on the
    interpreter that runs rsrl, which is the one the package was installed into.
    """
    if name != KERNEL or name in KernelSpecManager().find_kernel_specs():
        return name
    return NATIVE_KERNEL_NAME


def execute(
    path: Path,
    parameters: Mapping[str, Any] | None = None,
    kernel: str = KERNEL,
    timeout: int = CELL_TIMEOUT,
) -> nbformat.NotebookNode:
    """The notebook at `path`, executed in its own folder with `parameters` injected.

    A failing cell raises `NotebookError` after the partially executed notebook is saved to
    `FAILED_DIR` for inspection.
    """
    notebook = nbformat.read(path, as_version=4)
    inject_parameters(notebook, parameters or {})
    with tempfile.TemporaryDirectory(prefix="rsrl-kernel-") as sockets:
        client = NotebookClient(
            notebook, kernel_name=kernel_for(kernel), timeout=timeout,
            config=_kernel_config(Path(sockets)),
            resources={"metadata": {"path": str(path.parent)}},
        )  # fmt: skip
        try:
            client.execute()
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


def to_html(notebook: nbformat.NotebookNode, title: str, footer: str = "") -> str:
    """HTML of an executed notebook, code cells hidden, `footer` (HTML) at the end.

    Cells tagged ``remove`` (notes for a reader of the notebook itself) are left out.
    """
    exporter = HTMLExporter(
        exclude_input=True, exclude_input_prompt=True, exclude_output_prompt=True
    )
    exporter.register_preprocessor(
        TagRemovePreprocessor(remove_cell_tags={REMOVE_TAG}, enabled=True), enabled=True
    )
    notebook.metadata["title"] = title
    body, _ = exporter.from_notebook_node(notebook)
    return body.replace("</body>", f"{footer}\n</body>", 1)


@cache
def source_digest() -> str:
    """A hash of the package's own files (code, registry, maps): what a page's code is."""
    digest = hashlib.sha256()
    for path in sorted(PACKAGE.rglob("*")):
        if path.suffix in (".py", ".toml", ".txt") and "__pycache__" not in path.parts:
            digest.update(str(path.relative_to(PACKAGE)).encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()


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
    notebook: Path, files: Sequence[Path], parameters: Mapping[str, Any], extra: Sequence[Path]
) -> str:
    """A hash of everything a page is computed from; equal fingerprints give equal pages."""
    identity = {
        "notebook": file_digest(notebook),
        "source": source_digest(),
        "data": [file_digest(path) for path in files],
        "extra": [file_digest(path) for path in extra],
        "parameters": {k: str(v) for k, v in parameters.items()},
        "dependencies": dependency_versions(),
        "version": package_version(),
        "commit": git_commit(),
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
) -> Rendered:
    """Execute `report`'s notebook into `reports/<name>.html`, unless its inputs are unchanged.

    The notebook gets `report.parameters`, `parameters`, the data and figure folders, the
    registry files and the study's import path (`study`), those of them it declares; the page
    records their fingerprint and ends with their provenance. `force` renders even when the
    fingerprint is unchanged.
    """
    started = time.perf_counter()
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
    stamp = fingerprint(notebook, files, values, registries)
    page = reports / f"{report.name}.html"
    if not force and _recorded(page, FINGERPRINT) == stamp:
        return Rendered(page, True, time.perf_counter() - started)
    executed = execute(notebook, values, kernel)
    meta = (
        f'<meta name="rsrl-inputs" content="{stamp}">'
        f'<meta name="rsrl-title" content="{html.escape(report.title)}">'
    )
    text = to_html(executed, report.title, provenance_footer(files))
    text = text.replace("<head>", f"<head>\n{meta}", 1)
    atomic_write(page, lambda t: t.write_text(text, encoding="utf-8"))
    return Rendered(page, False, time.perf_counter() - started)


def render_all(
    chosen: Sequence[Report],
    jobs: int,
    on_done: Callable[[Report, Rendered], None],
    **arguments: Any,
) -> list[Rendered]:
    """`render` every report, `jobs` at a time in separate processes; `on_done` as each ends."""
    if jobs <= 1 or len(chosen) <= 1:
        results = []
        for report in chosen:
            results.append(render(report, **arguments))
            on_done(report, results[-1])
        return results
    workers = min(jobs, len(chosen))
    with ProcessPoolExecutor(workers, mp_context=get_context("spawn")) as pool:
        futures = {report.name: pool.submit(render, report, **arguments) for report in chosen}
        done = {}
        for report in chosen:  # in order, so that messages read as a list
            done[report.name] = futures[report.name].result()
            on_done(report, done[report.name])
    return [done[report.name] for report in chosen]


def write_report_tables(
    data: Path,
    tables: Path,
    experiments: Sequence[Experiment],
    n_boot: int = summaries.N_BOOTSTRAP,
    seed: int = 0,
) -> tuple[Path, ...]:
    """`convergence.csv`, `claims.csv` and `claims_sensitivity.csv` over `experiments`.

    Convergence rows for every configuration, and every claim the experiments declare,
    decided on their tables under `data` (Holm within each experiment); the tolerance
    sensitivity for the experiments on named maps (a map-family study would need its claims
    recomputed four times). Nothing is written (and nothing returned) when the
    tables exist and their inputs' fingerprint, kept in `tables/.inputs`, is unchanged.
    """
    files = [data / f"{e.name}.parquet" for e in experiments]
    declared = [claim for experiment in experiments for claim in experiment.claims]
    stamp_path = tables / STAMP
    stamp = fingerprint(
        Path(__file__).resolve(), files, {"claims": declared, "n_boot": n_boot, "seed": seed}, ()
    )
    outputs = tuple(tables / name for name in TABLE_FILES)
    if all(p.is_file() for p in outputs) and _read_stamp(stamp_path) == stamp:
        return ()
    configs, decided, sensitivities = [], [], []
    for experiment in experiments:  # one at a time: a family study's table is large
        episodes = read_table(data / f"{experiment.name}.parquet")
        outcome = results.decide(experiment, episodes, n_boot=n_boot, seed=seed)
        configs.append(summaries.config_summary(outcome.runs, n_boot=n_boot, seed=seed))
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
) -> Path:
    """`reports/index.html`: the study's title and introduction, the verdicts by endpoint and
    count, every claim row, the verdicts' sensitivity to the convergence tolerance, then a link
    to every page rendered (the study's in its order, then the others).

    Claims tested map by map on a family of maps (`families`: map name -> family) are shown
    as the share of maps with each verdict; their rows are in claims.csv.
    """
    families = dict(families or {})
    all_rows = pd.read_csv(tables / "claims.csv")
    on_family = all_rows["map"].isin(list(families))
    rows = all_rows[~on_family]
    shares = (
        comparisons.verdict_shares(all_rows[on_family], families.get) if on_family.any() else None
    )
    sensitivity = pd.read_csv(tables / "claims_sensitivity.csv")
    page = INDEX_TEMPLATE.format(
        title=html.escape(study.title),
        introduction=study.introduction,
        summary=_verdict_html(claims.verdict_summary(rows))
        + (
            ""
            if shares is None
            else "<h3>On map families: share of maps by verdict</h3>"
            + shares.to_html(index=False, border=0, float_format=lambda v: f"{v:.2f}")
        ),
        rows=_verdict_html(rows[list(INDEX_COLUMNS)]),
        links="\n".join(
            f"<li><a href='{name}.html'>{html.escape(title)}</a></li>"
            for name, title in rendered_pages(reports, list(study.pages))
        ),
        sensitivity=_verdict_html(sensitivity),
        footer=provenance_footer(data_files),
        alpha=claims.ALPHA,
        window=endpoints.WINDOW,
        tolerance=endpoints.TOLERANCE,
        plateau=endpoints.TAIL,
    )
    return atomic_write(reports / f"{INDEX}.html", lambda t: t.write_text(page, encoding="utf-8"))


INDEX_COLUMNS = (
    "claim", "map", "endpoint", "count", "verdict", "test", "p_supports_holm", "p_opposes_holm",
    "wins", "losses", "undecidable", "effect", "criterion", "evidence",
)  # fmt: skip
"""The columns of the claim rows shown on the index (claims.csv has the raw p-values too)."""


def _verdict_html(frame: pd.DataFrame) -> str:
    """`frame` as an HTML table whose verdict cells are coloured by verdict."""
    if isinstance(frame.columns, pd.MultiIndex):
        frame = frame.copy()
        frame.columns = [" / ".join(c for c in column if c) for column in frame.columns]
    text = frame.to_html(index=False, border=0, na_rep="", float_format=lambda v: f"{v:.3g}")
    for verdict in (claims.REPRODUCED, claims.CONTRADICTED, claims.INCONCLUSIVE):
        text = text.replace(f"<td>{verdict}</td>", f"<td class='{verdict}'>{verdict}</td>")
    return text


INDEX_TEMPLATE = """<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>{title}</title>
<style>
body {{ font-family: system-ui, sans-serif; max-width: 90rem; margin: 2rem auto; padding: 0 1rem; }}
table {{ border-collapse: collapse; font-size: small; }} td, th {{ border: 1px solid #ccc;
padding: .2rem .4rem; vertical-align: top; text-align: left; }}
td.reproduced {{ color: #0072b2; font-weight: bold; }}
td.contradicted {{ color: #d55e00; font-weight: bold; }}
td.inconclusive {{ color: #555; font-style: italic; }}
</style></head><body>
<h1>{title}</h1>
<p>{introduction} Each claim is tested per map, under two endpoints (<i>near-optimal</i>:
{window} consecutive learning episodes within ⌈{tolerance}·L*⌉ steps; <i>settling</i>: the same
window against the run's own final plateau, the most frequent step count of its last {plateau}
learning episodes) and three counts (learning episodes; episodes and environment steps
including the shallow trials). A verdict is <b>reproduced</b> when the test supports the claim,
<b>contradicted</b> when it supports the opposite, <b>inconclusive</b> otherwise, at a
familywise error rate of {alpha} within each experiment (Holm over that experiment's rows).
The tests and definitions are in the repository's <code>docs/statistics.md</code>; the numbers
are in <code>tables/claims.csv</code>.</p>
<h2>Claims</h2>
{summary}
<h2>Reports</h2>
<ul>
{links}
</ul>
<h2>Every claim row</h2>
<details><summary>tests, corrected p-values, paired outcomes, effects</summary>
{rows}
</details>
<h2>Sensitivity of the verdicts to the convergence tolerance</h2>
<p>The same tests when a window's episodes must reach the goal within ⌈tolerance·L*⌉ steps
(⌈tolerance·P⌉ for settling), for several tolerances; the verdicts above use 1.1.</p>
{sensitivity}
{footer}
</body></html>
"""
