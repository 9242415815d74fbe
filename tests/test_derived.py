"""Derived tables: equal to the statistics computed on the episodes, computed once, recomputed
when the episodes or the analysis change, refused or redone when damaged; and the code a
computation runs, read with ast."""

from __future__ import annotations

import dataclasses
import json
import shutil
import sys
from functools import partial
from pathlib import Path

import nbformat
import pandas as pd
import pyarrow.parquet as pq
import pytest

import rsrl
from rsrl.execution import derived, sources
from rsrl.execution.store import read_table, record_path, write_table
from rsrl.execution.verify import VerifyError
from rsrl.paper.reports import BEYOND_EXPERIMENTS, PAPER_EXPERIMENTS
from rsrl.publish import pages
from rsrl.publish.study import SWEEP_NOTEBOOK
from rsrl.statistics import claims, comparisons, summaries

EXPERIMENTS = (*PAPER_EXPERIMENTS, *BEYOND_EXPERIMENTS)


@pytest.mark.parametrize("name", EXPERIMENTS)
def test_the_run_table_written_with_the_results_is_run_convergence_of_the_episodes(
    paper_data: Path, name: str
):
    table = paper_data / f"{name}.parquet"
    assert derived.derived_path(table, derived.RUNS).is_file()  # written with the table
    episodes = read_table(table)
    expected = summaries.run_convergence(episodes)
    pd.testing.assert_frame_equal(derived.runs(table), expected, check_exact=True)


@pytest.mark.parametrize("name", PAPER_EXPERIMENTS)
def test_the_sensitivity_and_the_curves_are_the_statistics_of_the_episodes(
    paper_data: Path, name: str
):
    table = paper_data / f"{name}.parquet"
    episodes = read_table(table)
    by_tolerance = derived.runs_by_tolerance(table)
    assert list(by_tolerance) == list(claims.SENSITIVITY_TOLERANCES)
    for tolerance, runs in by_tolerance.items():
        expected = summaries.run_convergence(episodes, tolerance=tolerance)
        pd.testing.assert_frame_equal(runs, expected, check_exact=True)
    pd.testing.assert_frame_equal(
        derived.curves(table), summaries.learning_curves(episodes), check_exact=True
    )


def test_curves_at_another_bootstrap_are_computed_from_the_episodes(paper_data: Path):
    table = paper_data / "fig5.parquet"
    curves = derived.curves(table, n_boot=50, seed=3)
    expected = summaries.learning_curves(read_table(table), n_boot=50, seed=3)
    pd.testing.assert_frame_equal(curves, expected, check_exact=True)


@pytest.fixture
def copied(paper_data: Path, tmp_path: Path) -> Path:
    """fig2's table and its record in a folder of its own, without derived tables."""
    for name in ("fig2.parquet", ".fig2.parquet.sha256"):
        shutil.copy(paper_data / name, tmp_path / name)
    return tmp_path / "fig2.parquet"


def test_decided_claims_are_stored_once_and_decided_again_when_what_they_depend_on_changes(
    copied: Path, monkeypatch
):
    from rsrl.paper import STUDY

    declared = STUDY.registry()["fig2"].claims
    expected = claims.claims_table(derived.runs(copied), declared, n_boot=40, seed=1)
    first = derived.decided_claims(copied, declared, n_boot=40, seed=1)
    pd.testing.assert_frame_equal(first, expected, check_exact=True)
    stored = derived.derived_path(copied, derived.CLAIMS)
    assert stored.is_file()
    decisions = []
    monkeypatch.setattr(
        derived.claims, "claims_table", lambda *a, **k: decisions.append(k) or expected
    )
    again = derived.decided_claims(copied, declared, n_boot=40, seed=1)
    pd.testing.assert_frame_equal(again, expected, check_exact=True)  # read back, dtypes too
    assert decisions == []
    derived.decided_claims(copied, declared, n_boot=41, seed=1)  # another bootstrap
    stored.write_bytes(stored.read_bytes()[:-9] + b"damaged!!")  # bytes not as recorded
    derived.decided_claims(copied, declared, n_boot=41, seed=1)
    edited = [dataclasses.replace(declared[0], all_converge=0.5)]  # another definition
    derived.decided_claims(copied, edited, n_boot=41, seed=1)
    assert [k["n_boot"] for k in decisions] == [41, 41, 41]


