"""The `rsrl` command line: parses, validates and delegates; nothing else.

Every refusal of bad input is one line on stderr, ``rsrl: error: ...`` naming the field and what
is allowed, with exit status 2, before anything is written. Folders are resolved against the
working directory: `data/` for results (``--data``) and `reports/` for pages (``--reports``).
The learner flags, their types, ranges and help come from the parameter declarations
(`rsrl.model.config.PARAMETERS`).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import signal
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, NoReturn

from rsrl.limits import (
    MAX_WALKS,
    InputError,
    check_arguments,
    check_name,
    check_output_folder,
    check_run_request,
    check_whole,
)
from rsrl.model.config import (
    METHODS,
    PARAMETERS,
    PROTOCOL,
    ConfigError,
    LearnerConfig,
    Parameter,
    check_run_size,
)
from rsrl.model.grid import BUNDLED_MAPS, load_map
from rsrl.paths import DATA_FOLDER, REPORTS_FOLDER
from rsrl.processes import Terminated, stop_workers, stopping_signals, worker_death

if TYPE_CHECKING:  # for annotations only: the command line starts without them
    from rsrl.execution.registry import Experiment
    from rsrl.publish.study import Report

EXIT_FAILURE, EXIT_BAD_INPUT = 1, 2
EXIT_INTERRUPTED = 130
EXIT_TERMINATED = 143
EXPORT_FORMATS = ("csv", "parquet", "latex", "all")
FIGURE_WIDTHS = ("column", "page")
NEGATIVE_NUMBER = re.compile(
    r"^-((\d+\.?\d*|\.\d+)([eE][+-]?\d+)?|inf|infinity|nan)$", re.IGNORECASE
)
"""What argparse must take for a negative number, not an option: -1, -.5, -1e-3, -inf."""
STOPPED = "finished units are cached and no file is half-written: rerun to resume"
PACKAGE = Path(__file__).resolve().parent
"""The installed package, whose files (code, registries, maps, notebooks) no output may
replace."""


class UsageError(InputError):
    """Bad input found after parsing; printed as one line, exit status 2."""


class Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line and exit with status 2.

    Negative numbers in any notation (``--r-learn-step -1e-3``) are values, not options.
    """

    def __init__(self, *args: object, **kwargs: object) -> None:
        super().__init__(*args, **kwargs)  # type: ignore[arg-type]
        self._negative_number_matcher = NEGATIVE_NUMBER

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_BAD_INPUT, f"rsrl: error: {message}\n")


class Version(argparse.Action):
    """``--version``: prints the installed version and exits, reading the package metadata
    (a good part of a quick command's start) only when asked."""

    def __init__(self, option_strings: Sequence[str], dest: str = argparse.SUPPRESS) -> None:
        super().__init__(
            option_strings, dest, nargs=0, default=argparse.SUPPRESS,
            help="show program's version number and exit",
        )  # fmt: skip

    def __call__(self, parser: argparse.ArgumentParser, *_: object) -> NoReturn:
        from rsrl import __version__

        print(f"rsrl {__version__}")
        parser.exit()


def _add_parameter(parser: argparse.ArgumentParser, parameter: Parameter) -> None:
    """A learner flag from its declaration: type, choices, allowed range and help."""
    help_text = f"{parameter.help}; allowed: {parameter.allowed()} (default: the map's base)"
    kind = {float: float, int: int, str: str}[parameter.kind]
    parser.add_argument(
        parameter.flag,
        dest=parameter.name,
        type=kind,
        default=None,
        choices=parameter.choices or None,
        metavar=None if parameter.choices else parameter.name.upper(),
        help=help_text.replace("%", "%%"),
    )


def _add_folders(parser: argparse.ArgumentParser, *, reports: bool) -> None:
    parser.add_argument(
        "--data", type=Path, default=DATA_FOLDER, help=f"results folder (./{DATA_FOLDER})"
    )
    if reports:
        parser.add_argument(
            "--reports", type=Path, default=REPORTS_FOLDER, help=f"pages (./{REPORTS_FOLDER})"
        )


