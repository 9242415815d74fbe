"""What a command imports: each runs in a fresh interpreter, and the modules it loaded are read.

`--version` and every `--help` load none of the numerical libraries; listing experiments,
printing a file's provenance and refusing bad input (exit 2) load neither scipy nor numba nor
matplotlib; scipy's statistics come only when claims are decided and numba only when something
runs. The modules are asserted, not the time (`benchmarks/bench_start.py` times the start).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

from rsrl.cli import build_parser

NUMERICAL = ("numpy", "pandas", "pyarrow", "scipy", "numba", "matplotlib")
HEAVY = ("scipy", "numba", "matplotlib")
WRAPPER = """
import json, sys
out, sys.argv = sys.argv[1], ["rsrl", *sys.argv[2:]]
from rsrl.__main__ import main
try:
    status = main()
except SystemExit as stop:
    status = stop.code
with open(out, "w") as f:
    json.dump({"status": status or 0, "modules": sorted(sys.modules)}, f)
"""
"""The console script's own entry point, then the interpreter's modules as JSON."""


@dataclass(frozen=True)
class Started:
    """A command's exit status, its standard error and the modules its interpreter loaded."""

    status: int
    stderr: str
    modules: frozenset[str]

    def packages(self, names: tuple[str, ...]) -> list[str]:
        """Those of the top-level packages `names` that were loaded."""
        return sorted({m.split(".")[0] for m in self.modules} & set(names))


def start(cwd: Path, *arguments: str) -> Started:
    """`rsrl ARGUMENTS` in a fresh interpreter in `cwd`."""
    out = cwd / ".modules.json"
    done = subprocess.run(
        [sys.executable, "-c", WRAPPER, str(out), *arguments],
        cwd=cwd, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    found = json.loads(out.read_text())
    out.unlink()
    return Started(found["status"], done.stderr, frozenset(found["modules"]))


def command_paths(
    parser: argparse.ArgumentParser, prefix: tuple[str, ...] = ()
) -> Iterator[tuple[str, ...]]:
    """Every command and sub-command the parser knows, as argument tuples (``("maps",
    "generate")`` included), so that a new command is covered without naming it here."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield (*prefix, name)
                yield from command_paths(sub, (*prefix, name))


HELPS = [("--version",), ("--help",), *((*c, "--help") for c in command_paths(build_parser()))]


@pytest.mark.parametrize("arguments", HELPS, ids=" ".join)
def test_version_and_help_load_no_numerical_library(tmp_path: Path, arguments: tuple[str, ...]):
    started = start(tmp_path, *arguments)
    assert started.status == 0
    assert started.packages(NUMERICAL) == []


def test_every_command_is_covered():
    commands = {c[0] for c in command_paths(build_parser())}
    assert commands == {c[0] for c in BAD_INPUT}
    assert ("maps", "generate") in set(command_paths(build_parser()))


BAD_INPUT = [
    ("run", "fig9"),
    ("run", "--map", "map_a", "--alpha", "2"),
    ("experiments", "--experiments", "missing.toml"),
    ("maps", "--map", "missing.txt"),
    ("maps", "generate", "blocks", "--count", "0", "--out", "maps"),
    ("report", "fig9"),
    ("export", "fig2"),
    ("info", "missing.parquet"),
]
"""For each command, input it refuses after its own checks (the registry read, maps loaded)."""


@pytest.mark.parametrize("arguments", BAD_INPUT, ids=" ".join)
def test_bad_input_is_refused_before_scipy_numba_or_matplotlib(
    tmp_path: Path, arguments: tuple[str, ...]
):
    started = start(tmp_path, *arguments)
    assert started.status == 2
    assert started.stderr.startswith("rsrl: error: ")
    assert started.packages(HEAVY) == []


def test_listing_experiments_loads_no_scipy_numba_or_matplotlib(tmp_path: Path):
    started = start(tmp_path, "experiments")
    assert started.status == 0
    assert started.packages(HEAVY) == []


@pytest.fixture(scope="module")
def one_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Started]:
    """The smallest run there is, and what it loaded."""
    folder = tmp_path_factory.mktemp("start")
    arguments = ("--map", "map_a", "--seeds", "1", "--episodes", "1", "--jobs", "1")
    return folder, start(folder, "run", *arguments)


def test_a_run_loads_numba_but_not_scipy_statistics_nor_matplotlib(one_run):
    _, started = one_run
    assert started.status == 0
    assert "numba" in started.modules
    assert "scipy.stats" not in started.modules  # numba itself imports scipy's core
    assert "matplotlib" not in started.modules


def test_provenance_of_a_file_loads_no_scipy_numba_or_matplotlib(one_run):
    folder, _ = one_run
    started = start(folder, "info", "data/map_a_rsrl.parquet")
    assert started.status == 0
    assert started.packages(HEAVY) == []


PIPELINE = (
    "rsrl.cli", "rsrl.api", "rsrl.execution.registry", "rsrl.execution.runner",
    "rsrl.execution.results", "rsrl.execution.verify", "rsrl.model.families",
    "rsrl.statistics.claims", "rsrl.statistics.comparisons", "rsrl.statistics.summaries",
    "rsrl.publish.pages", "rsrl.publish.tables", "rsrl.publish.latex",
)  # fmt: skip
"""Modules whose import alone loads neither scipy nor numba: they load them where they use them."""


def test_the_pipeline_imports_scipy_and_numba_only_where_it_uses_them():
    code = f"import json, sys\nfor m in {PIPELINE!r}: __import__(m)\n"
    code += "print(json.dumps(sorted(sys.modules)))"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    loaded = {m.split(".")[0] for m in json.loads(done.stdout)}
    assert sorted(loaded & set(HEAVY)) == []


def test_a_pages_figures_load_matplotlib_but_not_scipy():
    code = "import json, sys\nimport rsrl.publish.figures, rsrl.publish.reading\n"
    code += "print(json.dumps(sorted(sys.modules)))"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    loaded = {m.split(".")[0] for m in json.loads(done.stdout)}
    assert "matplotlib" in loaded
    assert sorted(loaded & {"scipy", "seaborn"}) == []


def test_a_worker_loads_the_engine_and_no_table_or_statistics_library():
    code = "import json, sys\nimport rsrl.execution.units, rsrl.model.engine\n"
    code += "print(json.dumps(sorted(sys.modules)))"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    loaded = set(json.loads(done.stdout))
    assert "numba" in loaded
    assert sorted(loaded & {"pandas", "pyarrow", "scipy.stats", "rsrl.statistics"}) == []


ENVIRONMENT = """
import os, sys
out, sys.argv = sys.argv[1], ["rsrl", "--version"]
from rsrl.__main__ import main
try:
    main()
except SystemExit:
    pass
open(out, "w").write(os.environ.get("OPENBLAS_NUM_THREADS", "unset"))
"""


@pytest.mark.parametrize(("given", "kept"), [(None, "1"), ("3", "3")])
def test_the_command_runs_numpys_blas_on_one_thread_unless_told_otherwise(tmp_path, given, kept):
    """Set before numpy loads, for the command and every process it starts (`BLAS_THREADS`)."""
    environment = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
    if given is not None:
        environment["OPENBLAS_NUM_THREADS"] = given
    out = tmp_path / "threads"
    done = subprocess.run(
        [sys.executable, "-c", ENVIRONMENT, str(out)], env=environment, capture_output=True,
        text=True, timeout=600,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert out.read_text() == kept
