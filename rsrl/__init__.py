"""rsrl: rule-based shallow-trial reinforcement learning (RSRL) for grid path planning.

From Python: ``rsrl.run(map, method=..., rules=..., seeds=..., episodes=..., **parameters)``
runs and caches a configuration and returns its tidy episode table; ``rsrl.load(path)`` reads
results. Bad input to either is refused with `rsrl.InputError` (a `ValueError`; a table that
is not what rsrl wrote: its subclass `rsrl.VerifyError`), as the command line refuses it. The
core types are re-exported here and imported on first use, so ``import rsrl`` stays cheap.

The stages are folders, each importing only those before it: the model (`rsrl.model`), the
statistics (`rsrl.statistics`), execution (`rsrl.execution`) and publishing (`rsrl.publish`);
the paper's own pieces are in `rsrl.paper`, which only the faces hand in
(`tests/test_layout.py` holds them to it); `cli` parses and delegates.
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

_EXPORTS = {
    "run": "rsrl.api",
    "load": "rsrl.api",
    "InputError": "rsrl.limits",
    "VerifyError": "rsrl.execution.verify",
    "LearnerConfig": "rsrl.model.config",
    "PARAMETERS": "rsrl.model.config",
    "Grid": "rsrl.model.grid",
    "load_map": "rsrl.model.grid",
    "parse_map": "rsrl.model.grid",
    "RuleChain": "rsrl.model.rules",
    "PAPER_RULES": "rsrl.model.rules",
    "BUILTIN_RULES": "rsrl.model.rules",
    "run_reference": "rsrl.model.reference",
    "run_fast": "rsrl.model.engine",
    "run_convergence": "rsrl.statistics.summaries",
    "learning_curves": "rsrl.statistics.summaries",
    "config_summary": "rsrl.statistics.summaries",
}
__all__ = ["__version__", *_EXPORTS]


def __getattr__(name: str) -> Any:
    if name == "__version__":
        value = _installed_version()
        globals()[name] = value
        return value
    if name not in _EXPORTS:
        raise AttributeError(f"module 'rsrl' has no attribute {name!r}")
    value = getattr(import_module(_EXPORTS[name]), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(__all__)


def _installed_version() -> str:
    """The installed distribution's version, read on first use: reading the package metadata
    is a good part of ``import rsrl``'s time, and the command line starts with that import."""
    from importlib import metadata

    try:
        return metadata.version("rsrl")
    except metadata.PackageNotFoundError:  # run from a source tree that is not installed
        return "unknown"