def build_parser() -> Parser:
    parser = Parser(prog="rsrl", description="Rule-based shallow-trial RL: runs and reports.")
    parser.add_argument("--version", action=Version)
    commands = parser.add_subparsers(dest="command", required=True, parser_class=Parser)

    run = commands.add_parser("run", help="run experiments, or one configuration on a map")
    run.description = (
        "rsrl run fig2 fig3 | all | NAME --experiments FILE: experiments into DATA/<name>.parquet; "
        "rsrl run --map FILE [learner flags]: one configuration into DATA/NAME.parquet."
    )
    run.add_argument("experiment", nargs="*", help="fig2 fig3 fig4 fig5, all, or your own")
    run.add_argument("--experiments", type=Path, action="append", default=[], metavar="FILE",
                     help="a TOML file of your own experiments (repeatable)")  # fmt: skip
    run.add_argument("--map", help=f"{', '.join(BUNDLED_MAPS)} or a map file (one configuration)")
    learner = run.add_argument_group("learner flags (with --map)")
    for parameter in PARAMETERS.values():
        _add_parameter(learner, parameter)
    run.add_argument(
        "--name",
        default=None,
        help="with --map: output name (default MAP_METHOD, MAP_METHOD_LEARNER for another learner)",
    )
    run.add_argument(
        "--root-seed",
        type=int,
        default=None,
        help=f"root of the seeds (default {PROTOCOL.root_seed})",
    )
    run.add_argument(
        "--seeds",
        type=int,
        default=None,
        help=f"runs per configuration (the experiment's, or {PROTOCOL.seeds})",
    )
    run.add_argument("--episodes", type=int, default=PROTOCOL.episodes,
                     help=f"learning episodes per run ({PROTOCOL.episodes})")  # fmt: skip
    run.add_argument("--jobs", type=int, default=None,
                     help="processes (default: all cores; 1 with --map)")  # fmt: skip
    run.add_argument("--backend", default="loky", help="loky (local) or dask")
    run.add_argument("--scheduler", default=None, help="dask scheduler address (with dask)")
    run.add_argument("--force", action="store_true", help="recompute even what is cached")
    run.add_argument("--data", "--out", dest="data", type=Path, default=DATA_FOLDER,
                     help=f"results folder (./{DATA_FOLDER}); --out is the same")  # fmt: skip

    listing = commands.add_parser(
        "experiments", help="list the experiments and their configurations"
    )
    listing.add_argument("--experiments", type=Path, action="append", default=[], metavar="FILE")

    maps = commands.add_parser("maps", help="draw maps to PNG and print their rule-walk statistics")
    maps.add_argument(
        "--map", action="append", default=None, help="a map (repeatable; default both)"
    )
    maps.add_argument("--walks", type=int, default=1000, help="rule-only walks per map (1000)")
    maps.add_argument("--root-seed", type=int, default=PROTOCOL.root_seed,
                      help=f"root of the walks' seed ({PROTOCOL.root_seed})")  # fmt: skip
    maps.add_argument("--out", type=Path, default=REPORTS_FOLDER / "figures", help="PNG folder")
    generate = maps.add_subparsers(title="actions", parser_class=Parser).add_parser(
        "generate", help="write a seeded family of random solvable maps and its manifest"
    )
    generate.description = (
        "rsrl maps generate FAMILY --count N --seed S --out DIR: maps FAMILY-sS-000... as map "
        "files in DIR with DIR/MANIFEST.json, one line per map."
    )
    generate.set_defaults(command="maps generate")
    generate.add_argument("family", metavar="FAMILY", help="blocks or pockets")
    generate.add_argument("--count", type=int, required=True, help="number of maps")
    generate.add_argument("--seed", type=int, default=0, help="seed of the family (0)")
    generate.add_argument("--out", type=Path, required=True, help="folder of the map files")
    generate.add_argument("--shortest-path", type=int, nargs=2, metavar=("LO", "HI"),
                          help="allowed range of L* (default: any)")  # fmt: skip
    generate.add_argument("--density", type=float, help="obstacle share (family default)")
    generate.add_argument("--walks", type=int, default=1000, help="rule-only walks per map (1000)")
    generate.add_argument("--walk-success", type=float, default=0.95,
                          help="share of walks reaching the goal in 100·L* (0.95)")  # fmt: skip
    generate.add_argument("--max-attempts", type=int, default=1000,
                          help="layouts tried per map before giving up (1000)")  # fmt: skip

    report = commands.add_parser("report", help="execute notebooks into reports/*.html")
    report.description = (
        "With no names or options: the CSV tables, the paper's pages (beyond.html included), a "
        "page per experiment of your --experiments files, and the index. NAME... renders "
        "those pages only: a paper report (fig1_maps, table1, fig2_learning_rate, ...) or any "
        "experiment (its sweep report, REPORTS/NAME.html). --tables and --index write only "
        "the tables or the index."
    )
    report.add_argument("name", nargs="*", help="pages to render (default: all)")
    report.add_argument("--experiments", type=Path, action="append", default=[], metavar="FILE",
                        help="a TOML file of your own experiments (repeatable)")  # fmt: skip
    report.add_argument("--tables", action="store_true", help="write REPORTS/tables/*.csv")
    report.add_argument("--index", action="store_true", help="write REPORTS/index.html")
    report.add_argument(
        "--jobs", type=int, default=None, help="pages rendered, experiments decided at once (cores)"
    )
    report.add_argument("--force", action="store_true", help="render even pages that are fresh")
    _add_folders(report, reports=True)

    export = commands.add_parser("export", help="tables as CSV, parquet or LaTeX; a paper bundle")
    export.description = (
        "rsrl export [EXPERIMENT...] --format F: per experiment its episode rows, run table and "
        "convergence table, and the report tables (claims, their sensitivity, Table I), into "
        "OUT (LaTeX: the summary tables only). rsrl export --bundle DIR: every figure, table, "
        "the claims and PROVENANCE.md/.json, ready for a paper (by default of the study's own "
        "experiments: the paper's Figs. 2-5)."
    )
    export.add_argument(
        "experiment",
        nargs="*",
        help="experiments to export (default: all found; --bundle: the study's)",
    )
    export.add_argument("--format", choices=EXPORT_FORMATS, default=None,
                        help="csv (default), parquet, latex or all")  # fmt: skip
    export.add_argument("--bundle", type=Path, default=None, metavar="DIR",
                        help="write the paper bundle into DIR instead")  # fmt: skip
    export.add_argument("--figure-width", choices=FIGURE_WIDTHS, default="column",
                        help="bundle figures 3.5 in (column) or 7.2 in (page) wide")  # fmt: skip
    export.add_argument("--experiments", type=Path, action="append", default=[], metavar="FILE",
                        help="a TOML file of experiments and claims (repeatable)")  # fmt: skip
    _add_folders(export, reports=False)
    export.add_argument(
        "--out",
        type=Path,
        default=REPORTS_FOLDER / "export",
        help=f"output folder (./{REPORTS_FOLDER / 'export'})",
    )

    info = commands.add_parser("info", help="print the provenance of a results file")
    info.add_argument("file", type=Path)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the `rsrl` console script."""
    arguments = sys.argv[1:] if argv is None else list(argv)
    _quiet_resource_tracker()
    try:
        check_arguments(arguments)
    except InputError as error:
        print(f"rsrl: error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    args = build_parser().parse_args(arguments)
    args.command_line = ["rsrl", *arguments]
    # Imported once the arguments parse, as each handler imports what it uses: `--version` and
    # `--help` start without numpy, and no command loads scipy or numba before it needs them.
    from rsrl.model.learner import NumericError, RuleError
    from rsrl.statistics.claims import ClaimError

    handlers = {
        "run": _run, "experiments": _experiments, "maps": _maps, "report": _report,
        "export": _export, "info": _info, "maps generate": _generate_maps,
    }  # fmt: skip
    received: set[int] = set()
    try:
        with stopping_signals() as received:
            return handlers[args.command](args)
    except ConfigError as error:  # a learner parameter or a run's count: named by its flag
        print(f"rsrl: error: --{error.field.replace('_', '-')}: {error}", file=sys.stderr)
    except (InputError, RuleError, ClaimError, NumericError) as error:
        print(f"rsrl: error: {_flagged(error)}", file=sys.stderr)
    except Terminated:
        stop_workers()
        print(f"rsrl: stopped by SIGTERM; {STOPPED}", file=sys.stderr)
        return EXIT_TERMINATED
    except KeyboardInterrupt:
        stop_workers()
        print(f"rsrl: interrupted; {STOPPED}", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        sys.stderr.close()
        return 0
    except MemoryError:
        print(f"rsrl: error: out of memory; {STOPPED}", file=sys.stderr)
        return EXIT_FAILURE
    except OSError as error:  # a file or folder the system refused, or an unreachable cluster
        where = f"{error.filename}: " if error.filename else ""
        print(f"rsrl: error: {where}{error.strerror or error}", file=sys.stderr)
    except Exception as error:
        death = worker_death(error)
        if death is None:
            raise
        stop_workers()
        if received:  # Ctrl-C or SIGTERM killed a worker before it reached the main process
            stopped = "stopped by SIGTERM" if signal.SIGTERM in received else "interrupted"
            print(f"rsrl: {stopped}; {STOPPED}", file=sys.stderr)
            return EXIT_TERMINATED if signal.SIGTERM in received else EXIT_INTERRUPTED
        print(f"rsrl: error: {death}; {STOPPED}", file=sys.stderr)
        return EXIT_FAILURE
    return EXIT_BAD_INPUT


RESOURCE_TRACKER_NOTICE = "ignore:resource_tracker:UserWarning"
"""A warning filter, as PYTHONWARNINGS takes it, for loky's resource tracker."""