@pytest.mark.parametrize("kind", [derived.CLAIMS_SENSITIVITY, derived.SUMMARY])
def test_the_sensitivity_and_the_summary_are_kept_once_per_episodes_and_bootstrap(
    copied: Path, monkeypatch, kind: str
):
    """What the report's tables read, kept like the decided claims: equal to the statistic on
    the run tables, read back with its dtypes, computed again for another bootstrap or when
    its bytes are damaged."""
    from rsrl.paper import STUDY

    declared = STUDY.registry()["fig2"].claims
    if kind == derived.SUMMARY:
        module, name = summaries, "config_summary"
        expected = summaries.config_summary(derived.runs(copied), n_boot=40, seed=1)
        keep = partial(derived.config_summary, copied)
    else:
        module, name = claims, "claims_sensitivity"
        by_tolerance = derived.runs_by_tolerance(copied)
        expected = claims.claims_sensitivity(by_tolerance, declared, n_boot=40, seed=1)
        keep = partial(derived.decided_sensitivity, copied, declared)
    pd.testing.assert_frame_equal(keep(n_boot=40, seed=1), expected, check_exact=True)
    stored = derived.derived_path(copied, kind)
    assert stored.is_file()
    computed = []
    monkeypatch.setattr(module, name, lambda *a, **k: computed.append(k["n_boot"]) or expected)
    pd.testing.assert_frame_equal(keep(n_boot=40, seed=1), expected, check_exact=True)
    assert computed == []
    keep(n_boot=41, seed=1)
    stored.write_bytes(stored.read_bytes()[:-9] + b"damaged!!")
    keep(n_boot=41, seed=1)
    assert computed == [41, 41]


@pytest.mark.parametrize("kind", [derived.COST_OPTIMA, derived.IMPROVEMENTS, derived.EFFECTS])
def test_a_pages_bootstrap_analyses_are_kept_once_per_episodes_and_arguments(
    paper_data: Path, tmp_path: Path, monkeypatch, kind: str
):
    """The beyond page's analyses, kept like the summary: equal to the function on the run
    table, read back as they were, computed again for other arguments or damaged bytes."""
    from rsrl.paper import STUDY

    registry = STUDY.registry()
    family_of = {c.grid.name: c.family for e in registry.values() for c in e.configurations
                 if c.family}  # fmt: skip
    name = {derived.COST_OPTIMA: "rules", derived.IMPROVEMENTS: "families",
            derived.EFFECTS: "family_learners"}[kind]  # fmt: skip
    for file in (f"{name}.parquet", f".{name}.parquet.sha256"):
        shutil.copy(paper_data / file, tmp_path / file)
    table = tmp_path / f"{name}.parquet"
    runs = derived.runs(table)
    declared = registry[name].claims
    if kind == derived.COST_OPTIMA:
        module, function = claims, "cost_optimum_table"
        needs = [c for c in declared if isinstance(c, claims.NeedsMoreClaim)]
        expected = pd.concat(
            [
                claims.cost_optimum_table(runs, c, n_boot=40, seed=1).assign(claim=c.id)
                for c in needs
            ],
            ignore_index=True,
        )
        expected = expected[["claim", *expected.columns[:-1]]]
        keep = partial(derived.cost_optima, table, declared)
    elif kind == derived.IMPROVEMENTS:
        module, function = comparisons, "family_improvements"
        compared = [(c.parameter, *c.compare) for c in declared
                    if isinstance(c, claims.TrendClaim) and c.compare is not None]  # fmt: skip
        expected = comparisons.family_improvements(runs, compared, family_of, n_boot=40, seed=1)
        keep = partial(derived.family_improvements, table, compared, family_of)
    else:
        module, function = comparisons, "paired_effects"
        expected = comparisons.paired_effects(
            runs, "method", "rsrl", "qlearning", by="learner", group_of=family_of.get,
            n_boot=40, seed=1,
        )  # fmt: skip
        keep = partial(derived.paired_effects, table, "method", "rsrl", "qlearning",
                       by="learner", families=family_of)  # fmt: skip
    assert len(expected) > 0
    pd.testing.assert_frame_equal(keep(n_boot=40, seed=1), expected, check_exact=True)
    stored = derived.derived_path(table, kind)
    assert stored.is_file()
    computed = []
    original = getattr(module, function)
    monkeypatch.setattr(
        module, function, lambda *a, **k: computed.append(k["n_boot"]) or original(*a, **k)
    )
    pd.testing.assert_frame_equal(keep(n_boot=40, seed=1), expected, check_exact=True)
    assert computed == []
    other = keep(n_boot=41, seed=1)
    calls = len(computed)
    assert calls > 0 and set(computed) == {41}  # another bootstrap: computed again
    stored.write_bytes(stored.read_bytes()[:-9] + b"damaged!!")
    pd.testing.assert_frame_equal(keep(n_boot=41, seed=1), other, check_exact=True)
    assert len(computed) == 2 * calls  # damaged bytes: computed again, the same table
    with pytest.raises(ValueError, match="no needs-more claim"):
        others = [c for c in declared if not isinstance(c, claims.NeedsMoreClaim)]
        derived.cost_optima(table, others, n_boot=40, seed=1)


