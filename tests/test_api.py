"""The Python front door: `rsrl.run` and `rsrl.load`, user rules named by import path, and the
command line's flags derived from the parameter declarations."""

from __future__ import annotations

import argparse
import subprocess
import sys
import textwrap
from pathlib import Path

import pandas as pd
import pytest

import rsrl
from rsrl.cli import build_parser, main
from rsrl.execution import runner, units
from rsrl.model.config import PARAMETERS
from rsrl.model.rulespec import RuleSpecError, resolve_rules, rules_identity, spec_of

MAP = "S....#....\n..##.#.##.\n...#......\n.#...##.#.\n....#....G\n"
RULE = '''
from rsrl.model.rules import PAPER_RULES


def right_first(grid, state, prev, rng):
    """Right when free and new, else the paper's rules."""
    following = grid.next_state[state, 3]
    if following != state and following != prev:
        return 3
    return PAPER_RULES(grid, state, prev, rng)
'''


@pytest.fixture
def user_map(tmp_path: Path) -> Path:
    path = tmp_path / "detour.txt"
    path.write_text(MAP)
    return path


@pytest.fixture
def rule_module(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A module of the test's own, importable here and in worker processes."""
    folder = tmp_path / "userpkg"
    folder.mkdir()
    path = folder / "myrules.py"
    path.write_text(RULE)
    monkeypatch.syspath_prepend(str(folder))
    monkeypatch.setenv("PYTHONPATH", str(folder))
    monkeypatch.delitem(sys.modules, "myrules", raising=False)
    return path


def count_computed(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    """A list that grows by one per unit the runner computes in this process."""
    calls: list[int] = []
    original = runner.run_chunk

    def counting(*args, **kwargs):
        calls.append(1)
        return original(*args, **kwargs)

    for module in (units, runner):  # in a worker's unit, and the runner's own fallback
        monkeypatch.setattr(module, "run_chunk", counting)
    return calls


def test_version_and_exports():
    assert rsrl.__version__ != "unknown"
    assert {"run", "load", "LearnerConfig", "Grid", "load_map", "RuleChain"} <= set(dir(rsrl))
    assert rsrl.LearnerConfig().alpha == 0.6
    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        rsrl.nothing  # noqa: B018
    version = subprocess.run(
        [sys.executable, "-m", "rsrl", "--version"], capture_output=True, text=True
    )
    assert version.stdout.strip() == f"rsrl {rsrl.__version__}"


def test_run_equals_the_command_line_row_for_row(user_map: Path, tmp_path: Path):
    table = rsrl.run(user_map, seeds=3, episodes=20, alpha=0.3, data=tmp_path / "py")
    code = main(["run", "--map", str(user_map), "--seeds", "3", "--episodes", "20",
                 "--alpha", "0.3", "--out", str(tmp_path / "cli")])  # fmt: skip
    assert code == 0
    pd.testing.assert_frame_equal(table, pd.read_parquet(tmp_path / "cli" / "detour_rsrl.parquet"))
    assert set(table["alpha"]) == {0.3} and set(table["rules"]) == {"paper"}
    assert len(table) == 3 * (40 + 20)


def test_load_reads_a_file_or_a_folder(user_map: Path, tmp_path: Path):
    rsrl.run(user_map, seeds=2, episodes=5, data=tmp_path)
    rsrl.run(user_map, method="qlearning", seeds=2, episodes=5, data=tmp_path)
    both = rsrl.load(tmp_path)
    assert set(both["experiment"]) == {"detour_rsrl", "detour_qlearning"}
    assert len(rsrl.load(tmp_path / "detour_qlearning.parquet")) == 2 * 5
    with pytest.raises(FileNotFoundError, match="no such file"):
        rsrl.load(tmp_path / "absent.parquet")


def test_a_user_rule_by_import_path_is_cached_and_equal_across_job_counts(
    user_map, rule_module, tmp_path, monkeypatch
):
    options = {"rules": "myrules:right_first", "seeds": 30, "episodes": 10, "data": tmp_path}
    one = rsrl.run(user_map, jobs=1, **options)
    assert set(one["rules"]) == {"myrules:right_first"}
    computed = count_computed(monkeypatch)
    again = rsrl.run(user_map, jobs=1, **options)
    assert computed == []  # nothing recomputed: the second call read the cache
    pd.testing.assert_frame_equal(one, again)
    two = rsrl.run(user_map, jobs=2, force=True, **options)  # two units, two processes
    pd.testing.assert_frame_equal(one, two)
    paper = rsrl.run(user_map, seeds=30, episodes=10, data=tmp_path / "paper")
    assert not one["steps"].equals(paper["steps"])  # the rule really ran


def test_a_rule_folder_put_on_the_path_after_the_workers_started_reaches_them(
    user_map, tmp_path, monkeypatch
):
    rsrl.run(user_map, seeds=30, episodes=5, jobs=2, data=tmp_path / "first")  # starts the pool
    folder = tmp_path / "later"
    folder.mkdir()
    (folder / "laterrules.py").write_text(RULE)
    monkeypatch.syspath_prepend(str(folder))  # in this process only, as a notebook would
    table = rsrl.run(user_map, rules="laterrules:right_first", seeds=30, episodes=5, jobs=2,
                     data=tmp_path / "second")  # fmt: skip
    assert set(table["rules"]) == {"laterrules:right_first"}


def test_changing_the_rules_source_invalidates_the_cache(user_map, rule_module, tmp_path):
    options = {"rules": "myrules:right_first", "seeds": 2, "episodes": 5, "data": tmp_path}
    before = rsrl.run(user_map, **options)
    identity = rules_identity("myrules:right_first")
    rule_module.write_text(RULE.replace("return 3", "return 1  # down first instead of right"))
    assert rules_identity("myrules:right_first") != identity
    after = rsrl.run(user_map, **options)
    assert len(list((tmp_path / ".cache").iterdir())) == 2  # a second cache key
    assert not before["steps"].equals(after["steps"])


def test_a_rule_function_is_named_by_its_import_path(rule_module):
    import myrules

    assert spec_of(myrules.right_first) == "myrules:right_first"
    assert spec_of(rsrl.PAPER_RULES) == "paper"
    assert resolve_rules("myrules:right_first") is myrules.right_first

    def local(grid, state, prev, rng):
        return 0

    with pytest.raises(RuleSpecError, match="module level"):
        spec_of(local)


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ("nowhere", "rules = 'nowhere' is unknown; allowed: paper"),
        ("no_such_module_x:rule", "cannot import 'no_such_module_x'"),
        ("rsrl.model.rules:no_such_rule", "has no attribute 'no_such_rule'"),
        ("rsrl.model.rules:UP", "is not callable"),
    ],
)
def test_bad_rule_specifications_are_refused(spec: str, message: str):
    with pytest.raises(RuleSpecError, match=message):
        resolve_rules(spec)


