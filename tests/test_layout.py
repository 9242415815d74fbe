"""The package's layering, read from its source with `ast` (nothing is imported).

The stages are folders: the model imports no other stage; statistics import the model at most;
execution imports the model and statistics; publishing may import every stage; `rsrl.paper` is a
client that only the faces (`cli`, `api`, `__main__`, `gym`) hand in. The base modules at the
top import no stage, no stage imports a face, and the folders import each other without a
cycle. Every import statement counts, at module level or inside a function, absolute or
relative, and so does `import_module("...")` with a literal name.
"""

from __future__ import annotations

import ast
from collections.abc import Collection, Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "rsrl"
FACES = ("cli", "api", "__main__", "gym")
BASE = ("paths", "files", "limits", "processes", "provenance")
MAX_TOP_MODULES = 10
FORBIDDEN = {
    "model": ("execution", "statistics", "publish", "paper"),
    "statistics": ("execution", "publish", "paper"),
    "execution": ("publish", "paper"),
}
"""The stages each stage may not import (a face is forbidden to every stage)."""
PAPER = "paper"


@dataclass(frozen=True)
class Import:
    """One module importing another: `source` imports `target` (both dotted) at `path:line`."""

    source: str
    target: str
    path: str
    line: int


@dataclass(frozen=True)
class Violation:
    """A broken rule: its kind, and one line a reader can act on."""

    kind: str
    message: str


def module_name(package: Path, file: Path) -> str:
    """The dotted name of `file` in `package` (a package's `__init__.py` is the package)."""
    parts = [package.name, *file.relative_to(package).with_suffix("").parts]
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def source_files(package: Path) -> dict[str, Path]:
    """Every module of `package` by dotted name."""
    return {module_name(package, f): f for f in sorted(package.rglob("*.py"))}


def _is_package(file: Path) -> bool:
    return file.name == "__init__.py"


def _imported(node: ast.AST, source: str, is_package: bool, modules: Collection[str]) -> list[str]:
    """The modules that `node` imports, when it is an import (else none)."""
    if isinstance(node, ast.Import):
        return [alias.name for alias in node.names]
    if isinstance(node, ast.ImportFrom):
        base = node.module or ""
        if node.level:
            parts = source.split(".") if is_package else source.split(".")[:-1]
            parts = parts[: len(parts) - (node.level - 1)]
            base = ".".join([*parts, *([base] if base else [])])
        submodules = [f"{base}.{a.name}" for a in node.names if f"{base}.{a.name}" in modules]
        return submodules if len(submodules) == len(node.names) else [base, *submodules]
    if (
        isinstance(node, ast.Call)
        and isinstance(node.func, ast.Name | ast.Attribute)
        and (node.func.id if isinstance(node.func, ast.Name) else node.func.attr)
        in ("import_module", "__import__")
        and node.args
        and isinstance(node.args[0], ast.Constant)
        and isinstance(node.args[0].value, str)
    ):
        return [node.args[0].value]
    return []


def imports(package: Path) -> Iterator[Import]:
    """Every import of a module of `package` by a module of `package`, wherever it stands."""
    files = source_files(package)
    for source, file in files.items():
        tree = ast.parse(file.read_text(encoding="utf-8"), filename=str(file))
        where = str(file.relative_to(package.parent))
        for node in ast.walk(tree):
            for target in _imported(node, source, _is_package(file), files):
                if target == package.name or target.startswith(f"{package.name}."):
                    yield Import(source, target, where, node.lineno)


def place(module: str, stages: Collection[str]) -> tuple[str, str]:
    """Where a dotted module stands: ("root", ""), ("face", name), ("base", name), ("top", name)
    for another module at the top, or ("stage", folder) for one of the folders `stages`."""
    parts = module.split(".")
    if len(parts) == 1:
        return "root", ""
    if parts[1] in FACES:
        return "face", parts[1]
    if parts[1] in BASE:
        return "base", parts[1]
    return ("stage" if parts[1] in stages else "top"), parts[1]