def test_missing_derived_tables_are_computed_from_the_file_in_configuration_pieces(
    copied: Path, monkeypatch
):
    monkeypatch.setattr(derived, "BATCH_ROWS", 500)  # several statistics calls, not one
    runs = derived.runs(copied)
    pd.testing.assert_frame_equal(
        runs, summaries.run_convergence(read_table(copied)), check_exact=True
    )
    assert derived.refresh(copied, [derived.RUNS]) == []  # computed once


def test_a_table_whose_configurations_are_interleaved_is_derived_whole(tmp_path: Path):
    frame = pd.DataFrame(_two_configurations()).sample(frac=1, random_state=1)
    table = write_table(frame, tmp_path / "mixed.parquet", {})
    pd.testing.assert_frame_equal(
        derived.runs(table), summaries.run_convergence(read_table(table)), check_exact=True
    )


def _two_configurations() -> dict[str, list]:
    """Episode rows of two configurations of two runs of three learning episodes."""
    rows: dict[str, list] = {c: [] for c in summaries.REQUIRED_COLUMNS}
    for config, alpha in (("x/a", 0.1), ("x/b", 0.2)):
        for seed in (0, 1):
            for episode, steps in enumerate((9, 5 + seed, 4), start=1):
                values = dict.fromkeys(summaries.CONTRACT_PARAMETERS, 0.0)
                values |= {"alpha": alpha, "epsilon": 0.1, "gamma": 0.9, "ep_rule": 0}
                values |= {"r_goal": 10.0, "r_rule_step": 1.0, "r_learn_step": -1.0}
                values |= {"experiment": "x", "config_id": config, "map": "m", "method": "rsrl"}
                values |= {"seed": seed, "episode": episode, "phase": "learn", "steps": steps}
                values |= {"return": 10.0 - steps, "reached_goal": True, "shortest_path": 4}
                for column in rows:
                    rows[column].append(values[column])
    return rows


def test_an_edited_table_or_analysis_recomputes_them_and_a_damaged_one_is_redone(
    copied: Path, monkeypatch
):
    first = derived.refresh(copied, [derived.RUNS])
    assert first == [derived.derived_path(copied, derived.RUNS)]
    assert derived.refresh(copied, [derived.RUNS]) == []
    monkeypatch.setattr(derived, "analysis_version", lambda: "another definition")
    assert derived.refresh(copied, [derived.RUNS]) == first
    assert derived.refresh(copied, [derived.RUNS]) == []
    path = first[0]
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0xFF
    path.write_bytes(bytes(data))
    assert derived.refresh(copied, [derived.RUNS]) == first
    assert derived.refresh(copied, [derived.RUNS]) == []


def test_refreshing_one_kind_also_refreshes_the_stale_ones_stored_beside_it(
    copied: Path, monkeypatch
):
    derived.refresh(copied, derived.KINDS)
    monkeypatch.setattr(derived, "analysis_version", lambda: "another definition")
    written = derived.refresh(copied, [derived.RUNS])
    assert written == [derived.derived_path(copied, kind) for kind in derived.KINDS]


def test_a_table_that_is_not_the_one_recorded_is_refused(copied: Path):
    record_path(copied).write_text(f"{'0' * 64}  {copied.name}\n")
    with pytest.raises(VerifyError, match="not the table rsrl wrote"):
        derived.runs(copied)


def test_a_new_table_under_the_same_name_gets_new_derived_tables(copied: Path, paper_data: Path):
    derived.runs(copied)
    shutil.copy(paper_data / "fig3.parquet", copied)  # with a record of its own name
    digest = (paper_data / ".fig3.parquet.sha256").read_text().split()[0]
    record_path(copied).write_text(f"{digest}  {copied.name}\n")
    runs = derived.runs(copied)
    assert set(runs["experiment"]) == {"fig3"}


