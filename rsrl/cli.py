"""The `rsrl` command line: parses, validates and delegates; nothing else.

Every refusal of bad input is one line on stderr, ``rsrl: error: ...`` naming the field and what
is allowed, with exit status 2, before anything is written.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import NoReturn

from rsrl.config import METHODS, ConfigError, LearnerConfig, check_run_size, defaults_for
from rsrl.grid import MapError, load_map
from rsrl.reference import RuleError

EXIT_BAD_INPUT = 2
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
    parser = Parser(prog="rsrl", description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True, parser_class=Parser)

    run = commands.add_parser("run", help="run one configuration on a map", description=(
        "Run a configuration of RSRL or Q-learning for many seeds and write DIR/NAME.parquet."
    ))  # fmt: skip
    run.add_argument("--map", required=True, help="map_a, map_b or a map file")
    run.add_argument("--method", choices=METHODS, default="rsrl")
    for name, kind in PARAMETER_FLAGS.items():
        run.add_argument(
            f"--{name.replace('_', '-')}", dest=name, type=kind, default=None,
            help=f"default: the map's Table I value ({name})",
        )  # fmt: skip
    run.add_argument("--root-seed", type=int, default=None, help="root of the seed sequence")
    run.add_argument("--seeds", type=int, default=100, help="runs (default 100)")
    run.add_argument("--episodes", type=int, default=600, help="learning episodes (default 600)")
    run.add_argument("--jobs", type=int, default=1, help="worker processes (default 1)")
    run.add_argument("--name", default=None, help="output name (default MAP_METHOD)")
    run.add_argument("--out", type=Path, default=Path("data"), help="output folder (default data)")

    info = commands.add_parser("info", help="print the provenance of a results file")
    info.add_argument("file", type=Path)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the `rsrl` console script."""
    args = build_parser().parse_args(argv)
    try:
        if args.command == "run":
            return _run(args)
        return _info(args)
    except ConfigError as error:
        print(f"rsrl: error: --{error.field.replace('_', '-')}: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except (UsageError, MapError, RuleError) as error:
        print(f"rsrl: error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT


def _run(args: argparse.Namespace) -> int:
    from rsrl.runner import run_configuration
    from rsrl.runs import DEFAULT_ROOT_SEED, Labels

    grid = load_map(args.map)
    check_run_size(args.seeds, args.episodes)
    if args.jobs < 1:
        raise UsageError(f"--jobs = {args.jobs} is out of range; allowed: jobs >= 1")
    config = _config(grid.name, args)
    name = args.name if args.name is not None else f"{grid.name}_{config.method}"
    if not name or Path(name).name != name or name.startswith("."):
        raise UsageError(f"--name = {name!r} is not a plain file name")
    if args.out.exists() and not args.out.is_dir():
        raise UsageError(f"--out = {args.out} exists and is not a folder")
    root_seed = DEFAULT_ROOT_SEED if args.root_seed is None else args.root_seed
    if root_seed < 0:
        raise UsageError(f"--root-seed = {root_seed} is out of range; allowed: root-seed >= 0")
    path = run_configuration(
        grid, config, seeds=args.seeds, episodes=args.episodes, root_seed=root_seed,
        jobs=args.jobs, labels=Labels(experiment=name, config_id=name),
        out=args.out / f"{name}.parquet",
    )  # fmt: skip
    print(f"wrote {path}")
    return 0


def _config(map_name: str, args: argparse.Namespace) -> LearnerConfig:
    given = {
        name: getattr(args, name) for name in PARAMETER_FLAGS if getattr(args, name) is not None
    }
    return defaults_for(map_name, args.method).with_changes(**given)


def _info(args: argparse.Namespace) -> int:
    import json

    from rsrl.store import read_metadata

    if not args.file.is_file():
        raise UsageError(f"{args.file}: no such file")
    try:
        metadata = read_metadata(args.file)
    except Exception as error:
        raise UsageError(f"{args.file}: not a parquet file ({error})") from None
    print(json.dumps(metadata, indent=2, sort_keys=True))
    return 0


if __name__ == "__main__":
    sys.exit(main())