def _quiet_resource_tracker() -> None:
    """Keep loky's resource tracker from warning after a killed run.

    The tracker is a process of its own that outlives a run killed outright (SIGKILL), frees
    the semaphores and shared-memory folders the run held, and warns about each kind ("leaked
    semlock objects"); after a kill on purpose that is noise, not news. Child processes take
    their warning filters from PYTHONWARNINGS, which this extends (the user's own entries stay).
    """
    entries = [e for e in os.environ.get("PYTHONWARNINGS", "").split(",") if e]
    if RESOURCE_TRACKER_NOTICE not in entries:
        os.environ["PYTHONWARNINGS"] = ",".join([RESOURCE_TRACKER_NOTICE, *entries])


FLAGS = {"root_seed": "--root-seed", "jobs": "--jobs", "backend": "--backend",
         "scheduler": "--scheduler", "name": "--name", "walks": "--walks"}  # fmt: skip
"""The flags of the fields the shared checks (`rsrl.limits`) name, as a refusal shows them."""


def _flagged(error: InputError) -> str:
    """A refusal as one line, led by the flag of the field it names (when it has one)."""
    flag = FLAGS.get(getattr(error, "field", None) or "")
    return f"{flag}: {error}" if flag else str(error)


def _check_output(flag: str, folder: Path) -> None:
    """Refuse an output folder before any work (`check_output_folder`): one that cannot be
    written, one inside the package's own files, or one that holds result tables (the results
    folder: an output there would sit among, or replace, what every reader reads)."""
    from rsrl.execution.verify import holds_tables

    check_output_folder(flag, folder, protected=(PACKAGE,))
    table = holds_tables(folder) if folder.is_dir() else None
    if table is not None:
        raise UsageError(
            f"{flag} = {folder}: it holds result tables ({table.name}); allowed: a folder of "
            "its own, not the results folder"
        )


