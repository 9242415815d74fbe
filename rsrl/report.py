"""Notebooks to HTML reports, the tables for papers, and the index page.

Each notebook is executed headlessly with nbclient on the project's own kernel (`KERNEL`, named
explicitly, installed by `make install`), with a timeout per cell; values for its cell tagged
``parameters`` are injected in a cell right after it, as papermill does. The HTML hides code.
"""

from __future__ import annotations

import html
import os
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import nbformat
import pandas as pd
from nbclient import NotebookClient
from nbclient.exceptions import CellExecutionError, CellTimeoutError
from nbconvert import HTMLExporter
from traitlets.config import Config

from rsrl import analysis
from rsrl.store import atomic_write, read_table

KERNEL = "rsrl"
CELL_TIMEOUT = 600
FAILED_DIR = Path(tempfile.gettempdir()) / "rsrl-failed"
"""Where a notebook that failed is saved, executed up to the failing cell."""
REPORTS: dict[str, tuple[str, tuple[str, ...]]] = {
    "fig1_maps": ("Fig. 1: the two maps", ("fig5",)),
    "table1": ("Table I: parameters and outcomes", ("fig5",)),
    "fig2_learning_rate": ("Fig. 2: learning rate", ("fig2",)),
    "fig3_exploration": ("Fig. 3: exploration rate", ("fig3",)),
    "fig4_rule_episodes": ("Fig. 4: shallow-trial episodes", ("fig4",)),
    "fig5_rsrl_vs_qlearning": ("Fig. 5: RSRL vs Q-learning", ("fig5",)),
}
"""Report name -> (title, the experiments whose tables it reads)."""
EXPERIMENTS = ("fig2", "fig3", "fig4", "fig5")


def parameters_cell_index(notebook: nbformat.NotebookNode) -> int:
    """Index of the cell tagged ``parameters``."""
    for index, cell in enumerate(notebook.cells):
        if "parameters" in cell.get("metadata", {}).get("tags", []):
            return index
    raise ValueError("the notebook has no cell tagged 'parameters'")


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
            notebook, kernel_name=kernel, timeout=timeout, config=_kernel_config(Path(sockets)),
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


def to_html(notebook: nbformat.NotebookNode, title: str) -> str:
    """HTML of an executed notebook, code cells hidden."""
    exporter = HTMLExporter(
        exclude_input=True, exclude_input_prompt=True, exclude_output_prompt=True
    )
    notebook.metadata["title"] = title
    body, _ = exporter.from_notebook_node(notebook)
    return body


def render(
    name: str,
    notebooks: Path,
    reports: Path,
    parameters: Mapping[str, Any] | None = None,
    kernel: str = KERNEL,
) -> Path:
    """Execute `notebooks/<name>.ipynb` and write `reports/<name>.html`."""
    title = REPORTS.get(name, (name, ()))[0]
    notebook = execute(notebooks / f"{name}.ipynb", parameters, kernel)
    page = to_html(notebook, title)
    return atomic_write(reports / f"{name}.html", lambda t: t.write_text(page))


def experiment_tables(data: Path, experiments: tuple[str, ...] = EXPERIMENTS) -> pd.DataFrame:
    """The episode tables of `experiments` that exist under `data`, as one table."""
    frames = [
        read_table(data / f"{e}.parquet") for e in experiments if (data / f"{e}.parquet").exists()
    ]
    if not frames:
        raise FileNotFoundError(f"no experiment tables under {data}; run `rsrl run all` first")
    return pd.concat(frames, ignore_index=True)


TABLE_FILES = ("convergence.csv", "claims.csv", "claims_sensitivity.csv")
"""What `write_tables` writes under the tables folder."""
SENSITIVITY_TOLERANCES = (1.0, 1.1, 1.2, 1.5)
"""Convergence tolerances (steps ≤ ⌈tolerance·L*⌉) of the sensitivity table; SPEC §6 uses 1.1."""


