"""The package code a computation runs: the modules it imports, transitively, read with ast.

A page is computed by its notebook's imports, a derived table by the statistics it calls; each
is fresh as long as the source of those modules is unchanged, whatever else in the package was
edited. `module_files` follows the imports of the named modules without importing anything: every
``import`` and ``from ... import`` anywhere in a module (inside functions too), relative imports,
and the parent packages an import runs (``a.b.c`` runs ``a`` and ``a.b``). A module imported by
a name computed at run time (``importlib.import_module``, as a study or a user's rules are) is
not seen: the caller names it as a root. Only the packages named as `packages` are followed;
other libraries count by their versions (`rsrl.provenance.dependency_versions`). A package's
data files (`DATA_SUFFIXES`: registries, maps, manifests) count as its code: a change of
``paper.toml`` changes what ``rsrl.paper`` computes.

What a module's text says (its tree's SHA-256, its imports) is kept between processes in a memo
per text (`memo_folder`), so that a command parses only the modules edited since the last.
"""

from __future__ import annotations

import ast
import contextlib
import hashlib
import importlib.util
import json
import os
import re
import sys
from collections.abc import Iterable
from dataclasses import dataclass
from functools import cache
from pathlib import Path

from rsrl.files import atomic_write, remove_stale_temporaries

DATA_SUFFIXES = (".toml", ".txt", ".json")
"""Files of a package folder (outside its subpackages) that its modules read as data."""


@cache
def package_folder(top: str) -> Path | None:
    """The folder of top-level package `top`, or None when it is not an installed package."""
    try:
        spec = importlib.util.find_spec(top)
    except (ImportError, ValueError):
        return None
    if spec is None or not spec.submodule_search_locations:
        return None
    return Path(next(iter(spec.submodule_search_locations))).resolve()


def module_file(name: str) -> Path | None:
    """The source file of module `name` of a package found by `package_folder`, or None."""
    top, *rest = name.split(".")
    folder = package_folder(top)
    if folder is None:
        return None
    base = folder.joinpath(*rest)
    for candidate in (base.with_suffix(".py") if rest else None, base / "__init__.py"):
        if candidate is not None and candidate.is_file():
            return candidate
    return None


def _imports(path: Path, name: str) -> frozenset[str]:
    """The module names `path` (module `name`) imports, anywhere in it."""
    return _parsed_imports(path.read_bytes(), path, name)


@cache
def _parsed_imports(source: bytes, path: Path, name: str) -> frozenset[str]:
    """`_imports` of `path` whose text is `source`."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()
    for level, module, names in _reading(source, path).imports:
        if level < 0:  # ``import a.b, c``
            found.update(names)
            continue
        base = module
        if level:
            parts = package.split(".")
            anchor = ".".join(parts[: len(parts) - level + 1])
            base = f"{anchor}.{module}" if module else anchor
        found.add(base)
        found.update(f"{base}.{alias}" for alias in names if alias != "*")
    return frozenset(found)


@dataclass(frozen=True)
class _Reading:
    """What a module's text says, as far as digests and imports go."""

    meaning: str
    """SHA-256 of its syntax tree (of its bytes when it does not parse)."""
    imports: tuple[tuple[int, str, tuple[str, ...]], ...]
    """Each import statement: (level, module, names); level -1 for ``import a, b.c``."""


MEMO_FORMAT = 1
"""Version of the memo files' layout."""


@cache
def _reading(source: bytes, path: Path) -> _Reading:
    """`_Reading` of module `path`, whose text is `source`: from the memo of that text when one
    is kept (`memo_folder`), else parsed, and kept there for the next process.

    Parsing and dumping the syntax trees of the package took about half a second of every
    command that decides whether something is fresh; a memo is read in microseconds. It is
    keyed by the SHA-256 of the text and the Python version (whose trees it holds), so an
    edited module is parsed again however soon; a memo that cannot be read or written is
    ignored."""
    key = hashlib.sha256(source).hexdigest()
    version = f"{sys.implementation.cache_tag}-{MEMO_FORMAT}"
    try:
        memo = memo_folder() / f"{key}.{version}.json"
    except RuntimeError:  # no home folder to keep memos in
        return _parse(source, path)
    with contextlib.suppress(OSError, ValueError, TypeError, KeyError):
        kept = json.loads(memo.read_text(encoding="utf-8"))
        if not re.fullmatch(r"[0-9a-f]{64}", kept["meaning"]):
            raise ValueError(f"{memo}: not a digest")
        return _Reading(
            str(kept["meaning"]),
            tuple((int(lv), str(m), tuple(map(str, ns))) for lv, m, ns in kept["imports"]),
        )
    reading = _parse(source, path)
    text = json.dumps({"meaning": reading.meaning, "imports": reading.imports})
    with contextlib.suppress(OSError):
        remove_stale_temporaries(memo.parent)  # a killed writer's
    with contextlib.suppress(OSError):
        atomic_write(memo, lambda temporary: temporary.write_text(text, encoding="utf-8"))
    return reading


