"""Rules named in a configuration: a built-in name, or an import path ``module:attribute``.

A configuration names its rules by text (``rules = "paper"`` or ``"mypkg.rules:wall_follow"``)
so that it can be written in TOML, passed on the command line, sent to a worker process and
recorded in a results file. The identity of a rule given by import path is its qualified name
plus a hash of its module's source, so editing the rule's file invalidates the cached results
computed with it.
"""

from __future__ import annotations

import hashlib
import importlib
import inspect
import sys
from collections.abc import Callable
from pathlib import Path
from types import ModuleType

from rsrl.limits import InputError
from rsrl.model.rules import BUILTIN_RULES, Rule


class RuleSpecError(InputError):
    """A rules specification that names nothing usable; the message says what and why."""


def resolve_rules(spec: str) -> Rule:
    """The rule a specification names: a built-in one, or the attribute of an importable module."""
    if spec in BUILTIN_RULES:
        return BUILTIN_RULES[spec]
    if ":" not in spec:
        raise RuleSpecError(
            f"rules = {spec!r} is unknown; allowed: {', '.join(BUILTIN_RULES)} "
            "or an import path module:attribute"
        )
    module_name, attribute = spec.split(":", 1)
    target: object = _current_module(spec, module_name)
    for part in attribute.split("."):
        target = getattr(target, part, None)
        if target is None:
            raise RuleSpecError(f"rules = {spec!r}: {module_name} has no attribute {attribute!r}")
    if not callable(target):
        raise RuleSpecError(f"rules = {spec!r} is not callable: a rule is called as "
                            "rule(grid, state, prev, rng) -> action")  # fmt: skip
    return target


def rules_identity(spec: str) -> dict[str, str]:
    """What determines the rule's behaviour: its name, and for user code its source's hash.

    The hash is that of the module as imported (and re-imported when its file changed), so
    the cache key always describes the code that computes the results.
    """
    if spec in BUILTIN_RULES:
        return {"rules": spec}
    resolve_rules(spec)
    module = sys.modules[spec.split(":", 1)[0]]
    return {"rules": spec, "source_sha256": getattr(module, SOURCE_HASH)}


SOURCE_HASH = "__rsrl_source_sha256__"
"""The attribute under which an imported rule module keeps the hash of the source it ran."""


def _current_module(spec: str, module_name: str) -> ModuleType:
    """The module, imported, or re-imported when its file changed since it was imported."""
    try:
        module = importlib.import_module(module_name)
        digest = _source_hash(spec, module)
        if getattr(module, SOURCE_HASH, digest) != digest:
            module = importlib.reload(module)
    except ImportError as error:
        raise RuleSpecError(f"rules = {spec!r}: cannot import {module_name!r} ({error})") from None
    setattr(module, SOURCE_HASH, digest)
    return module


def _source_hash(spec: str, module: ModuleType) -> str:
    try:
        source = Path(inspect.getfile(module)).read_bytes()
    except (OSError, TypeError):
        raise RuleSpecError(f"rules = {spec!r}: the source of its module cannot be read") from None
    return hashlib.sha256(source).hexdigest()


def spec_of(rule: str | Callable[..., object]) -> str:
    """A specification for `rule`: itself if text, else the import path of a module-level rule."""
    if isinstance(rule, str):
        return rule
    for name, builtin in BUILTIN_RULES.items():
        if rule is builtin:
            return name
    module, qualname = getattr(rule, "__module__", None), getattr(rule, "__qualname__", None)
    if module is None or qualname is None or "<" in qualname or module == "__main__":
        raise RuleSpecError(
            f"rules = {rule!r}: give an import path module:attribute, or a rule defined at "
            "module level in an importable module (so that worker processes and the cache "
            "can find it)"
        )
    spec = f"{module}:{qualname}"
    if resolve_rules(spec) is not rule:
        raise RuleSpecError(f"rules = {rule!r}: {spec} names another object")
    return spec
