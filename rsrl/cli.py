"""The `rsrl` command line: parses, validates and delegates; nothing else.

Every refusal of bad input is one line on stderr, ``rsrl: error: ...`` naming the field and what
is allowed, with exit status 2, before anything is written.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import NoReturn

import pyarrow as pa

from rsrl.config import METHODS, ConfigError, LearnerConfig, check_run_size
from rsrl.grid import BUNDLED_MAPS, MapError, load_map
from rsrl.reference import RuleError

EXIT_FAILURE, EXIT_BAD_INPUT = 1, 2
EXPORT_FORMATS = ("csv", "parquet", "latex", "all")
FIGURE_WIDTHS = ("column", "page")
PARAMETER_FLAGS = {
    "alpha": float,
    "epsilon": float,
    "gamma": float,
    "ep_rule": int,
    "r_goal": float,
    "r_rule_step": float,
    "r_learn_step": float,
    "max_steps": int,
}


class UsageError(Exception):
    """Bad input found after parsing; printed as one line, exit status 2."""


class Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line and exit with status 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_BAD_INPUT, f"rsrl: error: {message}\n")


def build_parser() -> Parser:
    parser = Parser(prog="rsrl", description="Rule-based shallow-trial RL: runs and reports.")
    commands = parser.add_subparsers(dest="command", required=True, parser_class=Parser)

    run = commands.add_parser("run", help="run experiments, or one configuration on a map")
    run.description = (
        "rsrl run fig2 fig3 | all: the paper's experiments into OUT/<name>.parquet; "
        "rsrl run --map FILE --method M [parameters]: one configuration into OUT/NAME.parquet."
    )
    run.add_argument("experiment", nargs="*", help="fig2 fig3 fig4 fig5, all, or your own")
    run.add_argument("--experiments", type=Path, action="append", default=[], metavar="FILE",
                     help="a TOML file of your own experiments (repeatable)")  # fmt: skip
    run.add_argument("--map", help=f"{', '.join(BUNDLED_MAPS)} or a map file (one configuration)")
    run.add_argument("--method", choices=METHODS, default=None, help="with --map (default rsrl)")
    for name, kind in PARAMETER_FLAGS.items():
        run.add_argument(
            f"--{name.replace('_', '-')}", dest=name, type=kind, default=None,
            help=f"with --map; default: the map's Table I {name}",
        )  # fmt: skip
    run.add_argument("--name", default=None, help="with --map: output name (default MAP_METHOD)")
    run.add_argument("--root-seed", type=int, default=None, help="root of the seeds (default 0)")
    run.add_argument("--seeds", type=int, default=100, help="runs per configuration (100)")
    run.add_argument("--episodes", type=int, default=600, help="learning episodes per run (600)")
    run.add_argument("--jobs", type=int, default=None,
                     help="processes (default: all cores; 1 with --map)")  # fmt: skip
    run.add_argument("--backend", default="loky", help="loky (local) or dask")
    run.add_argument("--scheduler", default=None, help="dask scheduler address (with dask)")
    run.add_argument("--force", action="store_true", help="recompute even what is cached")
    run.add_argument("--out", type=Path, default=Path("data"), help="output folder (data)")

    listing = commands.add_parser(
        "experiments", help="list the experiments and their configurations"
    )
    listing.add_argument("--experiments", type=Path, action="append", default=[], metavar="FILE")

    maps = commands.add_parser("maps", help="draw maps to PNG and print their rule-walk statistics")
    maps.add_argument(
        "--map", action="append", default=None, help="a map (repeatable; default both)"
    )
    maps.add_argument("--walks", type=int, default=1000, help="rule-only walks per map (1000)")
    maps.add_argument("--root-seed", type=int, default=0, help="root of the walks' seed (0)")
    maps.add_argument("--out", type=Path, default=Path("reports/figures"), help="PNG folder")

    report = commands.add_parser("report", help="execute notebooks into reports/*.html")
    report.description = (
        "With no options: the CSV tables, every report and the index. NAME... renders only "
        "those notebooks; --tables and --index write only the tables or the index."
    )
    report.add_argument("name", nargs="*", help="report names (default: all)")
    report.add_argument("--tables", action="store_true", help="write reports/tables/*.csv")
    report.add_argument("--index", action="store_true", help="write reports/index.html")
    report.add_argument("--data", type=Path, default=None, help="experiment tables (data/)")
    report.add_argument("--reports", type=Path, default=None, help="output folder (reports/)")

    export = commands.add_parser("export", help="tables as CSV, parquet or LaTeX; a paper bundle")
    export.description = (
        "rsrl export [EXPERIMENT...] --format F: per experiment its episode rows, run table and "
        "convergence table, and the report tables (claims, their sensitivity, Table I), into "
        "OUT (LaTeX: the summary tables only). rsrl export --bundle DIR: every figure, table, "
        "the claims and PROVENANCE.md/.json, ready for a paper."
    )
    export.add_argument("experiment", nargs="*", help="experiments to export (default: all found)")
    export.add_argument("--format", choices=EXPORT_FORMATS, default=None,
                        help="csv (default), parquet, latex or all")  # fmt: skip
    export.add_argument("--bundle", type=Path, default=None, metavar="DIR",
                        help="write the paper bundle into DIR instead")  # fmt: skip
    export.add_argument("--figure-width", choices=FIGURE_WIDTHS, default="column",
                        help="bundle figures 3.5 in (column) or 7.2 in (page) wide")  # fmt: skip
    export.add_argument("--data", type=Path, default=Path("data"), help="parquet folder (data)")
    export.add_argument(
        "--out", type=Path, default=Path("reports/export"), help="output folder (reports/export)"
    )

    info = commands.add_parser("info", help="print the provenance of a results file")
    info.add_argument("file", type=Path)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the `rsrl` console script."""
    args = build_parser().parse_args(argv)
    args.command_line = ["rsrl", *(sys.argv[1:] if argv is None else argv)]
    from rsrl.experiments.registry import RegistryError

    handlers = {
        "run": _run, "experiments": _experiments, "maps": _maps, "report": _report,
        "export": _export, "info": _info,
    }  # fmt: skip
    try:
        return handlers[args.command](args)
    except ConfigError as error:
        print(f"rsrl: error: --{error.field.replace('_', '-')}: {error}", file=sys.stderr)
    except (UsageError, MapError, RuleError, RegistryError) as error:
        print(f"rsrl: error: {error}", file=sys.stderr)
    except BrokenPipeError:
        sys.stderr.close()
        return 0
    except OSError as error:  # a file or folder the system refused, or an unreachable cluster
        where = f"{error.filename}: " if error.filename else ""
        print(f"rsrl: error: {where}{error.strerror or error}", file=sys.stderr)
    return EXIT_BAD_INPUT


