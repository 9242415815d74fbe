"""Exports for papers: tables as CSV, parquet and LaTeX, and the bundle a paper's repository takes.

`export` writes, per experiment, its episode rows, its run table (one row per configuration and
run, with the convergence endpoints: the derived table stored beside it, `rsrl.execution.derived`)
and its convergence table, and the report tables (claims,
their sensitivity to the convergence tolerance, Table I) in the formats asked for. CSV and
LaTeX are rounded to what the numbers mean (`rsrl.publish.tables`); parquet keeps full precision.
Every file names the data it came from: a ``# source:`` line in CSV, a ``% source:`` line in
LaTeX, the metadata of parquet, PNG, SVG and PDF.

`write_bundle` writes a folder ready to copy into a paper: every figure (PDF, SVG, PNG) in the
journal style at one width, every summary table (LaTeX, CSV) and a stand-alone preview that
compiles them, the claims with their verdicts, and ``PROVENANCE.md``/``.json``: the package
version, the git commit and whether the tree was modified, dependency versions, the hash, seeds
and producer of every data file, the hash and source of every file written, the command line.
"""

from __future__ import annotations

import json
import platform
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from rsrl import provenance
from rsrl.execution import derived, results
from rsrl.execution.registry import Experiment
from rsrl.execution.store import read_metadata, read_table, write_table
from rsrl.files import atomic_write, file_digest
from rsrl.model.grid import parse_map
from rsrl.publish import figures, latex, plots, style
from rsrl.publish.study import Study
from rsrl.publish.tables import write_csv
from rsrl.statistics import inference, summaries

FORMATS = ("csv", "parquet", "latex")
"""What `export` can write; ``all`` on the command line means every one."""
BUNDLE_DEPENDENCIES = (*provenance.DEPENDENCIES, "scipy", "matplotlib", "seaborn")
"""Packages whose versions the bundle's provenance lists: those that shape numbers, verdicts or
figures."""
PANEL_HEIGHT = {"column": 2.6, "page": 2.7}
"""Height in inches of one panel: panels are stacked in a column figure, side by side in a page
figure."""
Progress = Callable[[Path], None]


@dataclass(frozen=True)
class DataFile:
    """An experiment's parquet table: where it is, its content hash and its metadata."""

    path: Path
    sha256: str
    metadata: Mapping[str, Any]

    @property
    def name(self) -> str:
        return self.path.stem

    def describe(self) -> str:
        return f"{self.path.name} (sha256 {self.sha256})"


@dataclass(frozen=True)
class Table:
    """A table to export: its rows, a title for its caption, the data it came from."""

    frame: pd.DataFrame
    title: str
    sources: tuple[DataFile, ...]
    typeset: pd.DataFrame | None = None
    """What its LaTeX file shows; None for tables too long to typeset (episode rows, runs)."""

    def source(self) -> str:
        return "; ".join(source.describe() for source in self.sources)


def data_files(data: Path, names: Iterable[str]) -> list[DataFile]:
    """The experiment tables `data/NAME.parquet`, hashed, with their metadata."""
    files = []
    for name in names:
        path = Path(data) / f"{name}.parquet"
        files.append(DataFile(path, file_digest(path), read_metadata(path)))
    return files


def experiment_tables(
    file: DataFile, *, n_boot: int, seed: int, episodes: bool = True
) -> dict[str, Table]:
    """NAME (episode rows, when `episodes`), NAME_runs (run table) and NAME_convergence of one
    experiment; the run table is its derived one (`rsrl.execution.derived`)."""
    runs = derived.runs(file.path)
    summary = summaries.config_summary(runs, n_boot=n_boot, seed=seed)
    convergence = summaries.convergence_table(summary)
    title = file.metadata.get("title", file.name)
    rows = {}
    if episodes:
        rows[file.name] = Table(read_table(file.path), f"{title}: episodes", (file,))
    return rows | {
        f"{file.name}_runs": Table(runs, f"{title}: runs", (file,), typeset=None),
        f"{file.name}_convergence": Table(
            convergence,
            f"{title}: median convergence episode per configuration (95 % bootstrap CI)",
            (file,),
            typeset=readable_convergence(convergence),
        ),
    }


class Episodes(Mapping[str, pd.DataFrame]):
    """The episode tables of data files by experiment, each read when asked for and not kept:
    what needs episode rows (a study's own tables) reads them; the rest reads derived tables."""

    def __init__(self, files: Sequence[DataFile]) -> None:
        self._paths = {file.name: file.path for file in files}

    def __getitem__(self, name: str) -> pd.DataFrame:
        return read_table(self._paths[name])

    def __iter__(self) -> Iterator[str]:
        return iter(self._paths)

    def __len__(self) -> int:
        return len(self._paths)


