"""Every notebook executes headlessly on tiny data (plain nbclient, the path `make report` takes),
none is committed with outputs, the HTML holds the figures and the tables, and a user's own
sweep on a map of their own gets a report whose panels and legends come from its data."""

from __future__ import annotations

import html
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest
from jupyter_client.kernelspec import KernelSpecManager

from rsrl.cli import main
from rsrl.execution.registry import select
from rsrl.execution.runner import Settings, run_experiments
from rsrl.paper import STUDY
from rsrl.paper.reports import PAPER_REPORTS
from rsrl.publish import browser, pages

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = sorted(p for p in (ROOT / "notebooks").glob("*.ipynb") if p.name != "explore.ipynb")
"""The notebooks as a person opens them: links into the package, where the reports run them
(the explorer is opened, not rendered: tests/test_explore.py)."""
GOLDEN = Path(__file__).parent / "golden"
"""The convergence table of a tiny run of the paper's protocol (6 seeds, 40 episodes, 200
bootstrap replicates) as the implementation before the generic pipeline wrote it (its columns
must stay the same; later columns are added after them)."""


def test_every_report_has_its_notebook_and_none_has_outputs():
    assert {p.resolve() for p in NOTEBOOKS} == {r.notebook for r in PAPER_REPORTS.values()}
    assert all(p.is_symlink() for p in NOTEBOOKS)  # one copy of each, inside the package
    for path in NOTEBOOKS:
        notebook = json.loads(path.read_text())
        code = [c for c in notebook["cells"] if c["cell_type"] == "code"]
        assert all(not c["outputs"] and c["execution_count"] is None for c in code), path.name
        tagged = [c for c in code if "parameters" in c["metadata"].get("tags", [])]
        assert len(tagged) == 1, f"{path.name} needs exactly one cell tagged parameters"
        assert notebook["metadata"]["kernelspec"]["name"] == pages.KERNEL


@pytest.fixture(scope="module")
def tiny_data(paper_data: Path) -> Path:
    """The session's tiny run of every experiment, once the kernel the pages need is there."""
    if pages.KERNEL not in KernelSpecManager().find_kernel_specs():
        pytest.fail(f"kernel {pages.KERNEL!r} is not installed: run `make install`")
    return paper_data


RENDERED = ("fig1_maps", "table1", "fig2_learning_rate", "beyond")
"""The pages rendered here: each notebook once (Figs. 3-5 are the sweep notebook again)."""


def report(data: Path, reports: Path, *arguments: str) -> int:
    return main(["report", *arguments, "--data", str(data), "--reports", str(reports)])


@pytest.fixture(scope="module")
def rendered(tiny_data: Path, tmp_path_factory) -> Path:
    reports = tmp_path_factory.mktemp("reports")
    assert report(tiny_data, reports, *RENDERED) == 0
    assert report(tiny_data, reports, "--tables", "--index") == 0
    return reports


def test_the_rendered_pages_cover_every_notebook_of_the_study():
    assert {PAPER_REPORTS[name].notebook for name in RENDERED} == {
        page.notebook for page in PAPER_REPORTS.values()
    }


@pytest.mark.slow
@pytest.mark.parametrize("name", RENDERED)
def test_each_report_renders_with_figures_and_without_code(rendered: Path, name: str):
    page = (rendered / f"{name}.html").read_text()
    assert "data:image/png;base64" in page
    assert "Traceback" not in page
    assert "from rsrl import" not in page  # code cells are hidden
    assert (rendered / f"{name}.html").stat().st_size < 2_000_000
    assert "Rendered by rsrl" in page
    assert float(pages.SECONDS.search(page).group(1)) > 0  # the next report starts it by it
    assert re.search(r"fig\d\.parquet</code> sha256 [0-9a-f]{16}…, 4 seeds", page)