def claims_sensitivity(
    episodes: pd.DataFrame, n_boot: int = analysis.N_BOOTSTRAP, seed: int = 0
) -> pd.DataFrame:
    """The verdict of each claim and map under each of `SENSITIVITY_TOLERANCES`.

    Beyond the paper: it shows how much a verdict depends on how near-optimal a run must be to
    count as converged. The verdicts that count are those at SPEC §6's 1.1.
    """
    columns = {}
    for tolerance in SENSITIVITY_TOLERANCES:
        runs = analysis.run_convergence(episodes, tolerance=tolerance)
        claims = analysis.claims_table(runs, n_boot=n_boot, seed=seed)
        columns[f"tolerance {tolerance:g}"] = claims.set_index(["claim", "map"])["verdict"]
    return pd.DataFrame(columns).reset_index()


def write_tables(
    data: Path, tables: Path, n_boot: int = analysis.N_BOOTSTRAP, seed: int = 0
) -> tuple[Path, ...]:
    """`tables/convergence.csv`, `claims.csv` and `claims_sensitivity.csv` from `data`."""
    episodes = experiment_tables(data)
    runs = analysis.run_convergence(episodes)
    summary = analysis.config_summary(runs, n_boot=n_boot, seed=seed)
    frames = {
        "convergence": analysis.convergence_table(summary),
        "claims": analysis.claims_table(runs, n_boot=n_boot, seed=seed),
        "claims_sensitivity": claims_sensitivity(episodes, n_boot=n_boot, seed=seed),
    }
    paths = []
    for stem, frame in frames.items():
        text = frame.to_csv(index=False)
        paths.append(atomic_write(tables / f"{stem}.csv", lambda t, text=text: t.write_text(text)))
    return tuple(paths)


def write_index(reports: Path, tables: Path) -> Path:
    """`reports/index.html`: the claims table, its sensitivity, then a link to every report."""
    claims = pd.read_csv(tables / "claims.csv")
    sensitivity = pd.read_csv(tables / "claims_sensitivity.csv")
    rows = "\n".join(
        "<tr class='{cls}'><td>{claim}</td><td>{map}</td><td><b>{verdict}</b></td>"
        "<td>{criterion}</td><td>{evidence}</td></tr>".format(
            cls=row.verdict.replace(" ", "-"),
            **{
                k: html.escape(str(getattr(row, k)))
                for k in ("claim", "map", "verdict", "criterion", "evidence")
            },
        )
        for row in claims.itertuples()
    )
    links = "\n".join(
        f"<li><a href='{name}.html'>{html.escape(title)}</a></li>"
        for name, (title, _) in REPORTS.items()
        if (reports / f"{name}.html").exists()
    )
    page = INDEX_TEMPLATE.format(
        rows=rows, links=links, sensitivity=sensitivity.to_html(index=False, border=0)
    )
    return atomic_write(reports / "index.html", lambda t: t.write_text(page))


INDEX_TEMPLATE = """<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>rsrl: the paper's results recomputed</title>
<style>
body {{ font-family: system-ui, sans-serif; max-width: 75rem; margin: 2rem auto; padding: 0 1rem; }}
table {{ border-collapse: collapse; }} td, th {{ border: 1px solid #ccc; padding: .3rem .5rem;
vertical-align: top; text-align: left; }} tr.reproduced td:nth-child(3) {{ color: #0072b2; }}
tr.not-reproduced td:nth-child(3) {{ color: #d55e00; }}
</style></head><body>
<h1>Reinforcement Learning for Robots Path Planning with Rule-based Shallow-trial: recomputed</h1>
<p>Each claim of the paper is decided by the stated criterion on the runs under <code>data/</code>
(see <code>tables/claims.csv</code> and <code>tables/convergence.csv</code>).</p>
<h2>Claims</h2>
<table><tr><th>claim</th><th>map</th><th>verdict</th><th>criterion</th><th>evidence</th></tr>
{rows}
</table>
<h2>Sensitivity of the verdicts to the convergence tolerance</h2>
<p>Beyond the paper: the same criteria when a converged run must reach the goal in at most
⌈tolerance·L*⌉ steps, for several tolerances. The verdicts above use SPEC's 1.1.</p>
{sensitivity}
<h2>Reports</h2>
<ul>
{links}
</ul>
</body></html>
"""
