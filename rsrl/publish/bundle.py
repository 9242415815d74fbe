"""Exports for papers: tables as CSV, parquet and LaTeX, and the bundle a paper's repository takes.

`export` writes, per experiment, its episode rows, its run table (one row per configuration and
run, with the convergence endpoints: the derived table stored beside it,
`rsrl.execution.derived`) and its convergence table under ``experiments/NAME/``
(``episodes``, ``runs``, ``convergence``), and the report tables (claims, their sensitivity to
the convergence tolerance, Table I) beside that folder, in the formats asked for. CSV and
LaTeX are rounded to what the numbers mean (`rsrl.publish.tables`); parquet keeps full precision.
Every file names the data it came from: a ``# source:`` line in CSV, a ``% source:`` line in
LaTeX, the metadata of parquet, PNG, SVG and PDF.

`write_bundle` writes a folder ready to copy into a paper: every figure (PDF, SVG, PNG) in the
journal style at one width, every summary table (LaTeX, CSV) and a stand-alone preview that
compiles them, the claims with their verdicts, and ``PROVENANCE.md``/``.json``: the package
version, the git commit and whether the tree was modified, dependency versions, the hash, seeds
and producer of every data file, the hash and source of every file written, the command line.
An experiment's figures and table are under ``experiments/NAME/``; the study's (the maps, Table
I, the claims) under ``figures/`` and ``tables/``.

Both read only verified tables (`rsrl.execution.verify.verify_table`: the bytes as recorded, the
experiment asked for, its registry definition), and plan every path before writing any: an
experiment's files are in a folder of its own under ``experiments/``, where no name of another
output can reach them, no two outputs may share a path, and a file in a planned place that
rsrl did not write there (a researcher's own) is not replaced.
"""

from __future__ import annotations

import json
import platform
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from functools import partial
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
from rsrl.execution.verify import Verified, verify_tables
from rsrl.files import atomic_write, file_digest
from rsrl.limits import InputError
from rsrl.model.config import PARAMETERS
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
EXPERIMENTS_FOLDER = "experiments"
"""Where each experiment's outputs go, in a folder named after it: outside every other name."""
EXTENSIONS = {"csv": "csv", "parquet": "parquet", "latex": "tex"}
"""The file extension of each export format."""
Progress = Callable[[Path], None]


DataFile = Verified
"""An experiment's parquet table, verified: where it is, its content hash and its metadata."""


@dataclass(frozen=True)
class Table:
    """A table to export: its rows, a title for its caption, the data it came from."""

    frame: pd.DataFrame
    title: str
    sources: tuple[DataFile, ...]
    typeset: pd.DataFrame | None = None
    """What its LaTeX file shows; None for tables too long to typeset (episode rows, runs)."""
    label: str | None = None
    """The name its LaTeX ``\\label`` is made of (default: the file's stem)."""

    def source(self) -> str:
        return "; ".join(source.describe() for source in self.sources)


def data_files(
    data: Path, names: Iterable[str], registry: Mapping[str, Experiment] | None = None
) -> list[DataFile]:
    """The experiment tables `data/NAME.parquet`, verified (`verify_table`: bytes, experiment,
    and `registry`'s definition), with their hash and metadata; `VerifyError` names the first
    that fails."""
    return verify_tables(data, list(names), registry)


def experiment_folder(name: str) -> str:
    """Where experiment `name`'s outputs go, relative to the output folder."""
    return f"{EXPERIMENTS_FOLDER}/{name}"