def _check_names(what: str, names: Sequence[str]) -> None:
    """Refuse a name given as an argument that is not a plain name (`check_name`)."""
    for name in names:
        try:
            check_name(what, name)
        except InputError as error:
            raise UsageError(str(error)) from None


def _given_parameters(args: argparse.Namespace) -> dict[str, object]:
    return {name: getattr(args, name) for name in PARAMETERS if getattr(args, name) is not None}


def _run(args: argparse.Namespace) -> int:
    from rsrl.api import default_jobs
    from rsrl.execution.registry import select, single
    from rsrl.execution.runner import Settings, backend_problem, run_experiments, total_steps
    from rsrl.paper import STUDY

    seeds = PROTOCOL.seeds if args.seeds is None else args.seeds
    check_run_size(seeds, args.episodes)
    root_seed = PROTOCOL.root_seed if args.root_seed is None else args.root_seed
    default = 1 if args.map is not None else default_jobs()
    jobs = default if args.jobs is None else args.jobs
    check_run_request(root_seed=root_seed, jobs=jobs, backend=args.backend,
                      scheduler=args.scheduler)  # fmt: skip
    problem = backend_problem(args.backend, args.scheduler)
    if problem is not None:
        raise UsageError(problem)
    check_output_folder("--data", args.data)
    if args.map is not None:
        if args.experiment or args.experiments:
            raise UsageError("give either experiment names or --map, not both")
        if args.name is not None:
            check_name("name", args.name)
        grid = load_map(args.map)
        config = _config(grid.name, args)
        experiments = [single(grid, config, args.name)]
    else:
        given = [PARAMETERS[name].flag for name in _given_parameters(args)]
        extras = ["--name"] if args.name is not None else []
        if given or extras:
            raise UsageError(
                f"{(given + extras)[0]} applies to --map runs; to sweep parameters of named "
                "experiments, write an experiments file (--experiments FILE)"
            )
        if not args.experiment:
            raise UsageError("name experiments to run (fig2 fig3 fig4 fig5, all) or give --map")
        _check_names("experiment", [n for n in args.experiment if n != "all"])
        experiments = select(STUDY.registry(args.experiments), args.experiment)
    settings = Settings(
        seeds=seeds, episodes=args.episodes, root_seed=root_seed, jobs=jobs, out=args.data,
        backend=args.backend, scheduler=args.scheduler, force=args.force,
        override_seeds=args.seeds is not None,
    )  # fmt: skip
    for configuration in (c for e in experiments for c in e.configurations):
        check_run_size(
            settings.seeds_of(configuration), args.episodes, configuration.learner.ep_rule
        )
    written: list[Path] = []
    paths = run_experiments(experiments, settings, on_written=written.append)
    for path in paths:
        state = "wrote" if path in written else "fresh (cached, not rewritten)"
        print(f"{state} {path} ({path.stat().st_size / 1e6:.1f} MB)")
    if not written:
        print(f"nothing computed: every table is fresh and its runs are cached in {args.data}")
    print(f"run tables and learning curves of each: {args.data / 'derived'}/NAME.*.parquet")
    print(f"{total_steps(paths):,} environment steps in {len(paths)} table(s)")
    return 0