def _check_output_folder(flag: str, folder: Path) -> None:
    """Refuse an output folder that is a file or cannot be created or written, before any work."""
    existing = folder
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise UsageError(f"{flag} = {folder}: {existing} is not a folder")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise UsageError(f"{flag} = {folder}: {existing} is not writable")


def _check_plain_name(flag: str, name: str) -> None:
    if not name or Path(name).name != name or name.startswith(".") or len(name) > 64:
        raise UsageError(f"{flag} = {name!r} is not a plain file name (at most 64 characters)")


def _check_whole(flag: str, value: int, minimum: int) -> None:
    if value < minimum:
        raise UsageError(f"{flag} = {value} is out of range; allowed: {flag[2:]} >= {minimum}")


def _run(args: argparse.Namespace) -> int:
    from rsrl.experiments.registry import Configuration, Experiment, load_registry, select
    from rsrl.runner import BACKENDS, Settings, run_experiments, total_steps

    check_run_size(args.seeds, args.episodes)
    if args.backend not in BACKENDS:
        raise UsageError(f"--backend = {args.backend!r} is unknown; allowed: {', '.join(BACKENDS)}")
    if args.scheduler is not None and args.backend != "dask":
        raise UsageError("--scheduler needs --backend dask")
    _check_output_folder("--out", args.out)
    root_seed = 0 if args.root_seed is None else args.root_seed
    _check_whole("--root-seed", root_seed, 0)
    if args.map is not None:
        if args.experiment or args.experiments:
            raise UsageError("give either experiment names or --map, not both")
        grid = load_map(args.map)
        config = _config(grid.name, args)
        name = args.name if args.name is not None else f"{grid.name}_{config.method}"
        _check_plain_name("--name", name)
        config_id = f"{name}/{grid.name}/{config.method}"
        experiments = [
            Experiment(name, name, (Configuration(name, config_id, grid, config, ()),), "--map")
        ]
        jobs = 1 if args.jobs is None else args.jobs
    else:
        given = [
            f"--{n.replace('_', '-')}" for n in PARAMETER_FLAGS if getattr(args, n) is not None
        ]
        extras = [flag for flag, used in (("--method", args.method), ("--name", args.name)) if used]
        if given or extras:
            raise UsageError(
                f"{(given + extras)[0]} applies to --map runs; to sweep parameters of named "
                "experiments, write an experiments file (--experiments FILE)"
            )
        if not args.experiment:
            raise UsageError("name experiments to run (fig2 fig3 fig4 fig5, all) or give --map")
        experiments = select(load_registry(args.experiments), args.experiment)
        jobs = (os.cpu_count() or 1) if args.jobs is None else args.jobs
    _check_whole("--jobs", jobs, 1)
    for configuration in (c for e in experiments for c in e.configurations):
        check_run_size(args.seeds, args.episodes, configuration.learner.ep_rule)
    settings = Settings(
        seeds=args.seeds, episodes=args.episodes, root_seed=root_seed, jobs=jobs, out=args.out,
        backend=args.backend, scheduler=args.scheduler, force=args.force,
    )  # fmt: skip
    paths = run_experiments(experiments, settings)
    for path in paths:
        print(f"wrote {path} ({path.stat().st_size / 1e6:.1f} MB)")
    print(f"{total_steps(paths):,} environment steps in {len(paths)} table(s)")
    return 0