@pytest.mark.slow
def test_reports_hold_their_tables_and_verdicts(rendered: Path):
    fig2 = (rendered / "fig2_learning_rate.html").read_text()
    assert "near-optimal: share of runs that reach it" in fig2  # headers in words
    assert "settling: share of runs that reach it" in fig2 and "converged_fraction" not in fig2
    assert "<strong>C2 · map_a</strong>" in fig2 and "<strong>C2 · map_b</strong>" in fig2
    assert fig2.count("<strong>C2 · map_a</strong>") == 1  # one sentence per claim and map
    assert 'id="evidence-fig2"' in fig2
    assert "Kaplan–Meier" in fig2
    table1 = (rendered / "table1.html").read_text()
    assert "R_rule-step" in table1 and "median convergence episode" in table1
    fig1 = (rendered / "fig1_maps.html").read_text()
    assert "matches the stored run episode for episode: True" in fig1
    assert "median walk" in fig1
    beyond = (rendered / "beyond.html").read_text()
    for learner in ("Q-learning", "SARSA", "Expected SARSA", "Double Q-learning"):
        assert f"{learner}: on map_a " in beyond  # a sentence per learner
    assert "on blocks40 (40 maps) " in beyond


@pytest.mark.slow
def test_figures_in_three_formats_and_the_csv_tables(rendered: Path):
    own = Path("experiments") / "fig2"  # an experiment's figures: a folder of its own
    for stem in (
        "fig1_maps",
        own / "curves",
        own / "steps",
        own / "convergence",
        "beyond_learners",
    ):
        for suffix in ("png", "svg", "pdf"):
            assert (rendered / "figures" / f"{stem}.{suffix}").stat().st_size > 0
    claims = pd.read_csv(rendered / "tables" / "claims.csv")
    paper = {"C2", "C2 (all converge)", "C3", "C3 route", "C4", "C4 maps", "C5"}
    beyond = {"B1", "B2", "B3", "R1", "R2", "F1", "F2", "F3", "F4", "F5", "F6"}
    beyond |= {f"{family}L{k}" for family in ("", "F") for k in range(1, 5)}  # per learner
    assert set(claims["claim"]) == paper | beyond
    assert set(claims["verdict"]) <= {"reproduced", "contradicted", "inconclusive"}
    assert set(claims["endpoint"]) >= {"near-optimal", "settling", "mean-return", "route-excess"}
    sensitivity = pd.read_csv(rendered / "tables" / "claims_sensitivity.csv")
    assert list(sensitivity.columns[:5]) == ["experiment", "claim", "map", "endpoint", "count"]
    named_maps = claims[~claims["experiment"].isin(["families", "family_rules", "family_learners"])]
    assert len(sensitivity) == len(named_maps)
    assert (sensitivity["tolerance 1.1"].to_numpy() == named_maps["verdict"].to_numpy()).all()
    convergence = pd.read_csv(rendered / "tables" / "convergence.csv")
    configurations = sum(len(e.configurations) for e in STUDY.registry().values())
    assert len(convergence) == configurations and {
        "ci_low",
        "ci_high",
        "parameter",
        "value",
    } <= set(convergence.columns)


@pytest.mark.slow
def test_index_links_every_report_under_the_claims_table(rendered: Path):
    index = (rendered / "index.html").read_text()
    assert index.index('<h2 id="claims">Claims</h2>') < index.index("<h2>Reports</h2>")
    for name in RENDERED:
        assert f"href='{name}.html'" in index
    assert "Rendered by rsrl" in index
    rows = pd.read_csv(rendered / "tables" / "claims.csv")
    family_of = {c.grid.name: c.family for e in STUDY.registry().values()
                 for c in e.configurations if c.family}  # fmt: skip
    rows = rows[~rows["map"].isin(list(family_of))]  # each map of a family: drawn in strips
    assert "On map families, map by map" in index
    beyond = ("c4grid", "baselines", "rules", "families", "family_rules", "learners",
              "family_learners")  # fmt: skip
    linked = {"fig2": "fig2_learning_rate", **dict.fromkeys(beyond, "beyond")}
    for row in rows.drop_duplicates(["claim", "map"]).itertuples():
        name = f"{html.escape(row.claim)} · {html.escape(row.map)}"
        if row.experiment in linked:
            target = f"{linked[row.experiment]}.html#evidence-{row.experiment}"
            assert f"<a href='{target}'>{name}</a>" in index
        else:  # its sweep page is not rendered here
            assert f"<th class='claim' scope='row'>{name}<span" in index
    for page, anchor in set(re.findall(r"href='([^'#]+)#(evidence-[^']+)'", index)):
        assert f'id="{anchor}"' in (rendered / page).read_text(), (page, anchor)


