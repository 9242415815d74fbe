"""What the Makefile runs (dry runs, nothing executed): the lock file, JupyterLab as root."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
pytestmark = pytest.mark.skipif(shutil.which("make") is None, reason="make is not installed")


def dry_run(*arguments: str) -> str:
    """The commands `make -n -B ARGUMENTS` would run, in the repository, as a make of its own:
    not as a sub-make of the `make test SUITE=full` that runs this suite, whose variables reach
    it through MAKEFLAGS and the environment."""
    outer = ("MAKEFLAGS", "MFLAGS", "MAKELEVEL", "SUITE")
    alone = {k: v for k, v in os.environ.items() if k not in outer}
    result = subprocess.run(
        ["make", "-n", "-B", *arguments], cwd=ROOT, env=alone, capture_output=True, text=True,
        check=True,
    )  # fmt: skip
    return result.stdout


def test_install_uses_the_lock_file_with_uv_and_with_pip_where_uv_fails():
    commands = " ".join(dry_run("install").replace("\\\n", " ").split())
    locked = "-c requirements/lock.txt -e '.[dev,dask,gym]'"
    uv = f"uv pip install --python .venv/bin/python --quiet --compile-bytecode {locked}; }} ||"
    assert uv in commands  # uv writes no .pyc files unless asked; pip does by default
    assert f"|| .venv/bin/python -m pip install --quiet {locked}" in commands


def test_lab_allows_root_only_as_root_and_passes_lab_args():
    commands = dry_run("lab", "LAB_ARGS=--no-browser")
    launch = next(line for line in commands.splitlines() if "jupyter lab" in line)
    assert launch.endswith("--no-browser")
    assert ("--allow-root" in launch) == (os.geteuid() == 0)


def test_paper_writes_the_bundle_into_reports_paper():
    commands = dry_run("paper", "FIGURE_WIDTH=page")
    assert "rsrl export --bundle reports/paper --figure-width page" in commands


def test_the_makefile_names_no_experiment():
    """The study declares its experiments; the Makefile only asks rsrl to run and render them."""
    from rsrl.paper import STUDY

    words = set((ROOT / "Makefile").read_text().replace("/", " ").split())
    assert not words & set(STUDY.registry()), "the Makefile restates the study's experiments"


def test_the_quick_suite_leaves_out_the_slow_tests_and_ci_runs_every_case():
    def pytest_line(*arguments: str) -> str:
        return next(line for line in dry_run(*arguments).splitlines() if "/pytest " in line)

    assert pytest_line("test").endswith('-m "not slow"')
    assert " -m " not in pytest_line("test", "SUITE=full")
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    assert ci[-1] == "make test SUITE=full"