def _config(map_name: str, args: argparse.Namespace) -> LearnerConfig:
    from rsrl.paper import STUDY

    given = _given_parameters(args)
    method = given.pop("method", METHODS[0])
    return STUDY.base_config(map_name, method).with_changes(**given)


def _experiments(args: argparse.Namespace) -> int:
    from rsrl.execution.registry import format_value
    from rsrl.paper import STUDY

    for experiment in STUDY.registry(args.experiments).values():
        print(f"{experiment.name}: {experiment.title} ({experiment.source})")
        for c in experiment.configurations:
            params = " ".join(
                f"{name}={format_value(getattr(c.learner, name))}" for name in PARAMETERS
            )
            print(f"  {c.config_id:<32} {params}")
        for claim in experiment.claims:
            print(f"  claim {claim.id}: {claim.text}")
    return 0


def _maps(args: argparse.Namespace) -> int:
    check_whole("walks", args.walks, 1, MAX_WALKS)
    check_whole("root_seed", args.root_seed, 0)
    _check_output("--out", args.out)
    grids = [load_map(spec) for spec in (args.map or BUNDLED_MAPS)]
    names = [grid.name for grid in grids]
    twice = next((name for name in names if names.count(name) > 1), None)
    if twice is not None:  # each map is drawn to OUT/<name>.png
        raise UsageError(f"--map: two maps are named {twice!r}; they would be drawn to one file")
    from rsrl.model.mapstats import walk_statistics  # the walks load numba, the drawing matplotlib
    from rsrl.publish.figures import draw_map

    for grid in grids:
        stats = walk_statistics(grid, n_walks=args.walks, root_seed=args.root_seed)
        path = draw_map(grid, args.out)
        print(f"{grid.name}: {stats.describe()}; drawn to {path}")
    return 0