@pytest.mark.slow
@pytest.mark.skipif(
    browser.find_chromium() is None,
    reason="no Chromium installed (Debian: apt-get install chromium)",
)
def test_the_rendered_pages_read_whole_in_a_browser(rendered: Path):
    """No page overflows 1280 px, cuts content off, misses an image or logs an error."""
    chromium = browser.find_chromium()
    assert chromium is not None
    checks = browser.check_pages(sorted(rendered.glob("*.html")), rendered / "shots", chromium)
    assert len(checks) == len(RENDERED) + 1
    assert {c.page.name: c.problems for c in checks if c.problems} == {}


def test_export_writes_the_episode_tables_as_csv(tiny_data: Path, tmp_path: Path):
    assert (
        main(
            ["export", "fig5", "--format", "csv", "--data", str(tiny_data), "--out", str(tmp_path)]
        )
        == 0
    )
    exported = pd.read_csv(tmp_path / "experiments" / "fig5" / "episodes.csv", comment="#")
    pd.testing.assert_frame_equal(
        exported, pd.read_parquet(tiny_data / "fig5.parquet"), check_dtype=False
    )


def test_report_refuses_unknown_names_and_missing_data(tmp_path: Path, capfd):
    assert main(["report", "fig9", "--data", str(tmp_path)]) == 2
    assert "unknown report 'fig9'; allowed: fig1_maps" in capfd.readouterr().err
    assert main(["report", "fig2", "--data", str(tmp_path)]) == 2
    assert "no fig2.parquet; run `rsrl run fig2` first" in capfd.readouterr().err
    assert main(["report", "--data", str(tmp_path), "--reports", str(tmp_path / "r")]) == 2
    assert "no fig2.parquet; run `rsrl run fig2 fig3 fig4 fig5` first" in capfd.readouterr().err
    assert not (tmp_path / "r").exists()


def test_export_and_report_refuse_bad_names_and_unreadable_files(tiny_data, tmp_path, capfd):
    assert main(["export", str(tmp_path / "abs"), "--data", str(tiny_data)]) == 2
    assert "is not a name; allowed: ASCII letters" in capfd.readouterr().err
    junk = tmp_path / "junk"
    junk.mkdir()
    (junk / "fig2.parquet").write_text("not parquet")
    assert main(["export", "fig2", "--data", str(junk), "--out", str(tmp_path / "e")]) == 2
    assert "fig2.parquet: not the table rsrl wrote (it has no content record" in (
        capfd.readouterr().err
    )
    assert main(["report", "--index", "--reports", str(tmp_path / "r")]) == 2
    assert "no convergence.csv; run `rsrl report --tables` first" in capfd.readouterr().err
    assert main(["info", str(junk / "fig2.parquet")]) == 2
    assert "not a parquet file" in capfd.readouterr().err
    assert not (tmp_path / "e").exists() and not (tmp_path / "r").exists()


def test_the_convergence_table_is_that_of_the_implementation_before_the_generic_pipeline(
    tmp_path,
):
    data = tmp_path / "data"
    settings = Settings(seeds=6, episodes=40, root_seed=0, jobs=1, out=data)
    experiments = select(STUDY.registry(), ["fig2", "fig3", "fig4", "fig5"])
    run_experiments(experiments, settings)
    shutil.copytree(data, tmp_path / "again")  # nothing decided yet: the workers decide there
    pages.write_report_tables(data, tmp_path / "tables", experiments, n_boot=200)
    new = pd.read_csv(tmp_path / "tables" / "convergence.csv")
    old = pd.read_csv(GOLDEN / "convergence.csv")
    pd.testing.assert_frame_equal(new[old.columns], old, check_exact=False, rtol=1e-12)
    in_two = tmp_path / "in two"
    pages.write_report_tables(tmp_path / "again", in_two, experiments, n_boot=200, jobs=2)
    assert sorted((tmp_path / "again" / "derived").glob("*.claims.parquet"))  # kept there
    for name in pages.TABLE_FILES:  # the same tables, whoever decided them
        assert (in_two / name).read_bytes() == (tmp_path / "tables" / name).read_bytes()