def _rule(item: Import, stages: Collection[str]) -> Violation | None:
    """The first rule that `item` breaks, if any."""
    (source_kind, source) = place(item.source, stages)
    (target_kind, target) = place(item.target, stages)
    at = f"{item.path}:{item.line}: {item.source} imports {item.target}"
    if source_kind == "stage" and target_kind == "face":
        return Violation("stage imports a face", f"{at}: a stage never imports a face")
    if source_kind == "stage" and target_kind == "stage" and target in FORBIDDEN.get(source, ()):
        return Violation(
            f"{source} imports {target}",
            f"{at}: {source} may not import {', '.join(FORBIDDEN[source])} or a face",
        )
    if target_kind == "stage" and target == PAPER and source_kind != "face" and source != PAPER:
        return Violation(
            "paper imported", f"{at}: only rsrl/paper/ and the faces may import rsrl.paper"
        )
    if source_kind in ("base", "top") and target_kind in ("stage", "face"):
        return Violation("base imports a stage", f"{at}: a base module imports no stage or face")
    return None


def _cycles(edges: dict[tuple[str, str], Import]) -> list[list[str]]:
    """The groups of stage folders that import each other in a cycle (Tarjan's components).

    The edges are the imports that break no other rule: a cycle through a forbidden import is
    already reported as that import.
    """
    graph: dict[str, set[str]] = {}
    for source, target in edges:
        graph.setdefault(source, set()).add(target)
        graph.setdefault(target, set())
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    groups: list[list[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        for nxt in sorted(graph[node]):
            if nxt not in index:
                visit(nxt)
                low[node] = min(low[node], low[nxt])
            elif nxt in stack:
                low[node] = min(low[node], index[nxt])
        if low[node] == index[node]:
            group = []
            while True:
                member = stack.pop()
                group.append(member)
                if member == node:
                    break
            if len(group) > 1:
                groups.append(sorted(group))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return sorted(groups)


def check(package: Path) -> list[Violation]:
    """Every rule `package` breaks."""
    stages = sorted(d.name for d in package.iterdir() if (d / "__init__.py").is_file())
    found: list[Violation] = []
    top = sorted(f.stem for f in package.glob("*.py"))
    if len(top) > MAX_TOP_MODULES:
        found.append(
            Violation(
                "too many top modules",
                f"{package.name}/ has {len(top)} modules at the top ({', '.join(top)}); "
                f"allowed: at most {MAX_TOP_MODULES}",
            )
        )
    for name in top:
        if name not in (*FACES, *BASE, "__init__"):
            found.append(
                Violation(
                    "unplaced top module",
                    f"{package.name}/{name}.py is neither a face ({', '.join(FACES)}) nor a base "
                    f"module ({', '.join(BASE)}): move it into a stage or name it in this test",
                )
            )
    for stage in stages:
        init = package / stage / "__init__.py"
        if not ast.get_docstring(ast.parse(init.read_text(encoding="utf-8"))):
            found.append(
                Violation(
                    "stage without docstring",
                    f"{package.name}/{stage}/__init__.py has no docstring saying what the stage "
                    "owns and may import",
                )
            )
    edges: dict[tuple[str, str], Import] = {}
    for item in imports(package):
        violation = _rule(item, stages)
        if violation is not None:  # reported once, by its rule, and left out of the cycles
            found.append(violation)
            continue
        (source_kind, source) = place(item.source, stages)
        (target_kind, target) = place(item.target, stages)
        if source_kind == target_kind == "stage" and source != target:
            edges.setdefault((source, target), item)
    for group in _cycles(edges):
        links = [
            f"{i.path}:{i.line} ({s} -> {t})" for (s, t), i in edges.items() if {s, t} <= set(group)
        ]
        cycle = f"{', '.join(group)} import each other in a cycle"
        found.append(Violation("stage cycle", f"{cycle}: {'; '.join(links)}"))
    return found


def test_the_package_keeps_its_layers():
    found = check(PACKAGE)
    assert not found, "\n".join(v.message for v in found)


def test_imports_are_found_at_every_level_and_in_every_form():
    """In the real package: a module-level import (the engine of the reference loop), one inside
    a function (the command line's handlers import the registry) and ``from rsrl import paths``."""
    found = {(i.source, i.target) for i in imports(PACKAGE)}
    assert ("rsrl.model.engine", "rsrl.model.reference") in found
    assert ("rsrl.cli", "rsrl.execution.registry") in found
    assert ("rsrl.cli", "rsrl.paths") in found  # from rsrl import paths, inside _report


SHARED_TYPES = ("RunResult", "RuleError", "NumericError", "check_finite", "initial_q", "new_result")
"""What every loop shares: the run's result, its errors, its initial Q-table, the finite check."""


def test_the_engine_takes_the_shared_types_from_the_neutral_module():
    """`model/learner` defines them; what the engine takes from the reference loop is the loop."""
    model = PACKAGE / "model"
    learner = ast.parse((model / "learner.py").read_text())
    defined = {n.name for n in learner.body if isinstance(n, ast.ClassDef | ast.FunctionDef)}
    assert set(SHARED_TYPES) <= defined
    from_reference = {
        alias.name
        for node in ast.walk(ast.parse((model / "engine.py").read_text()))
        if isinstance(node, ast.ImportFrom) and node.module == "rsrl.model.reference"
        for alias in node.names
    }
    assert not from_reference & defined


FAKE = {
    "__init__.py": '"""A fake package."""\n\n\ndef study():\n'
    "    from importlib import import_module\n\n    return import_module('fake.paper.study')\n",
    "cli.py": "from fake.paper import study\nfrom fake import api\n",
    "api.py": "import fake.execution.runner\n",
    "paths.py": "from pathlib import Path\n",
    "files.py": "def write():\n    from fake.model import grid\n",
    "model/__init__.py": '"""The model."""\n',
    "model/grid.py": "import numpy as np\n",
    "model/rules.py": "def f():\n    from ..execution import runner\n",
    "model/engine.py": "from . import grid\nfrom .grid import np\n",
    "statistics/__init__.py": '"""Statistics."""\n',
    "statistics/claims.py": "from fake.model import grid\nimport fake.publish.pages\n",
    "execution/__init__.py": '"""Execution."""\n',
    "execution/runner.py": "from fake.statistics import claims\nfrom fake import cli\n",
    "execution/store.py": "from fake.publish import pages\n",
    "publish/__init__.py": '"""Publishing."""\n',
    "publish/pages.py": "from fake.execution import runner\n",
    "paper/__init__.py": '"""The paper."""\n',
    "paper/study.py": "from fake.publish import pages\n",
    "left/__init__.py": '"""One side."""\n',
    "left/a.py": "from fake.right import b\n",
    "right/__init__.py": "x = 1\n",
    "right/b.py": "from ..left import a\n",
}
"""A package in which each rule is broken once, and every allowed kind of import occurs."""


def write_fake(root: Path, files: dict[str, str]) -> Path:
    package = root / "fake"
    for name, text in files.items():
        (package / name).parent.mkdir(parents=True, exist_ok=True)
        (package / name).write_text(text)
    return package


NO_DOCSTRING = "fake/right/__init__.py has no docstring saying what the stage owns and may import"


def test_the_checker_finds_one_violation_of_each_kind(tmp_path: Path):
    package = write_fake(tmp_path, FAKE)
    found = {(v.kind, v.message.split(": ")[0]) for v in check(package)}
    assert found == {
        ("model imports execution", "fake/model/rules.py:2"),
        ("statistics imports publish", "fake/statistics/claims.py:2"),
        ("stage imports a face", "fake/execution/runner.py:2"),
        ("execution imports publish", "fake/execution/store.py:1"),
        ("paper imported", "fake/__init__.py:7"),
        ("base imports a stage", "fake/files.py:2"),
        ("stage without docstring", NO_DOCSTRING),
        ("stage cycle", "left, right import each other in a cycle"),
    }


def test_the_checker_counts_and_places_the_top_modules(tmp_path: Path):
    extra = {f"extra{i}.py": "" for i in range(MAX_TOP_MODULES - 2)}
    package = write_fake(tmp_path, {"__init__.py": "", "cli.py": "", "paths.py": "", **extra})
    kinds = [v.kind for v in check(package)]
    assert kinds.count("too many top modules") == 1
    assert kinds.count("unplaced top module") == MAX_TOP_MODULES - 2


@pytest.mark.parametrize(
    ("text", "is_package", "expected"),
    [
        ("import a.b, c", False, ["a.b", "c"]),
        ("from . import grid", False, ["fake.model.grid"]),
        ("from . import grid", True, ["fake.model.grid"]),
        ("from .. import paths", False, ["fake.paths"]),
        ("from ..execution import runner, X", False, ["fake.execution", "fake.execution.runner"]),
        ("from fake.model.grid import Grid", False, ["fake.model.grid"]),
        ("import_module('fake.paper')", False, ["fake.paper"]),
    ],
)  # fmt: skip
def test_each_form_of_import_resolves_to_the_module_it_loads(text, is_package, expected):
    modules = {"fake.model.grid", "fake.paths", "fake.execution.runner"}
    source = "fake.model" if is_package else "fake.model.rules"
    node = ast.parse(text).body[0]
    node = node.value if isinstance(node, ast.Expr) else node
    assert _imported(node, source, is_package, modules) == expected