def _generate_maps(args: argparse.Namespace) -> int:
    from rsrl.model.families import MapFamily, MapGenerationError, generate_maps, write_family

    if args.map is not None:
        raise UsageError("--map belongs to `rsrl maps`, not to `rsrl maps generate`")
    optional = {"shortest_path": args.shortest_path, "density": args.density}
    try:
        spec = MapFamily(
            family=args.family, count=args.count, seed=args.seed, walks=args.walks,
            walk_success=args.walk_success, max_attempts=args.max_attempts,
            **{field: value for field, value in optional.items() if value is not None},
        )  # fmt: skip
    except MapGenerationError as error:
        flag = "FAMILY" if error.field == "family" else f"--{error.field.replace('_', '-')}"
        raise UsageError(f"{flag}: {error}") from None
    _check_output("--out", args.out)
    try:
        maps = generate_maps(spec)
    except MapGenerationError as error:
        raise UsageError(str(error)) from None
    for generated in maps:
        print(generated.describe())
    paths = write_family(spec, maps, args.out)
    print(f"wrote {len(maps)} maps and {paths[-1]}")
    return 0


def _report(args: argparse.Namespace) -> int:
    from rsrl.api import default_jobs
    from rsrl.execution.verify import check_report_inputs
    from rsrl.paper import STUDY
    from rsrl.publish import pages

    _check_names("name", args.name)
    registry = STUDY.registry(args.experiments)
    everything = not (args.name or args.tables or args.index)
    try:
        if args.name:
            chosen = pages.resolve(args.name, STUDY.pages, registry, args.data)
        elif everything:
            user = [n for n, e in registry.items() if not STUDY.defines(e)]
            found = [n for n in user if (args.data / f"{n}.parquet").is_file()]
            chosen = pages.resolve([*STUDY.pages, *found], STUDY.pages, registry, args.data)
        else:
            chosen = []
    except KeyError as error:
        raise UsageError(error.args[0]) from None
    _check_pages(chosen, registry)
    tabled = [e for e in registry.values() if (args.data / f"{e.name}.parquet").is_file()]
    if everything or args.tables:
        needed = [*STUDY.required] if everything else []
        missing = [n for n in needed if not (args.data / f"{n}.parquet").is_file()]
        if missing or not tabled:
            names = " ".join(missing) or "all"
            raise UsageError(f"{args.data}: no {(missing or ['experiment'])[0]}.parquet; "
                             f"run `rsrl run {names}` first")  # fmt: skip
    read = [e.name for e in tabled] if (everything or args.tables) else []
    for page in chosen:
        try:
            files = pages.page_inputs(page, args.data)
        except FileNotFoundError as error:
            raise UsageError(str(error)) from None
        read += [f.stem for f in files if f.stem not in read]
    check_report_inputs(args.data, read, registry)  # every table a page or table reads
    _check_output("--reports", args.reports)
    tables = args.reports / "tables"
    if args.index and not (everything or args.tables):
        absent = [f for f in pages.TABLE_FILES if not (tables / f).exists()]
        if absent:
            raise UsageError(f"{tables}: no {absent[0]}; run `rsrl report --tables` first")
    jobs = default_jobs() if args.jobs is None else args.jobs
    check_whole("jobs", jobs, 1)
    if everything or args.tables:
        written = pages.write_report_tables(args.data, tables, tabled, jobs=jobs)
        for path in written:
            print(f"wrote {path}")
        if not written:
            print(f"fresh (inputs unchanged) {tables}/{{{','.join(pages.TABLE_FILES)}}}")

    def done(page: pages.Report, rendered: pages.Rendered) -> None:
        state = "fresh (inputs unchanged)" if rendered.fresh else "wrote"
        print(f"{state} {rendered.path} ({rendered.seconds:.1f} s)", flush=True)

    if chosen:
        pages.refresh_derived(chosen, args.data, registry)
        print(f"rendering {len(chosen)} page(s), {min(jobs, len(chosen))} at a time", flush=True)
    try:
        pages.render_all(
            chosen, jobs, done, reports=args.reports, data=args.data,
            registries=args.experiments, study=STUDY.name, force=args.force,
        )  # fmt: skip
    except pages.NotebookError as error:  # the input was fine; the notebook's code failed
        print(f"rsrl: error: {error}", file=sys.stderr)
        return EXIT_FAILURE
    if everything or args.index:
        files = [args.data / f"{e.name}.parquet" for e in tabled]
        families = {c.grid.name: c.family for e in tabled for c in e.configurations if c.family}
        index = pages.write_index(
            args.reports, tables, STUDY, files, families, registry, force=args.force
        )
        print(f"{'fresh (inputs unchanged)' if index.fresh else 'wrote'} {index.path}")
    return 0