def _config(map_name: str, args: argparse.Namespace) -> LearnerConfig:
    from rsrl.experiments.registry import base_config

    given = {
        name: getattr(args, name) for name in PARAMETER_FLAGS if getattr(args, name) is not None
    }
    return base_config(map_name, args.method or "rsrl").with_changes(**given)


def _experiments(args: argparse.Namespace) -> int:
    from rsrl.experiments.registry import format_value, load_registry

    for experiment in load_registry(args.experiments).values():
        print(f"{experiment.name}: {experiment.title} ({experiment.source})")
        for c in experiment.configurations:
            learner = c.learner
            params = " ".join(
                f"{name}={format_value(getattr(learner, name))}"
                for name in ("method", "alpha", "epsilon", "gamma", "ep_rule", "r_goal",
                             "r_rule_step", "r_learn_step", "max_steps")
            )  # fmt: skip
            print(f"  {c.config_id:<32} {params}")
    return 0


def _maps(args: argparse.Namespace) -> int:
    from rsrl.mapstats import draw_map, walk_statistics

    _check_whole("--walks", args.walks, 1)
    _check_whole("--root-seed", args.root_seed, 0)
    _check_output_folder("--out", args.out)
    grids = [load_map(spec) for spec in (args.map or BUNDLED_MAPS)]
    for grid in grids:
        stats = walk_statistics(grid, n_walks=args.walks, root_seed=args.root_seed)
        path = draw_map(grid, args.out)
        print(f"{grid.name}: {stats.describe()}; drawn to {path}")
    return 0


