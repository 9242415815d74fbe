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

from rsrl.rules import BUILTIN_RULES, Rule


class RuleSpecError(ValueError):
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
    try:
        module = importlib.import_module(module_name)
    except ImportError as error:
        raise RuleSpecError(f"rules = {spec!r}: cannot import {module_name!r} ({error})") from None
    target: object = module
    for part in attribute.split("."):
        target = getattr(target, part, None)
        if target is None:
            raise RuleSpecError(f"rules = {spec!r}: {module_name} has no attribute {attribute!r}")
    if not callable(target):
        raise RuleSpecError(f"rules = {spec!r} is not callable: a rule is called as "
                            "rule(grid, state, prev, rng) -> action")  # fmt: skip
    return target


def rules_identity(spec: str) -> dict[str, str]:
    """What determines the rule's behaviour: its name, and for user code its source's hash."""
    if spec in BUILTIN_RULES:
        return {"rules": spec}
    resolve_rules(spec)
    module = sys.modules[spec.split(":", 1)[0]]
    try:
        source = Path(inspect.getfile(module)).read_bytes()
    except (OSError, TypeError):
        raise RuleSpecError(f"rules = {spec!r}: the source of its module cannot be read") from None
    return {"rules": spec, "source_sha256": hashlib.sha256(source).hexdigest()}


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