def _parse(source: bytes, path: Path) -> _Reading:
    """`_Reading` of module `path` from its text `source`, parsed."""
    try:
        tree = ast.parse(source, filename=str(path))
    except (SyntaxError, ValueError):
        return _Reading(hashlib.sha256(source).hexdigest(), _imports_as_text(source))
    imports = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            imports.append((-1, "", tuple(alias.name for alias in node.names)))
        elif isinstance(node, ast.ImportFrom):
            names = tuple(alias.name for alias in node.names)
            imports.append((node.level, node.module or "", names))
    return _Reading(hashlib.sha256(ast.dump(tree).encode()).hexdigest(), tuple(imports))


def _imports_as_text(source: bytes) -> tuple[tuple[int, str, tuple[str, ...]], ...]:
    """The absolute imports of a module that does not parse, found as text."""
    names = _names_as_text(source.decode("utf-8", errors="replace"))
    return tuple((-1, "", (name,)) for name in names)


def _names_as_text(text: str) -> list[str]:
    """The names after ``import`` and ``from`` in `text`, for code that does not parse."""
    return re.findall(r"(?:from|import)\s+([A-Za-z_][\w.]*)", text)


def memo_folder() -> Path:
    """Where `_reading` keeps its memos: ``rsrl/sources`` under ``$XDG_CACHE_HOME`` (default
    ``~/.cache``), or under ``$RSRL_CACHE`` when that is set."""
    if os.environ.get("RSRL_CACHE"):
        return Path(os.environ["RSRL_CACHE"]) / "sources"
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "rsrl" / "sources"


def notebook_imports(sources: Iterable[str]) -> set[str]:
    """The modules the code cells `sources` import (IPython's ``%``/``!`` lines left out).

    A cell that is not Python even so (a cell magic) is searched for ``import NAME`` and
    ``from NAME`` as text.
    """
    found: set[str] = set()
    for source in sources:
        text = "\n".join(
            line for line in source.splitlines() if not line.lstrip().startswith(("%", "!"))
        )
        try:
            tree = ast.parse(text)
        except SyntaxError:
            found.update(_names_as_text(source))
            continue
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                found.update(alias.name for alias in node.names)
            elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
                found.add(node.module)
                found.update(f"{node.module}.{alias.name}" for alias in node.names)
    return found


def module_files(roots: Iterable[str], packages: Iterable[str] = ("rsrl",)) -> list[Path]:
    """Source files of the modules `roots` and of every module of `packages` they import,
    transitively, with those packages' data files; sorted, each once.

    Roots outside `packages` (a library) count nothing; a name under a followed package that
    is no module (an attribute imported from it) is left out.
    """
    followed = set(packages)
    seen: dict[str, Path] = {}
    pending = [name for name in roots if name.split(".")[0] in followed]
    while pending:
        name = pending.pop()
        if name in seen:
            continue
        parts = name.split(".")
        pending += [".".join(parts[:end]) for end in range(1, len(parts))]
        path = module_file(name)
        if path is None:
            continue
        seen[name] = path
        pending += [n for n in _imports(path, name) if n.split(".")[0] in followed]
    files = set(seen.values())
    for path in list(files):
        if path.name == "__init__.py":
            files.update(_data_files(path.parent))
    return sorted(files)


def _data_files(folder: Path) -> list[Path]:
    """`DATA_SUFFIXES` files under `folder`, not descending into subpackages."""
    found = []
    for entry in sorted(folder.iterdir()):
        if entry.is_dir() and not (entry / "__init__.py").exists() and entry.name != "__pycache__":
            found += _data_files(entry)
        elif entry.is_file() and entry.suffix in DATA_SUFFIXES:
            found.append(entry)
    return found


def code_digest(files: Iterable[Path]) -> str:
    """SHA-256 of `files`: each one's path (relative to its top-level package's parent) and
    what it says: a Python module's syntax tree, any other file's bytes.

    The relative path keeps the digest the same in another checkout of the same code. The
    syntax tree leaves out comments, blank lines and how lines are wrapped, so an edit of those
    recomputes nothing; an edit of code or of a docstring changes the digest (a module that
    does not parse counts by its bytes).
    """
    digest = hashlib.sha256()
    for path in sorted(files):
        digest.update(_relative(path).encode() + b"\0")
        digest.update(_meaning(path))
    return digest.hexdigest()


def _meaning(path: Path) -> bytes:
    """What `path` says, for `code_digest`: a Python module's syntax tree (its SHA-256), any
    other file's bytes."""
    source = path.read_bytes()
    return _reading(source, path).meaning.encode() if path.suffix == ".py" else source


def _relative(path: Path) -> str:
    """`path` from the folder that holds its outermost package."""
    packages = [parent for parent in path.parents if (parent / "__init__.py").exists()]
    return path.relative_to(packages[-1].parent).as_posix() if packages else path.name