@pytest.mark.slow
def test_fresh_pages_and_tables_are_not_recomputed(
    tiny_data: Path, rendered: Path, capfd, monkeypatch
):
    def no_process(*args, **kwargs):
        raise AssertionError("a process was started for fresh pages")

    monkeypatch.setattr(pages, "ProcessPoolExecutor", no_process)  # they are known here
    capfd.readouterr()
    assert report(tiny_data, rendered, *RENDERED, "--jobs", "2") == 0
    assert report(tiny_data, rendered, "--tables", "--index") == 0
    out = capfd.readouterr().out
    assert out.count("fresh (inputs unchanged)") == len(RENDERED) + 2  # pages, tables, index
    assert "wrote" not in out


USER_MAP = """\
S......#......
.####..#..###.
....#.....#...
.##.#.###.#.#.
.#..#...#...#.
.#.####.#####.
.#............
.######.####..
......#....#.G
"""


@pytest.fixture(scope="module")
def user_sweeps(tmp_path_factory) -> Path:
    """A folder with a map of the test's own and two sweeps of it: one and two parameters."""
    folder = tmp_path_factory.mktemp("mine")
    (folder / "maze.txt").write_text(USER_MAP)
    (folder / "sweeps.toml").write_text(
        """
[base.maze]
alpha = 0.5
ep_rule = 20

[[experiment]]
name = "discount"
title = "Discount factor on a maze"
description = "γ swept on a map of the test's own."
panels = [{ map = "maze.txt", vary = { gamma = [0.8, 0.99] } }]

[[experiment]]
name = "grid2"
title = "Two parameters"
panels = [
  { map = "maze.txt", vary = { alpha = [0.3, 0.6], ep_rule = [10, 30] } },
  { map = "map_a", vary = { alpha = [0.3, 0.6], ep_rule = [10, 30] } },
]

[[claim]]
id = "G1"
text = "a larger γ converges faster"
experiment = "discount"
parameter = "gamma"
"""
    )
    return folder


def _run_in(folder: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "rsrl", *args], cwd=folder, capture_output=True, text=True
    )


@pytest.fixture(scope="module")
def user_reports(user_sweeps: Path) -> Path:
    """The user's two sweeps run, rendered, tabled and indexed, each command once, from the
    folder that holds them (so into its own data/ and reports/)."""
    sweeps = ("--experiments", "sweeps.toml")
    commands = [
        ("run", "discount", "grid2", *sweeps, "--seeds", "3", "--episodes", "20", "--jobs", "2"),
        ("report", "discount", "grid2", *sweeps, "--jobs", "2"),
        ("report", "--tables", *sweeps),
        ("report", "--index", *sweeps),
    ]
    for command in commands:
        done = _run_in(user_sweeps, *command)
        assert done.returncode == 0, f"rsrl {' '.join(command)}:\n{done.stderr}"
    return user_sweeps / "reports"