def test_bad_rules_on_the_command_line_are_one_line_errors(user_map, tmp_path, capfd):
    out = tmp_path / "out"
    code = main(["run", "--map", str(user_map), "--rules", "no_such_module_x:r", "--seeds", "1",
                 "--episodes", "1", "--out", str(out)])  # fmt: skip
    assert code == 2
    err = capfd.readouterr().err
    assert err.startswith("rsrl: error: rules = 'no_such_module_x:r': cannot import")
    assert err.count("\n") == 1 and not out.exists()
    assert main(["run", "--map", str(user_map), "--rules", "Not A Spec", "--out", str(out)]) == 2
    assert "--rules: rules = 'Not A Spec' is unknown" in capfd.readouterr().err


def _run_parser() -> argparse.ArgumentParser:
    commands = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    return commands.choices["run"]


def test_the_learner_flags_are_generated_from_the_declarations():
    actions = {a.dest: a for a in _run_parser()._actions}
    for name, parameter in PARAMETERS.items():
        action = actions[name]
        assert action.option_strings == [parameter.flag]
        assert action.type is parameter.kind
        assert parameter.allowed() in action.help and parameter.help in action.help
        assert (tuple(action.choices) if action.choices else ()) == parameter.choices
    help_text = _run_parser().format_help()
    for parameter in PARAMETERS.values():
        assert parameter.flag in help_text


@pytest.mark.parametrize("name", [n for n, p in PARAMETERS.items() if p.low is not None])
def test_each_bounded_flag_refuses_a_value_below_its_range(name, user_map, tmp_path, capfd):
    parameter = PARAMETERS[name]
    below = parameter.low - (0 if parameter.low_open else 1)
    value = str(int(below)) if parameter.kind is int else repr(float(below))
    code = main(["run", "--map", str(user_map), f"{parameter.flag}={value}", "--seeds", "1",
                 "--episodes", "1", "--out", str(tmp_path / "o")])  # fmt: skip
    assert code == 2
    assert f"allowed: {parameter.allowed()}" in capfd.readouterr().err
    assert not (tmp_path / "o").exists()


def test_the_readme_example_runs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    readme = (Path(__file__).parents[1] / "README.md").read_text()
    block = readme.split("## From Python", 1)[1].split("```python", 1)[1].split("```", 1)[0]
    code = (
        textwrap.dedent(block).replace("seeds=20", "seeds=2").replace("episodes=200", "episodes=5")
    )
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "README.md", "exec"), {})
    assert (tmp_path / "data" / "map_b_rsrl.parquet").is_file()