def experiment_tables(
    file: DataFile, *, n_boot: int, seed: int, episodes: bool = True
) -> dict[str, Table]:
    """``experiments/NAME/`` episodes (the rows, when `episodes`), runs (the run table: its
    derived one, `rsrl.execution.derived`) and convergence."""
    runs = derived.runs(file.path)
    summary = summaries.config_summary(runs, n_boot=n_boot, seed=seed)
    convergence = summaries.convergence_table(summary)
    title = file.metadata.get("title", file.name)
    folder = experiment_folder(file.name)
    rows = {}
    if episodes:
        rows[f"{folder}/episodes"] = Table(
            read_table(file.path), f"{title}: episodes", (file,), typeset=None
        )
    return rows | {
        f"{folder}/runs": Table(runs, f"{title}: runs", (file,), typeset=None),
        f"{folder}/convergence": Table(
            convergence,
            f"{title}: median convergence episode per configuration (95 % bootstrap CI)",
            (file,),
            typeset=readable_convergence(convergence),
            label=f"{file.name}-convergence",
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


EXPERIMENT_TABLES = {"episodes": False, "runs": False, "convergence": True}
"""The tables `experiment_tables` makes, and whether each is typeset (has a LaTeX file)."""


def table_paths(stem: str, typeset: bool, directory: Path, formats: Iterable[str]) -> list[Path]:
    """The files `write_exports` writes for a table at `stem` (LaTeX only if it is typeset)."""
    return [
        Path(directory) / f"{stem}.{EXTENSIONS[fmt]}"
        for fmt in formats
        if fmt != "latex" or typeset
    ]


def check_distinct(paths: Iterable[Path]) -> None:
    """Refuse outputs of one run that share a path, or of which one is inside another (a file
    where a folder of another output goes), before anything is written."""
    seen: dict[Path, int] = {}
    for path in paths:
        path = Path(path)
        if path in seen:
            raise InputError(f"two outputs would both be written to {path}; nothing was written")
        seen[path] = 1
    for path in seen:
        for parent in path.parents:
            if parent in seen:
                raise InputError(
                    f"{parent} would be both a file and the folder of {path}; nothing was written"
                )


def check_not_foreign(paths: Iterable[Path], ours: Callable[[Path], bool]) -> None:
    """Refuse to replace a file at one of `paths` that rsrl did not write (`ours` says which)."""
    for path in paths:
        if path.exists() and not ours(path):
            raise InputError(
                f"{path} is not a file rsrl wrote there; nothing was written: move it, or "
                "choose another output folder"
            )


def _an_export(path: Path) -> bool:
    """Whether `path` is a file an export wrote: its first line, or its metadata, names its
    source."""
    try:
        if path.suffix == ".parquet":
            return "source" in read_metadata(path)
        with path.open(encoding="utf-8") as handle:
            first = handle.readline()
    except Exception:  # unreadable as its kind: not ours
        return False
    return first.startswith("% source: " if path.suffix == ".tex" else "# source: ")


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


TYPESET_CONVERGENCE = (
    "map", "method", "parameter", "value", "runs", "converged_fraction",
    "median_convergence_episode", "ci_low", "ci_high", "settled_fraction",
    "median_settling_episode", "settling_ci_low", "settling_ci_high",
)  # fmt: skip
"""The columns of a convergence table that its LaTeX shows: what a paper's reader needs of both
endpoints (the CSV and parquet have every column)."""


def readable_convergence(table: pd.DataFrame) -> pd.DataFrame:
    """A convergence table for a page: both endpoints with their CIs, the swept values under
    their parameter's name (typeset as its symbol) when one parameter is swept, else the
    ``parameter``/``value`` pair; other headings in words."""
    shown = table[[c for c in TYPESET_CONVERGENCE if c in table.columns]]
    swept = shown["parameter"].unique()
    if len(swept) == 1 and swept[0] == "method":
        shown = shown.drop(columns=["parameter", "value"])
    elif len(swept) == 1 and "," not in swept[0]:
        shown = shown.drop(columns=["parameter", "method"]).rename(columns={"value": swept[0]})
    return shown.rename(columns=lambda name: name if name in PARAMETERS else name.replace("_", " "))


def readable_sensitivity(table: pd.DataFrame) -> pd.DataFrame:
    """The sensitivity table for a page: per claim, map, endpoint and count, its verdicts at
    the tolerances in one column (``a / b / ...``, in the order its heading gives), so that it
    fits a page; the CSV has a column per tolerance."""
    keys = [c for c in results.SENSITIVITY_KEYS if c in table.columns and c != "experiment"]
    tolerances = [c for c in table.columns if c not in results.SENSITIVITY_KEYS]
    if not tolerances:
        return table[keys]
    verdicts = table[tolerances].astype(str).agg(" / ".join, axis=1)
    values = [str(t).removeprefix("tolerance").strip() for t in tolerances]
    heading = "verdicts at tolerance " + " / ".join(values)
    return table[keys].assign(**{heading: verdicts})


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
    own (the paper's Table I, say, given the files' episode tables), which may not take the
    generic ones' names."""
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
            sensitivity,
            "Verdicts under each convergence tolerance",
            sources,
            readable_sensitivity(sensitivity),
        )
    if study is not None and study.tables is not None:
        own = study.tables(files, Episodes(files), n_boot=n_boot, seed=seed)
        taken = sorted(set(own) & {"claims", "claims_sensitivity", EXPERIMENTS_FOLDER})
        if taken:
            raise InputError(f"study {study.name}: its table {taken[0]!r} takes a name of rsrl's")
        tables |= own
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
            text = latex.latex_table(
                table.typeset, table.label or Path(name).name, title=table.title, source=source
            )
            target = directory / f"{name}.tex"
            paths.append(atomic_write(target, lambda t, text=text: t.write_text(text)))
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
    """Every experiment's tables (``experiments/NAME/``) and the report tables of `names`
    under `out`, from verified tables only; every path is planned and checked (`check_distinct`,
    no file rsrl did not write replaced) before the first is written."""
    formats = tuple(formats)
    files = data_files(data, names, registry)
    tables = report_tables(files, registry, study=study, n_boot=n_boot, seed=seed)
    planned = [
        path
        for file in files
        for kind, typeset in EXPERIMENT_TABLES.items()
        for path in table_paths(f"{experiment_folder(file.name)}/{kind}", typeset, out, formats)
    ] + [
        path
        for name, table in tables.items()
        for path in table_paths(name, table.typeset is not None, out, formats)
    ]
    check_distinct(planned)
    check_not_foreign(planned, _an_export)
    written = []
    for file in files:  # one at a time: the episode rows of a family study are large
        each = experiment_tables(file, n_boot=n_boot, seed=seed)
        written += write_exports(each, out, formats, progress)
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


def _map_grids(files: Sequence[DataFile], width: str) -> list:
    """Every map of the data files, from the map text they stored; none when they are more than
    one figure holds."""
    texts = {}
    for file in files:
        texts.update(file.metadata.get("maps", {}))
    if len(texts) > style.MAX_PANELS[width]:
        return []
    return [parse_map(text, source=name, name=name) for name, text in texts.items()]


FigurePlan = tuple[str, Callable[[], Figure], tuple[DataFile, ...]]
"""(stem relative to the bundle, a function drawing the figure, the data it shows)."""


def _figures(
    files: Sequence[DataFile],
    width: str,
    n_boot: int,
    seed: int,
    maps_stem: str | None,
) -> list[FigurePlan]:
    """Every figure of the bundle, to be drawn one at a time in the journal style: the maps
    (``figures/<maps_stem>``, when given), then each experiment's curves, convergence and steps
    (``experiments/NAME/``); experiments on more maps than `style.MAX_PANELS` allows are left
    out."""
    most = style.MAX_PANELS[width]
    files = [f for f in files if derived.runs(f.path)["map"].nunique() <= most]
    plans: list[FigurePlan] = []
    grids = _map_grids(files, width) if maps_stem is not None else []
    if grids:
        plans.append((f"figures/{maps_stem}", lambda: figures.map_figure(grids, width=width),
                      tuple(files)))  # fmt: skip

    def drawn(file: DataFile, kind: str) -> Figure:
        if kind == "convergence":
            runs = derived.runs(file.path)
            summary = summaries.config_summary(runs, n_boot=n_boot, seed=seed)
            label = figures.labels(summary)
            return panel_figure(summary, plots.plot_convergence, width, label=label)
        curves = derived.curves(file.path, n_boot=n_boot, seed=seed)
        x = {"x": "mean_cumulative_steps"} if kind == "steps" else {}
        return panel_figure(
            curves, plots.plot_learning_curves, width, label=figures.labels(curves), **x
        )

    for file in files:
        for kind in ("curves", "convergence", "steps"):
            plans.append(
                (f"{experiment_folder(file.name)}/{kind}", partial(drawn, file, kind), (file,))
            )
    return plans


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

    Writes ``figures/`` (the study's maps, PDF, SVG, PNG at `width`), ``experiments/NAME/``
    (each experiment's figures and convergence table), ``tables/`` (the report tables as LaTeX
    and CSV, and ``tables/preview.tex``, a stand-alone document of every table), ``claims.md``
    and ``PROVENANCE.md``/``.json``. Every path is planned first: no two may meet
    (`check_distinct`), and a file in a planned place that no earlier bundle in `out` wrote (a
    researcher's own) stops the bundle before it writes anything. Files that an earlier bundle
    listed and this one does not write are removed, so the provenance covers every bundle file;
    other files are not touched.
    """
    style.figure_size(width)  # refuse an unknown width before any work
    files = data_files(data, names, registry)
    tables: dict[str, Table] = {}
    for file in files:
        stem = f"{experiment_folder(file.name)}/convergence"
        each = experiment_tables(file, n_boot=n_boot, seed=seed, episodes=False)
        tables[stem] = each[stem]
    report = report_tables(files, registry, study=study, n_boot=n_boot, seed=seed)
    tables |= {f"tables/{name}": table for name, table in report.items()}
    maps_stem = study.maps_figure if study is not None else None
    plans = _figures(files, width, n_boot, seed, maps_stem)

    planned = [
        path
        for stem, table in tables.items()
        for path in table_paths(stem, table.typeset is not None, out, TABLE_FORMATS)
    ]
    planned += [out / "tables" / "preview.tex", out / "claims.md"]
    planned += [out / f"{stem}.{fmt}" for stem, _, _ in plans for fmt in plots.FIGURE_FORMATS]
    planned += [out / "PROVENANCE.md", out / "PROVENANCE.json"]
    check_distinct(planned)
    previous = _listed(out)
    check_not_foreign(planned, lambda path: path.relative_to(out).as_posix() in previous)

    written: dict[Path, tuple[DataFile, ...]] = {}
    for path in write_exports(tables, out, TABLE_FORMATS, progress):
        written[path] = tables[path.relative_to(out).with_suffix("").as_posix()].sources
    texts = [path.read_text() for path in written if path.suffix == ".tex"]
    preview = latex.standalone_document(texts)
    path = atomic_write(out / "tables" / "preview.tex", lambda t: t.write_text(preview))
    written[path] = tuple(files)

    with style.journal_style():
        for stem, draw, sources in plans:
            fig = draw()
            source = "; ".join(s.describe() for s in sources)
            target = out / stem
            saved = plots.save_figure(fig, target.parent, target.name, width=width, source=source)
            for path in saved:
                written[path] = sources
                if progress is not None:
                    progress(path)
            plt.close(fig)

    if "tables/claims" in tables:
        text = _claims_markdown(tables["tables/claims"])
        path = atomic_write(out / "claims.md", lambda t: t.write_text(text))
        written[path] = tables["tables/claims"].sources

    _remove_stale(out, written, previous)
    record = bundle_provenance(files, written, out, width=width, n_boot=n_boot, seed=seed,
                               command=command)  # fmt: skip
    atomic_write(out / "PROVENANCE.md", lambda t: t.write_text(provenance_markdown(record)))
    path = atomic_write(
        out / "PROVENANCE.json", lambda t: t.write_text(json.dumps(record, indent=2) + "\n")
    )
    if progress is not None:
        progress(path)
    return path


TABLE_FORMATS = ("csv", "latex")
"""What the bundle writes of each table."""
BUNDLE_OWN = ("PROVENANCE.md", "PROVENANCE.json")
"""The files every bundle writes, which a later bundle may replace."""


def _listed(out: Path) -> set[str]:
    """The files (relative paths) an earlier bundle in `out` wrote, by its PROVENANCE.json;
    with that record, its own two files too. Empty where no bundle was written."""
    previous = out / "PROVENANCE.json"
    if not previous.is_file():
        return set()
    try:
        listed = {entry["path"] for entry in json.loads(previous.read_text())["files"]}
    except (ValueError, KeyError, TypeError):
        return set()  # not a bundle's provenance: nothing is known to be ours
    return listed | set(BUNDLE_OWN)


def _remove_stale(out: Path, written: Mapping[Path, object], listed: Iterable[str]) -> None:
    """Delete the files the previous bundle in `out` listed that this one did not write."""
    kept = {path.relative_to(out).as_posix() for path in written} | set(BUNDLE_OWN)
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