@pytest.mark.slow
@pytest.mark.parametrize(
    ("name", "legends", "panels"),
    [
        ("discount", ["γ = 0.8", "γ = 0.99"], ["(a) maze"]),
        ("grid2", ["α = 0.3, Ep_rule = 10", "α = 0.6, Ep_rule = 30"], ["(a) map_a", "(b) maze"]),
    ],
)
def test_a_user_sweep_goes_from_toml_to_a_report_in_two_commands(
    user_reports, name, legends, panels
):
    page = (user_reports / f"{name}.html").read_text()
    assert "Traceback" not in page
    own = user_reports / "figures" / "experiments" / name  # its figures' folder
    svg = {stem: (own / f"{stem}.svg").read_text() for stem in ("curves", "convergence")}
    for text in [*legends, *panels]:
        assert text in svg["curves"], text
    for drawn in svg.values():  # one panel per map of the data, no empty one
        assert f"({'abc'[len(panels)]}) " not in drawn
    if name == "grid2":
        heatmap = (own / "heatmap.svg").read_text()
        assert "Ep_rule" in heatmap and "(b) maze" in heatmap
        assert "over alpha × ep_rule" in page
    else:
        assert "<strong>G1 · maze</strong> (a larger γ converges faster), in learning" in page
        assert "Discount factor on a maze" in page
    assert not (ROOT / "reports" / f"{name}.html").exists()  # the working directory's folder


@pytest.mark.slow
def test_user_experiments_join_the_tables_and_the_index(user_reports: Path):
    convergence = pd.read_csv(user_reports / "tables" / "convergence.csv")
    assert set(convergence["experiment"]) == {"discount", "grid2"}
    assert len(convergence) == 2 + 8
    claims = pd.read_csv(user_reports / "tables" / "claims.csv")
    assert set(claims["claim"]) == {"G1"} and len(claims) == 2 * 3  # endpoints × counts
    page = (user_reports / "index.html").read_text()
    assert "href='discount.html'>Discount factor on a maze" in page
    assert "href='grid2.html'>Two parameters" in page


def test_run_and_export_use_the_working_directorys_folders(user_sweeps, tmp_path):
    """`rsrl run` and `rsrl export` write under the working directory (`rsrl report` too: the
    user's sweeps are rendered into their folder's reports/, `user_reports`)."""
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    map_file = user_sweeps / "maze.txt"
    assert _run_in(elsewhere, "run", "--map", str(map_file), "--seeds", "2", "--episodes", "10",
                   "--name", "mine").returncode == 0  # fmt: skip
    assert (elsewhere / "data" / "mine.parquet").is_file()
    assert _run_in(elsewhere, "export", "mine").returncode == 0
    assert (elsewhere / "reports" / "export" / "experiments" / "mine" / "episodes.csv").is_file()
    assert not (ROOT / "data" / "mine.parquet").exists()


@pytest.mark.slow
@pytest.mark.parametrize(
    ("signum", "status", "group"),
    [(signal.SIGTERM, 143, False), (signal.SIGINT, 130, True)],  # SIGINT as Ctrl-C: to all
)
def test_a_page_stopped_while_its_kernel_runs_ends_with_rsrls_message(
    tiny_data: Path, tmp_path: Path, signum: int, status: int, group: bool
):
    reports = tmp_path / "reports"
    command = [sys.executable, "-m", "rsrl", "report", "fig2_learning_rate", "--force",
               "--data", str(tiny_data), "--reports", str(reports)]  # fmt: skip
    err, temporary = tmp_path / "stderr", tmp_path / "tmp"
    temporary.mkdir()
    with err.open("w") as handle:
        process = subprocess.Popen(
            command, stdout=subprocess.DEVNULL, stderr=handle, start_new_session=True,
            env={**os.environ, "TMPDIR": str(temporary)},  # where the figure jobs wait
        )  # fmt: skip
    deadline = time.monotonic() + 120
    while not (reports / "figures").exists() and time.monotonic() < deadline:
        time.sleep(0.05)  # the kernel hands over its first figure
    assert process.poll() is None, "the page ended before it could be stopped"
    if group:
        os.killpg(process.pid, signum)
    else:
        process.send_signal(signum)
    assert process.wait(timeout=120) == status
    said = err.read_text()
    assert "Traceback" not in said, said
    assert said.strip().splitlines()[-1].startswith("rsrl: ")
    assert not (reports / "fig2_learning_rate.html").exists()
    assert not [p for p in reports.rglob("*") if p.name.endswith(".tmp")]
    assert list(temporary.iterdir()) == []  # the kernel, killed, handed over nothing after