def _check_pages(chosen: Sequence[Report], registry: Mapping[str, Experiment]) -> None:
    """Refuse pages of one report that would share a file: a page named twice or like the
    index, or a user's experiment named like one of the study's own pages (its page would be
    the study's)."""
    from rsrl.paper import STUDY
    from rsrl.publish.pages import INDEX

    seen: set[str] = set()
    for page in chosen:
        if page.name == INDEX:
            raise UsageError(f"page {page.name!r} would be written over the index; rename it")
        if page.name in seen:
            raise UsageError(f"page {page.name!r} is asked for twice; name it once")
        seen.add(page.name)
    for name, experiment in registry.items():
        if name in STUDY.pages and not STUDY.defines(experiment):
            raise UsageError(
                f"experiment {name!r} of {experiment.source} is named like the page {name!r} "
                f"of the study {STUDY.name}; rename the experiment"
            )


def _export(args: argparse.Namespace) -> int:
    from rsrl.paper import STUDY

    if args.experiment:
        names = args.experiment
    elif args.bundle is not None:
        names = list(STUDY.required)
    else:
        names = sorted(p.stem for p in args.data.glob("*.parquet"))
    _check_names("experiment", names)
    if args.bundle is not None and args.format is not None:
        raise UsageError("--format applies to tables; --bundle writes every format it needs")
    out = args.out if args.bundle is None else args.bundle
    _check_output("--out" if args.bundle is None else "--bundle", out)
    if not names:
        raise UsageError(f"--data = {args.data}: no parquet tables to export")
    missing = [n for n in names if not (args.data / f"{n}.parquet").exists()]
    if missing:
        raise UsageError(
            f"{args.data}: no {missing[0]}.parquet to export; run `rsrl run {' '.join(missing)}`"
        )
    registry = STUDY.registry(args.experiments)
    from rsrl.publish import bundle  # matplotlib, once the arguments are checked; it verifies

    def progress(path: Path) -> None:
        print(f"wrote {path}", flush=True)

    if args.bundle is not None:
        bundle.write_bundle(
            args.data, args.bundle, names, registry, study=STUDY, width=args.figure_width,
            command=args.command_line, progress=progress,
        )  # fmt: skip
        return 0
    fmt = args.format or "csv"
    formats = bundle.FORMATS if fmt == "all" else (fmt,)
    bundle.export(args.data, out, names, formats, registry, study=STUDY, progress=progress)
    return 0


def _info(args: argparse.Namespace) -> int:
    from rsrl.execution.store import read_metadata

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