def test_load_and_run_give_the_episode_rows_the_run_table_or_the_curves(copied: Path):
    pd.testing.assert_frame_equal(rsrl.load(copied), read_table(copied))
    pd.testing.assert_frame_equal(rsrl.load(copied, table="runs"), derived.runs(copied))
    pd.testing.assert_frame_equal(rsrl.load(copied, table="curves"), derived.curves(copied))
    with pytest.raises(ValueError, match="table = 'steps' is unknown; allowed: episodes, runs"):
        rsrl.load(copied, table="steps")


def test_the_analysis_version_follows_the_statistics_not_the_plots():
    files = {sources._relative(path) for path in sources.module_files(derived.ANALYSIS_MODULES)}
    assert {
        "rsrl/statistics/summaries.py", "rsrl/statistics/claims.py",
        "rsrl/statistics/endpoints.py", "rsrl/statistics/inference.py", "rsrl/model/config.py",
    } <= files  # fmt: skip
    assert not files & {"rsrl/publish/plots.py", "rsrl/model/engine.py", "rsrl/cli.py"}
    assert len(derived.analysis_version()) == 20


@pytest.fixture
def package(tmp_path: Path, monkeypatch) -> Path:
    """A package `fakepkg` on the path: `a` imports `b` inside a function and `.d` relatively;
    `c` is imported by nobody; `maps/x.txt` is data; `sub` is a subpackage nobody imports."""
    root = tmp_path / "fakepkg"
    for folder in (root, root / "sub"):
        folder.mkdir()
        (folder / "__init__.py").write_text("")
    (root / "a.py").write_text("from . import d\n\ndef f():\n    import fakepkg.b\n")
    (root / "b.py").write_text("import json\nX = 1\n")
    (root / "c.py").write_text("Y = 2\n")
    (root / "d.py").write_text("from fakepkg.sub import missing_name  # an attribute\n")
    (root / "maps").mkdir()
    (root / "maps" / "x.txt").write_text("S.G\n")
    (root / "sub" / "data.toml").write_text("")
    monkeypatch.syspath_prepend(str(tmp_path))
    sources.package_folder.cache_clear()
    yield root
    sources.package_folder.cache_clear()
    sys.modules.pop("fakepkg", None)


def test_module_files_follow_every_import_and_the_packages_data(package: Path):
    found = sources.module_files(["fakepkg.a"], ["fakepkg"])
    names = {path.relative_to(package.parent).as_posix() for path in found}
    assert names == {
        "fakepkg/__init__.py", "fakepkg/a.py", "fakepkg/b.py", "fakepkg/d.py",
        "fakepkg/sub/__init__.py", "fakepkg/sub/data.toml", "fakepkg/maps/x.txt",
    }  # fmt: skip
    assert sources.module_files(["fakepkg.a"], ["rsrl"]) == []  # not a followed package


def test_a_page_is_stale_when_code_it_imports_changes_not_its_comments_nor_other_modules(
    package: Path, tmp_path: Path
):
    notebook = tmp_path / "page.ipynb"
    cells = [nbformat.v4.new_code_cell("%matplotlib inline\nfrom fakepkg import a")]
    nbformat.write(nbformat.v4.new_notebook(cells=cells), notebook)
    before = pages.page_code(notebook, study="fakepkg.a")
    (package / "c.py").write_text("Y = 3\n")  # imported by nobody
    assert pages.page_code(notebook, study="fakepkg.a") == before
    (package / "b.py").write_text("import json\n\n# a comment\nX = 1  # one\n")
    assert pages.page_code(notebook, study="fakepkg.a") == before  # the same code
    (package / "b.py").write_text("import json\nX = 2\n")  # imported inside a function of a
    changed = pages.page_code(notebook, study="fakepkg.a")
    assert changed != before
    (package / "b.py").write_text('"""Now documented."""\nimport json\nX = 2\n')
    documented = pages.page_code(notebook, study="fakepkg.a")
    assert documented != changed  # a docstring counts
    (package / "maps" / "x.txt").write_text("S.G\n# a comment in a data file counts\n")
    assert pages.page_code(notebook, study="fakepkg.a") != documented