CLAIM_COLUMNS = {
    "claim": "claim", "map": "map", "endpoint": "endpoint", "count": "counted in",
    "verdict": "verdict", "p_supports_holm": "p (Holm)", "wins": "wins", "losses": "losses",
}  # fmt: skip
"""The claims table's columns that its LaTeX shows, and their headings; the CSV has them all
(test, statistics, criterion and evidence)."""


def readable_claims(table: pd.DataFrame) -> pd.DataFrame:
    """The claims for a page: the columns of `CLAIM_COLUMNS` that `table` has, renamed."""
    shown = [name for name in CLAIM_COLUMNS if name in table.columns]
    return table[shown].rename(columns=CLAIM_COLUMNS)


def readable_convergence(table: pd.DataFrame) -> pd.DataFrame:
    """A convergence table for a page: no id columns, the swept values under their symbol.

    When one parameter is swept, its values get a column named after it (typeset as its
    symbol); otherwise the ``parameter``/``value`` pair stays.
    """
    shown = table.drop(columns=["experiment", "config_id"])
    swept = shown["parameter"].unique()
    if len(swept) == 1 and swept[0] == "method":
        shown = shown.drop(columns=["parameter", "value"])
    elif len(swept) == 1 and "," not in swept[0]:
        shown = shown.drop(columns=["parameter", "method"]).rename(columns={"value": swept[0]})
    return shown.rename(columns=lambda name: name.replace("_", " "))


def report_tables(
    files: Sequence[DataFile],
    registry: Mapping[str, Experiment],
    *,
    study: Study | None = None,
    n_boot: int,
    seed: int,
) -> dict[str, Table]:
    """The claims decided on each file's run table as the index decides them
    (`results.decide`), their sensitivity to the tolerance, and the tables of the `study`'s
    own (the paper's Table I, say, given the files' episode tables)."""
    sources = tuple(files)
    decided = [
        results.decide(registry.get(f.name), f.path, n_boot=n_boot, seed=seed) for f in files
    ]
    tables = {}
    verdicts = pd.concat([d.claims for d in decided], ignore_index=True)
    if not verdicts.empty:
        sensitivity = results.concat_sensitivity([d.sensitivity for d in decided])
        heading = study.claims_heading if study is not None else "Claims and their verdicts"
        tables["claims"] = Table(verdicts, heading, sources, readable_claims(verdicts))
        tables["claims_sensitivity"] = Table(
            sensitivity, "Verdicts under each convergence tolerance", sources, sensitivity
        )
    if study is not None and study.tables is not None:
        tables |= study.tables(files, Episodes(files), n_boot=n_boot, seed=seed)
    return tables


def write_exports(
    tables: Mapping[str, Table],
    directory: Path,
    formats: Iterable[str],
    progress: Progress | None = None,
) -> list[Path]:
    """Write each table in each of `formats` under `directory`; return the paths."""
    formats = tuple(formats)
    written = []
    for name, table in tables.items():
        source = table.source()
        paths = []
        if "csv" in formats:
            paths.append(write_csv(table.frame, directory / f"{name}.csv", source))
        if "parquet" in formats:
            meta = {"source": source, "title": table.title, **provenance.provenance()}
            paths.append(write_table(table.frame, directory / f"{name}.parquet", meta))
        if "latex" in formats and table.typeset is not None:
            paths.append(
                latex.write_latex_table(
                    table.typeset, directory, name, title=table.title, source=source
                )
            )
        for path in paths if progress is not None else ():
            progress(path)
        written += paths
    return written


def export(
    data: Path,
    out: Path,
    names: Sequence[str],
    formats: Iterable[str],
    registry: Mapping[str, Experiment],
    *,
    study: Study | None = None,
    n_boot: int = inference.N_BOOTSTRAP,
    seed: int = 0,
    progress: Progress | None = None,
) -> list[Path]:
    """Every experiment's tables and the report tables of `names` under `out`."""
    formats = tuple(formats)
    files = data_files(data, names)
    written = []
    for file in files:  # one at a time: the episode rows of a family study are large
        tables = experiment_tables(file, n_boot=n_boot, seed=seed)
        written += write_exports(tables, out, formats, progress)
    tables = report_tables(files, registry, study=study, n_boot=n_boot, seed=seed)
    return written + write_exports(tables, out, formats, progress)


