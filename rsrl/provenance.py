"""Where a result came from: package version, git commit and dependency versions.

Each is read once per process (a run writes dozens of files, each recording them): the code a
process runs is the code it loaded, whatever is committed or installed after it started.
"""

from __future__ import annotations

import subprocess
from collections.abc import Iterable
from functools import cache
from importlib import metadata
from pathlib import Path

DEPENDENCIES = ("numpy", "numba", "pandas", "pyarrow", "joblib")


@cache
def package_version() -> str:
    """The installed version of rsrl."""
    try:
        return metadata.version("rsrl")
    except metadata.PackageNotFoundError:
        return "unknown"


@cache
def git_commit() -> str:
    """The commit of the working tree rsrl runs from, or ``unknown``.

    ``+dirty`` is appended when a tracked file is modified or an untracked, not ignored, file
    exists: either could change what the code does.
    """
    root = Path(__file__).resolve().parent
    try:
        commit = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, check=True
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=normal"],
            cwd=root, capture_output=True, text=True, check=True,
        ).stdout.strip()  # fmt: skip
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return f"{commit}+dirty" if dirty else commit


def dependency_versions(names: Iterable[str] = DEPENDENCIES) -> dict[str, str]:
    """Versions of `names` (by default the packages that determine results)."""
    return {name: _version(name) for name in names}


@cache
def _version(name: str) -> str:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return "missing"


def provenance() -> dict[str, object]:
    """All of the above, for a file's metadata."""
    return {
        "package_version": package_version(),
        "git_commit": git_commit(),
        "dependencies": dependency_versions(),
    }
