"""rsrl as a researcher installs it: a wheel (`pip install .`, not editable) in a fresh
environment, then `rsrl run` and `rsrl report` in an empty folder.

The wheel is built with ``pip wheel --no-deps`` from a copy of what the build reads
(`pyproject.toml`, `README.md`, `LICENSE`, `rsrl/`), so that the build's own files land in a
temporary folder rather than in the checkout. It is installed with ``--no-deps`` into a fresh
venv (``--system-site-packages`` off) whose only way to the dependencies is one line in a
``.pth`` file naming the site-packages of the environment running the tests. A ``.pth`` line
adds that folder to ``sys.path`` but runs none of the ``.pth`` files inside it, so the
checkout's editable install is not loaded: the test asserts that ``rsrl`` imports from the
venv. Every command runs from a folder outside the checkout, without ``PYTHONPATH``, and with
``JUPYTER_DATA_DIR`` a folder holding only a link to nbconvert's templates (data files that
a full install puts under the venv's own prefix), so that no kernel registered for the
checkout or the user is found: the page is executed on ipykernel's kernel of the venv's
interpreter, as after a plain ``pip install``.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

from rsrl.paper.reports import PAPER_REPORTS
from rsrl.publish import pages

ROOT = Path(__file__).resolve().parents[1]
BUILT_FROM = ("pyproject.toml", "README.md", "LICENSE")
PAGE = "fig5_rsrl_vs_qlearning"


def _call(command: list[str | Path], cwd: Path, env: dict[str, str] | None = None) -> str:
    """Standard output of `command`, which must succeed (its stderr is the failure message)."""
    done = subprocess.run(
        [str(part) for part in command], cwd=cwd, env=env, capture_output=True, text=True
    )
    assert done.returncode == 0, f"{' '.join(map(str, command))}:\n{done.stdout}{done.stderr}"
    return done.stdout


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    """The wheel built from the checkout's sources."""
    source = tmp_path_factory.mktemp("source")
    for name in BUILT_FROM:
        shutil.copy2(ROOT / name, source / name)
    shutil.copytree(
        ROOT / "rsrl", source / "rsrl", ignore=shutil.ignore_patterns("__pycache__", "*.pyc")
    )
    dist = tmp_path_factory.mktemp("dist")
    _call([sys.executable, "-m", "pip", "wheel", "--no-deps", "--quiet", "-w", dist, source], dist)
    (built,) = dist.glob("rsrl-*.whl")
    return built


@pytest.fixture(scope="module")
def venv(wheel: Path, tmp_path_factory) -> tuple[Path, dict[str, str]]:
    """A fresh venv with the wheel installed, and the environment its commands run with."""
    folder = tmp_path_factory.mktemp("venv")
    _call([sys.executable, "-m", "venv", "--without-pip", folder], folder)
    python = folder / "bin" / "python"
    _call([sys.executable, "-m", "pip", "--python", python, "install", "--no-deps", "--quiet",
           wheel], folder)  # fmt: skip
    where = "import sysconfig; print(sysconfig.get_path('purelib'))"
    purelib = Path(_call([python, "-c", where], folder).strip())
    (purelib / "dependencies.pth").write_text(sysconfig.get_path("purelib") + "\n")
    jupyter = tmp_path_factory.mktemp("jupyter-data")
    (jupyter / "nbconvert").symlink_to(Path(sys.prefix) / "share" / "jupyter" / "nbconvert")
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "JUPYTER_PATH")}
    env["JUPYTER_DATA_DIR"] = str(jupyter)
    return folder, env


@pytest.mark.slow
def test_the_wheel_ships_every_notebook_the_reports_run(wheel: Path):
    package = ROOT / "rsrl"
    shipped = set(zipfile.ZipFile(wheel).namelist())
    for report in PAPER_REPORTS.values():
        inside = f"rsrl/{report.notebook.relative_to(package).as_posix()}"
        assert inside in shipped, f"{wheel.name} lacks {inside} (package data)"


PROBE = """\
import rsrl
from jupyter_client.kernelspec import KernelSpecManager
print(rsrl.__file__)
print(" ".join(sorted(KernelSpecManager().find_kernel_specs())))
"""
"""Where the venv's `rsrl` comes from, and the kernels it sees."""


@pytest.mark.slow
def test_the_venv_imports_the_wheels_rsrl_and_sees_no_project_kernel(venv, tmp_path: Path):
    folder, env = venv
    module, kernels = _call([folder / "bin" / "python", "-c", PROBE], tmp_path, env).splitlines()
    assert Path(module).is_relative_to(folder / "lib")
    assert "rsrl" not in kernels.split()  # so pages run on the venv's interpreter (kernel_for)


@pytest.mark.slow
def test_run_and_report_from_an_empty_folder(venv, tmp_path: Path):
    folder, env = venv
    rsrl = folder / "bin" / "rsrl"
    _call([rsrl, "run", "fig5", "--seeds", "2", "--episodes", "10", "--jobs", "1"], tmp_path, env)
    _call([rsrl, "report", PAGE, "--jobs", "1"], tmp_path, env)
    page = (tmp_path / "reports" / f"{PAGE}.html").read_text(encoding="utf-8")
    assert "Traceback" not in page
    assert "Fig. 5: RSRL vs Q-learning" in page
    assert "<code>fig5.parquet</code> sha256" in page and "2 seeds (root seed 0)" in page
    assert sorted(p.name for p in tmp_path.iterdir()) == ["data", "reports"]


@pytest.mark.parametrize(
    ("installed", "asked", "used"),
    [
        ({"python3", "rsrl"}, pages.KERNEL, pages.KERNEL),  # make install registered it
        ({"python3"}, pages.KERNEL, "python3"),  # pip install registers none
        ({"python3"}, "other", "other"),  # a kernel asked for by name is never replaced
    ],
)
def test_the_project_kernel_or_else_the_running_interpreters(monkeypatch, installed, asked, used):
    class Specs:
        def find_kernel_specs(self) -> dict[str, str]:
            return dict.fromkeys(installed, "/kernels")

    monkeypatch.setattr("jupyter_client.kernelspec.KernelSpecManager", Specs)  # read at the call
    assert pages.kernel_for(asked) == used