def panel_figure(
    frame: pd.DataFrame, plot: Callable[..., Axes], width: str, **kwargs: object
) -> Figure:
    """`plots.panel_figure` at a journal width: stacked for ``column``, side by side for
    ``page``."""
    inches, _ = style.figure_size(width)
    maps = frame["map"].nunique()
    panel = (inches if width == "column" else inches / maps, PANEL_HEIGHT[width])
    return plots.panel_figure(frame, plot, panel_size=panel, stacked=width == "column", **kwargs)


def _maps_figure(files: Sequence[DataFile], width: str) -> Figure | None:
    """Every map of the data files (`figures.map_figure`), from the map text they stored."""
    texts = {}
    for file in files:
        texts.update(file.metadata.get("maps", {}))
    if not texts or len(texts) > style.MAX_PANELS[width]:
        return None
    grids = [parse_map(text, source=name, name=name) for name, text in texts.items()]
    return figures.map_figure(grids, width=width)


def _figures(
    files: Sequence[DataFile],
    width: str,
    n_boot: int,
    seed: int,
    maps_stem: str | None,
) -> Iterator[tuple[str, Figure, tuple[DataFile, ...]]]:
    """(file stem, figure, the data it shows) of every figure of the reports, one at a time,
    drawn in the journal style: the maps (as `maps_stem`, when given), then each experiment's;
    experiments on more maps than `style.MAX_PANELS` allows are left out."""
    most = style.MAX_PANELS[width]
    files = [f for f in files if derived.runs(f.path)["map"].nunique() <= most]
    with style.journal_style():
        maps = _maps_figure(files, width) if maps_stem is not None else None
        if maps is not None:
            yield maps_stem, maps, tuple(files)
        for file in files:
            curves = derived.curves(file.path, n_boot=n_boot, seed=seed)
            runs = derived.runs(file.path)
            summary = summaries.config_summary(runs, n_boot=n_boot, seed=seed)
            label = figures.labels(curves)
            yield (
                file.name,
                panel_figure(curves, plots.plot_learning_curves, width, label=label),
                (file,),
            )
            yield (
                f"{file.name}_convergence",
                panel_figure(summary, plots.plot_convergence, width, label=figures.labels(summary)),
                (file,),
            )
            yield (
                f"{file.name}_steps",
                panel_figure(
                    curves,
                    plots.plot_learning_curves,
                    width,
                    label=label,
                    x="mean_cumulative_steps",
                ),
                (file,),
            )


def write_bundle(
    data: Path,
    out: Path,
    names: Sequence[str],
    registry: Mapping[str, Experiment],
    *,
    study: Study | None = None,
    width: str = "column",
    n_boot: int = inference.N_BOOTSTRAP,
    seed: int = 0,
    command: Sequence[str] = (),
    progress: Progress | None = None,
) -> Path:
    """The paper bundle of experiments `names` under `out`; returns the PROVENANCE.json path.

    Writes ``figures/`` (PDF, SVG, PNG at `width`), ``tables/`` (LaTeX and CSV, and
    ``tables/preview.tex``, a stand-alone document of all of them), ``claims.md`` and
    ``PROVENANCE.md``/``.json``. Files that an earlier bundle in `out` listed and this one does
    not write are removed, so the provenance covers every bundle file; files the bundle never
    wrote (a researcher's own) are not touched.
    """
    style.figure_size(width)  # refuse an unknown width before any work
    files = data_files(data, names)
    written: dict[Path, tuple[DataFile, ...]] = {}

    tables = {}
    for file in files:
        name = f"{file.name}_convergence"
        made = experiment_tables(file, n_boot=n_boot, seed=seed, episodes=False)
        tables[name] = made[name]
    tables |= report_tables(files, registry, study=study, n_boot=n_boot, seed=seed)
    for path in write_exports(tables, out / "tables", ("csv", "latex"), progress):
        written[path] = tables[path.stem].sources
    texts = [(out / "tables" / f"{name}.tex").read_text() for name in tables]  # all typeset
    preview = latex.standalone_document(texts)
    path = atomic_write(out / "tables" / "preview.tex", lambda t: t.write_text(preview))
    written[path] = tuple(files)

    maps_stem = study.maps_figure if study is not None else None
    for stem, fig, sources in _figures(files, width, n_boot, seed, maps_stem):
        source = "; ".join(s.describe() for s in sources)
        for path in plots.save_figure(fig, out / "figures", stem, width=width, source=source):
            written[path] = sources
            if progress is not None:
                progress(path)
        plt.close(fig)

    if "claims" in tables:
        text = _claims_markdown(tables["claims"])
        path = atomic_write(out / "claims.md", lambda t: t.write_text(text))
        written[path] = tables["claims"].sources

    _remove_stale(out, written)
    record = bundle_provenance(files, written, out, width=width, n_boot=n_boot, seed=seed,
                               command=command)  # fmt: skip
    atomic_write(out / "PROVENANCE.md", lambda t: t.write_text(provenance_markdown(record)))
    path = atomic_write(
        out / "PROVENANCE.json", lambda t: t.write_text(json.dumps(record, indent=2) + "\n")
    )
    if progress is not None:
        progress(path)
    return path