def _report(args: argparse.Namespace) -> int:
    from rsrl import paths, report

    data = paths.folder(args.data, paths.DATA)
    reports = paths.folder(args.reports, paths.REPORTS)
    unknown = [n for n in args.name if n not in report.REPORTS]
    if unknown:
        raise UsageError(f"unknown report {unknown[0]!r}; allowed: {', '.join(report.REPORTS)}")
    everything = not (args.name or args.tables or args.index)
    needed = {e for n in (args.name or report.REPORTS) for e in report.REPORTS[n][1]}
    needed |= set(report.EXPERIMENTS) if (everything or args.tables) else set()
    missing = sorted(e for e in needed if not (data / f"{e}.parquet").exists())
    if missing and (args.name or args.tables or everything):
        raise UsageError(
            f"{data}: no {missing[0]}.parquet; run `rsrl run {' '.join(missing)}` first"
        )
    _check_output_folder("--reports", reports)
    tables = reports / "tables"
    if args.index and not (everything or args.tables):
        absent = [f for f in report.TABLE_FILES if not (tables / f).exists()]
        if absent:
            raise UsageError(f"{tables}: no {absent[0]}; run `rsrl report --tables` first")
    parameters = {
        "data_dir": str(data.resolve()),
        "figures_dir": str((reports / "figures").resolve()),
    }
    if everything or args.tables:
        try:
            written = report.write_tables(data, tables)
        except pa.ArrowException as error:
            raise UsageError(
                f"{data}: an experiment table is not readable parquet ({error})"
            ) from None
        for path in written:
            print(f"wrote {path}")
    for name in args.name or (report.REPORTS if everything else ()):
        try:
            print(f"wrote {report.render(name, paths.NOTEBOOKS, reports, parameters)}")
        except report.NotebookError as error:  # the input was fine; the notebook's code failed
            print(f"rsrl: error: {error}", file=sys.stderr)
            return EXIT_FAILURE
    if everything or args.index:
        print(f"wrote {report.write_index(reports, tables)}")
    return 0


def _export(args: argparse.Namespace) -> int:
    from rsrl import bundle
    from rsrl.experiments.registry import load_registry
    from rsrl.store import read_metadata

    names = args.experiment or sorted(p.stem for p in args.data.glob("*.parquet"))
    for name in names:
        _check_plain_name("experiment", name)
    if args.bundle is not None and args.format is not None:
        raise UsageError("--format applies to tables; --bundle writes every format it needs")
    out = args.out if args.bundle is None else args.bundle
    _check_output_folder("--out" if args.bundle is None else "--bundle", out)
    if not names:
        raise UsageError(f"--data = {args.data}: no parquet tables to export")
    missing = [n for n in names if not (args.data / f"{n}.parquet").exists()]
    if missing:
        raise UsageError(f"{args.data}: no {missing[0]}.parquet to export")
    for name in names:
        try:
            read_metadata(args.data / f"{name}.parquet")
        except pa.ArrowException as error:
            raise UsageError(
                f"{args.data / name}.parquet: not readable parquet ({error})"
            ) from None
    registry = load_registry()

    def progress(path: Path) -> None:
        print(f"wrote {path}", flush=True)

    if args.bundle is not None:
        bundle.write_bundle(
            args.data, args.bundle, names, registry, width=args.figure_width,
            command=args.command_line, progress=progress,
        )  # fmt: skip
        return 0
    fmt = args.format or "csv"
    formats = bundle.FORMATS if fmt == "all" else (fmt,)
    bundle.export(args.data, out, names, formats, registry, progress=progress)
    return 0


def _info(args: argparse.Namespace) -> int:
    from rsrl.store import read_metadata

    if not args.file.is_file():
        raise UsageError(f"{args.file}: no such file")
    try:
        metadata = read_metadata(args.file)
    except Exception as error:
        raise UsageError(f"{args.file}: not a parquet file ({error})") from None
    if not metadata:
        raise UsageError(f"{args.file}: a parquet file without rsrl metadata")
    print(json.dumps(metadata, indent=2, sort_keys=True))
    return 0


if __name__ == "__main__":
    sys.exit(main())