def test_what_a_module_says_is_kept_for_the_next_process_and_a_bad_memo_is_ignored(
    tmp_path: Path, monkeypatch
):
    monkeypatch.setenv("RSRL_CACHE", str(tmp_path / "cache"))
    files = sources.module_files(["rsrl.statistics.claims"])
    sources._reading.cache_clear()
    sources._parsed_imports.cache_clear()
    digest = sources.code_digest(files)
    memos = sorted((tmp_path / "cache" / "sources").glob("*.json"))
    assert len(memos) == len([f for f in files if f.suffix == ".py"])

    def parse(*args):
        raise AssertionError("parsed again, though its memo is kept")

    sources._reading.cache_clear()  # as in a new process
    sources._parsed_imports.cache_clear()
    with monkeypatch.context() as patched:
        patched.setattr(sources, "_parse", parse)
        assert sources.code_digest(files) == digest
        assert sources.module_files(["rsrl.statistics.claims"]) == files
    memos[0].write_text("{not json")  # a damaged memo: parsed again and rewritten
    (tmp_path / "cache" / "sources").joinpath(memos[1].name).write_text(
        '{"meaning": "1", "imports": []}'
    )
    sources._reading.cache_clear()
    assert sources.code_digest(files) == digest
    assert all(json.loads(m.read_text())["meaning"] != "1" for m in memos)
    left = memos[0].parent / ".rsrl-999999999-a.json.abc.tmp"  # by a writer killed since
    left.write_text("{")
    sources._reading(b"edited = 1\n", Path("edited.py"))  # a new text: a memo is written
    assert not left.exists()
    monkeypatch.setenv("RSRL_CACHE", str(memos[0]))  # a file: no memo can be written there
    sources._reading.cache_clear()
    assert sources.code_digest(files) == digest


def test_a_cell_that_is_not_python_is_searched_for_imports_as_text():
    found = sources.notebook_imports(["%%time\nimport rsrl.paths\nx = ("])
    assert "rsrl.paths" in found


def test_the_sweep_page_runs_the_statistics_and_plots_but_not_the_runner():
    cells = nbformat.read(SWEEP_NOTEBOOK, as_version=4).cells
    roots = sources.notebook_imports(c.source for c in cells if c.cell_type == "code")
    files = {sources._relative(p) for p in sources.module_files({*roots, "rsrl.paper"})}
    assert {"rsrl/publish/plots.py", "rsrl/statistics/claims.py", "rsrl/paper/paper.toml"} <= files
    assert not files & {"rsrl/execution/runner.py", "rsrl/execution/cache.py", "rsrl/cli.py"}


def test_derived_files_say_what_they_are_of(paper_data: Path):
    table = paper_data / "fig4.parquet"
    path = derived.derived_path(table, derived.CURVES)
    metadata = json.loads(pq.read_schema(path).metadata[b"rsrl"])
    assert metadata["derived"] == derived.CURVES and metadata["table"] == "fig4.parquet"
    assert metadata["analysis_version"] == derived.analysis_version()
    assert metadata["n_boot"] == 2000 and metadata["seed"] == derived.CURVES_SEED


def test_pages_start_longest_first_unrendered_by_their_data_then_by_their_last_time(tmp_path):
    data, reports = tmp_path / "data", tmp_path / "reports"
    data.mkdir()
    reports.mkdir()
    sizes = {"small": 10, "large": 1000, "quick": 500, "slow": 500, "middle": 500}
    for name, size in sizes.items():
        (data / f"{name}.parquet").write_bytes(b"x" * size)
    for name, seconds in (("quick", 1.5), ("slow", 12.0), ("middle", 7.25)):
        (reports / f"{name}.html").write_text(
            f'<html><head>\n<meta name="rsrl-seconds" content="{seconds}"></head></html>'
        )
    chosen = [pages.sweep_report(name, name) for name in sizes]
    order = pages.longest_first(chosen, reports, data)
    assert [r.name for r in order] == ["large", "small", "slow", "middle", "quick"]


def test_report_progress_is_shown_when_asked_and_quiet_without_a_terminal(monkeypatch, capsys):
    chosen = [pages.sweep_report(name, name) for name in ("one", "two")]
    monkeypatch.setattr(
        pages, "render", lambda report, **_: pages.Rendered(Path(report.name), False, 0.0)
    )
    monkeypatch.setattr(pages, "_fresh", lambda report, **_: None)  # both are to be rendered
    lines = []
    done = pages.render_all(chosen, 1, lambda report, _: lines.append(report.name))
    assert [r.path.name for r in done] == lines == ["one", "two"]
    assert capsys.readouterr().err == ""  # pytest's stderr is no terminal
    pages.render_all(chosen, 1, lambda *_: None, progress=True)
    assert "rsrl report" in (err := capsys.readouterr().err) and "2/2" in err and "page" in err