def _remove_stale(out: Path, written: Mapping[Path, object]) -> None:
    """Delete the files the previous bundle in `out` listed that this one did not write."""
    previous = out / "PROVENANCE.json"
    if not previous.is_file():
        return
    try:
        listed = [entry["path"] for entry in json.loads(previous.read_text())["files"]]
    except (ValueError, KeyError, TypeError):
        return  # not a bundle's provenance: nothing is known to be ours
    kept = {path.relative_to(out).as_posix() for path in written}
    for name in listed:
        target = (out / name).resolve()
        if name not in kept and target.is_relative_to(out.resolve()):
            target.unlink(missing_ok=True)


def _claims_markdown(table: Table) -> str:
    rows = table.frame.itertuples(index=False)
    lines = [
        f"- **{row.claim} on {row.map}: {row.verdict}.** {row.criterion} Evidence: {row.evidence}"
        for row in rows
    ]
    return "\n".join([f"# {table.title}", "", f"Data: {table.source()}", "", *lines]) + "\n"


def bundle_provenance(
    files: Sequence[DataFile],
    written: Mapping[Path, Sequence[DataFile]],
    out: Path,
    *,
    width: str,
    n_boot: int,
    seed: int,
    command: Sequence[str],
) -> dict[str, Any]:
    """What produced a bundle, as JSON-ready data (see the module docstring)."""
    commit = provenance.git_commit()
    return {
        "package_version": provenance.package_version(),
        "git_commit": commit.removesuffix("+dirty"),
        "git_dirty": commit.endswith("+dirty"),
        "python": platform.python_version(),
        "dependencies": provenance.dependency_versions(BUNDLE_DEPENDENCIES),
        "command": list(command),
        "created": datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "settings": {"figure_width": width, "bootstrap_replicates": n_boot, "bootstrap_seed": seed},
        "data": [
            {
                "file": file.path.name,
                "sha256": file.sha256,
                "bytes": file.path.stat().st_size,
                "experiment": file.metadata.get("experiment", file.name),
                "root_seed": file.metadata.get("root_seed"),
                "seeds": file.metadata.get("seeds"),
                "episodes": file.metadata.get("episodes"),
                "configurations": len(file.metadata.get("configurations", {})),
                "produced_by": {
                    "package_version": file.metadata.get("package_version"),
                    "git_commit": file.metadata.get("git_commit"),
                    "dependencies": file.metadata.get("dependencies"),
                },
            }
            for file in files
        ],
        "files": [
            {
                "path": path.relative_to(out).as_posix(),
                "sha256": file_digest(path),
                "source": [s.path.name for s in sources],
            }
            for path, sources in sorted(written.items())
        ],
    }


def provenance_markdown(record: Mapping[str, Any]) -> str:
    """`bundle_provenance` for reading."""
    dirty = " (working tree modified)" if record["git_dirty"] else ""
    lines = [
        "# Provenance",
        "",
        f"- rsrl {record['package_version']}, commit `{record['git_commit']}`{dirty}",
        f"- Python {record['python']}; "
        + ", ".join(f"{k} {v}" for k, v in record["dependencies"].items()),
        f"- command: `{' '.join(record['command'])}`" if record["command"] else "- command: -",
        f"- created {record['created']}; figure width {record['settings']['figure_width']}; "
        f"{record['settings']['bootstrap_replicates']} bootstrap replicates, seed "
        f"{record['settings']['bootstrap_seed']}",
        "",
        "## Data",
        "",
        "| file | sha256 | root seed | runs | learning episodes | produced by commit |",
        "|---|---|---|---|---|---|",
        *(
            f"| {d['file']} | `{d['sha256']}` | {d['root_seed']} | {d['seeds']} | "
            f"{d['episodes']} | `{d['produced_by']['git_commit']}` |"
            for d in record["data"]
        ),
        "",
        "## Files",
        "",
        "| file | sha256 | from |",
        "|---|---|---|",
        *(
            f"| {f['path']} | `{f['sha256'][:16]}…` | {', '.join(f['source'])} |"
            for f in record["files"]
        ),
    ]
    return "\n".join(lines) + "\n"
