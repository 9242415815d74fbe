"""Every way out of the package is as guarded as the way in: each fault caused on purpose.

A damaged, swapped or foreign table on every read path (export, the bundle, a report of a
`--map` run, `rsrl.load`, a sweep page); a colliding name on every writer; a swapped or missing
map of a family; hostile strings in HTML, LaTeX and CSV; the Python API's bad values, refused
with the command line's messages; one name rule everywhere.
"""

from __future__ import annotations

import html
import json
import re
import shutil
import subprocess
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pytest
from conftest import write_sweep
from faults import flip_bit
from nbconvert.filters.markdown_mistune import markdown2html_mistune
from test_latex import TEX_ENGINES

import rsrl
from rsrl.cli import main
from rsrl.execution import results
from rsrl.execution.registry import RegistryError, read_registry
from rsrl.execution.store import read_metadata, record_path
from rsrl.execution.verify import VerifyError, verify_table
from rsrl.files import file_digest
from rsrl.limits import InputError
from rsrl.model.families import (
    MANIFEST,
    MapFamily,
    MapGenerationError,
    generate_maps,
    load_family,
    map_digest,
    write_family,
)
from rsrl.paper import STUDY
from rsrl.publish import bundle, figures, latex, pages, reading, tables

SEEDS, EPISODES, N_BOOT = 3, 20, 20
HOSTILE = 'x<script>alert("β")</script>\n\n& 50% $ # ≠ é_{}'
"""A title that is markup in HTML, Markdown and LaTeX, spans a paragraph break and is not
ASCII."""


def cli(*args: str) -> int:
    try:
        return main(list(args))
    except SystemExit as stop:
        return int(stop.code)


def one_line(capfd: pytest.CaptureFixture[str], expected: str) -> str:
    err = capfd.readouterr().err
    assert err.startswith("rsrl: error: ") and err.count("\n") == 1, err
    assert expected in err, err
    return err


def snapshot(folder: Path) -> dict[str, bytes]:
    """Every file under `folder` (hidden ones too) and its bytes."""
    return {
        p.relative_to(folder).as_posix(): p.read_bytes() for p in folder.rglob("*") if p.is_file()
    }


@pytest.fixture(scope="module")
def made(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """fig5 at a tiny protocol, and a `--map` run named `mine`, in one results folder."""
    data = tmp_path_factory.mktemp("made")
    assert main(["run", "fig5", "--seeds", str(SEEDS), "--episodes", str(EPISODES), "--jobs",
                 "1", "--out", str(data)]) == 0  # fmt: skip
    rsrl.run("map_a", seeds=SEEDS, episodes=EPISODES, data=data, name="mine")
    return data


@pytest.fixture
def data(made: Path, tmp_path: Path) -> Path:
    """A copy of `made` (records and cache included) that a test may damage."""
    copy = tmp_path / "data"
    shutil.copytree(made, copy)
    return copy


# --- 1. What is read is verified, on every path ----------------------------------------------


def damage(data: Path, name: str) -> None:
    flip_bit(data / f"{name}.parquet", 8 * 3000)


def copy_in(data: Path, source: str, name: str, *, record: bool) -> None:
    """`source`'s table copied to `name`'s place, with a record made for it when `record`."""
    shutil.copy(data / f"{source}.parquet", data / f"{name}.parquet")
    record_path(data / f"{name}.parquet").unlink(missing_ok=True)
    if record:
        line = f"{file_digest(data / f'{name}.parquet')}  {name}.parquet\n"
        record_path(data / f"{name}.parquet").write_text(line)


@pytest.mark.parametrize(
    ("fault", "message"),
    [
        (lambda d: damage(d, "fig5"), "fig5.parquet: not the table rsrl wrote (its bytes differ"),
        (lambda d: record_path(d / "fig5.parquet").unlink(), "it has no content record"),
        (
            lambda d: shutil.copy(record_path(d / "mine.parquet"), record_path(d / "fig5.parquet")),
            "its record .fig5.parquet.sha256 is that of 'mine.parquet'",
        ),
        (
            lambda d: copy_in(d, "mine", "fig5", record=True),
            "fig5.parquet holds experiment 'mine' of '--map', not 'fig5' of paper.toml",
        ),
    ],
    ids=["bytes", "no record", "another file's record", "another experiment"],
)
def test_export_and_the_bundle_refuse_a_table_that_is_not_what_it_claims(
    data, tmp_path, capfd, fault, message
):
    fault(data)
    for args in (["export", "fig5", "--out", str(tmp_path / "e")],
                 ["export", "--bundle", str(tmp_path / "b"), "fig5"]):  # fmt: skip
        assert cli(*args, "--data", str(data)) == 2
        err = one_line(capfd, message)
        assert "rsrl run" in err and "--force" in err
    assert not (tmp_path / "e").exists() and not (tmp_path / "b").exists()


def test_a_table_copied_under_a_second_name_is_refused_even_with_a_fitting_record(data, tmp_path):
    copy_in(data, "fig5", "fig9", record=True)
    with pytest.raises(VerifyError, match=r"fig9\.parquet holds experiment 'fig5'.*not 'fig9'"):
        bundle.export(data, tmp_path / "e", ["fig9"], ("csv",), STUDY.registry(), n_boot=N_BOOT)
    with pytest.raises(VerifyError, match="not 'fig9'"):
        rsrl.load(data / "fig9.parquet")
    assert not (tmp_path / "e").exists()


def test_a_table_of_another_definition_is_refused_against_the_registry(tmp_path, capfd):
    sweep = write_sweep(tmp_path, SMALL.format(alpha=0.5))
    data = tmp_path / "data"
    assert cli("run", "small", "--experiments", str(sweep), "--seeds", "2", "--episodes", "3",
               "--out", str(data)) == 0  # fmt: skip
    sweep.write_text(SMALL.format(alpha=0.25))  # the definition changed since the run
    capfd.readouterr()
    assert cli("export", "small", "--experiments", str(sweep), "--data", str(data), "--out",
               str(tmp_path / "e")) == 2  # fmt: skip
    one_line(capfd, "holds other configurations ('small/room/alpha=0.25' differs)")
    assert cli("report", "small", "--experiments", str(sweep), "--data", str(data), "--reports",
               str(tmp_path / "r")) == 2  # fmt: skip
    one_line(capfd, "rerun `rsrl run small --force`")
    assert not (tmp_path / "e").exists() and not (tmp_path / "r").exists()


SMALL = """
[[experiment]]
name = "small"
title = "Small"
panels = [{{ map = "room.txt", vary = {{ alpha = [{alpha}] }} }}]
"""


def test_a_map_file_saved_with_other_line_ends_is_still_its_definition(tmp_path):
    sweep = write_sweep(tmp_path, SMALL.format(alpha=0.5))
    data = tmp_path / "data"
    assert cli("run", "small", "--experiments", str(sweep), "--seeds", "2", "--episodes", "3",
               "--out", str(data)) == 0  # fmt: skip
    room = tmp_path / "room.txt"
    room.write_bytes(room.read_bytes().replace(b"\n", b"\r\n"))
    assert verify_table(data / "small.parquet", "small", STUDY.registry([sweep])).name == "small"


def test_report_of_a_map_run_verifies_its_table(data, tmp_path, capfd):
    damage(data, "mine")
    assert cli("report", "mine", "--data", str(data), "--reports", str(tmp_path / "r")) == 2
    one_line(capfd, "mine.parquet: not the table rsrl wrote")
    assert not (tmp_path / "r").exists()


def test_load_verifies_unless_told_not_to(data):
    pd.testing.assert_frame_equal(
        rsrl.load(data / "mine.parquet"), pd.read_parquet(data / "mine.parquet")
    )
    record = record_path(data / "mine.parquet")
    record.write_text(f"{'0' * 64}  mine.parquet\n")  # readable bytes, not as recorded
    with pytest.raises(
        rsrl.VerifyError, match=r"mine\.parquet: not the table rsrl wrote"
    ) as caught:
        rsrl.load(data)  # a folder: every table in it
    assert isinstance(caught.value, rsrl.InputError) and isinstance(caught.value, ValueError)
    assert len(rsrl.load(data / "mine.parquet", verify=False)) == SEEDS * (40 + EPISODES)


def test_a_sweep_page_reads_only_a_verified_table(data):
    registry = STUDY.registry()
    assert results.load_sweep("fig5", data, registry).name == "fig5"
    damage(data, "fig5")
    with pytest.raises(VerifyError, match=r"fig5\.parquet: not the table rsrl wrote"):
        results.load_sweep("fig5", data, registry)


def test_provenance_records_the_verified_hash(made, tmp_path):
    out = tmp_path / "b"
    bundle.write_bundle(made, out, ["fig5"], STUDY.registry(), study=STUDY, n_boot=N_BOOT)
    plt.close("all")
    record = json.loads((out / "PROVENANCE.json").read_text())
    recorded = (made / ".fig5.parquet.sha256").read_text().split()[0]
    assert record["data"][0]["sha256"] == recorded == verify_table(made / "fig5.parquet").sha256


# --- 2. Nothing the package did not write is replaced; no two outputs share a name ------------


def test_experiments_named_like_each_others_outputs_export_side_by_side(made, tmp_path):
    data = tmp_path / "data"
    for name in ("a", "a_runs", "a_convergence"):
        rsrl.run("map_a", seeds=2, episodes=3, data=data, name=name)
    out = tmp_path / "e"
    assert main(["export", "a", "a_runs", "a_convergence", "--format", "all", "--data",
                 str(data), "--out", str(out)]) == 0  # fmt: skip
    for name in ("a", "a_runs", "a_convergence"):
        episodes = pd.read_csv(out / "experiments" / name / "episodes.csv", comment="#")
        assert set(episodes["experiment"]) == {name}
        assert read_metadata(out / "experiments" / name / "episodes.parquet")["source"].startswith(
            f"{name}.parquet"
        )


def test_an_output_folder_that_holds_tables_or_the_package_is_refused(data, tmp_path, capfd):
    before = snapshot(data)
    assert cli("export", "fig5", "--data", str(data), "--out", str(data)) == 2
    one_line(capfd, f"--out = {data}: it holds result tables")
    assert cli("export", "--bundle", str(data), "--data", str(data)) == 2
    one_line(capfd, "it holds result tables")
    assert cli("report", "mine", "--data", str(data), "--reports", str(data)) == 2
    one_line(capfd, "--reports")
    package = Path(rsrl.__file__).parent / "paper" / "maps" / "out"
    assert cli("export", "fig5", "--data", str(data), "--out", str(package)) == 2
    one_line(capfd, "whose files rsrl reads")
    assert cli("maps", "generate", "blocks", "--count", "1", "--out", str(package)) == 2
    one_line(capfd, "whose files rsrl reads")
    assert snapshot(data) == before and not package.exists()


@pytest.mark.slow
def test_an_experiment_named_like_a_bundle_figure_keeps_its_own(made, tmp_path):
    data = tmp_path / "data"
    shutil.copytree(made, data)
    rsrl.run("map_b", seeds=2, episodes=3, data=data, name="fig1_maps")
    out = tmp_path / "b"
    bundle.write_bundle(data, out, ["fig5", "fig1_maps"], STUDY.registry(), study=STUDY,
                        n_boot=N_BOOT)  # fmt: skip
    plt.close("all")
    files = {
        e["path"]: e["source"] for e in json.loads((out / "PROVENANCE.json").read_text())["files"]
    }
    assert files["figures/fig1_maps.pdf"] == ["fig5.parquet", "fig1_maps.parquet"]  # the maps
    assert files["experiments/fig1_maps/curves.pdf"] == ["fig1_maps.parquet"]


def test_two_outputs_on_one_path_are_refused_before_anything_is_written(tmp_path):
    with pytest.raises(InputError, match="two outputs would both be written to"):
        bundle.check_distinct([tmp_path / "a.csv", tmp_path / "b.csv", tmp_path / "a.csv"])
    with pytest.raises(InputError, match="would be both a file and the folder of"):
        bundle.check_distinct([tmp_path / "x", tmp_path / "x" / "convergence.tex"])
    bundle.check_distinct([tmp_path / "x.csv", tmp_path / "x" / "convergence.tex"])


def test_a_study_table_may_not_take_a_generic_name(made, tmp_path):
    def tables_named_claims(files, frames, **_):
        return {"claims": bundle.Table(frames["fig5"].head(), "mine", tuple(files))}

    study = STUDY.__class__("own", "Own", "", STUDY.registries, {}, tables=tables_named_claims)
    with pytest.raises(InputError, match="its table 'claims' takes a name of rsrl's"):
        bundle.export(made, tmp_path / "e", ["fig5"], ("csv",), STUDY.registry(), study=study,
                      n_boot=N_BOOT)  # fmt: skip
    assert not (tmp_path / "e").exists()


def test_files_rsrl_did_not_write_are_not_replaced(made, tmp_path, capfd):
    out = tmp_path / "e"
    out.mkdir()
    (out / "claims.csv").write_text("my,own\n1,2\n")
    assert cli("export", "fig5", "--data", str(made), "--out", str(out)) == 2
    one_line(capfd, "claims.csv is not a file rsrl wrote there")
    assert snapshot(out) == {"claims.csv": b"my,own\n1,2\n"}
    (out / "claims.csv").unlink()
    assert cli("export", "fig5", "--data", str(made), "--out", str(out)) == 0
    assert cli("export", "fig5", "--data", str(made), "--out", str(out)) == 0  # its own: replaced
    paper = tmp_path / "paper"
    (paper / "tables").mkdir(parents=True)
    (paper / "tables" / "claims.tex").write_text("% my own table\n")
    assert cli("export", "--bundle", str(paper), "fig5", "--data", str(made)) == 2
    one_line(capfd, "claims.tex is not a file rsrl wrote there")
    assert snapshot(paper) == {"tables/claims.tex": b"% my own table\n"}


def test_report_pages_that_would_share_a_file_are_refused(made, tmp_path, capfd):
    sweep = write_sweep(tmp_path, SMALL.format(alpha=0.5).replace('"small"', '"index"', 1))
    assert cli("run", "index", "--experiments", str(sweep), "--seeds", "2", "--episodes", "3",
               "--out", str(tmp_path / "d")) == 0  # fmt: skip
    capfd.readouterr()
    assert cli("report", "index", "--experiments", str(sweep), "--data", str(tmp_path / "d"),
               "--reports", str(tmp_path / "r")) == 2  # fmt: skip
    one_line(capfd, "page 'index' would be written over the index")
    sweep.write_text(SMALL.format(alpha=0.5).replace('"small"', '"table1"', 1))
    assert cli("report", "--tables", "--experiments", str(sweep), "--data", str(made)) == 2
    one_line(capfd, "experiment 'table1' of")
    assert not (tmp_path / "r").exists()


def test_a_page_or_a_map_drawing_asked_for_twice_is_refused(made, tmp_path, capfd):
    reports = tmp_path / "r"
    assert cli("report", "mine", "mine", "--data", str(made), "--reports", str(reports)) == 2
    one_line(capfd, "page 'mine' is asked for twice")
    for folder in ("a", "b"):
        (tmp_path / folder).mkdir()
        (tmp_path / folder / "room.txt").write_text("S.\n.G\n")
    assert cli("maps", "--map", str(tmp_path / "a" / "room.txt"), "--map",
               str(tmp_path / "b" / "room.txt"), "--out", str(reports)) == 2  # fmt: skip
    one_line(capfd, "two maps are named 'room'")
    assert not reports.exists()


# --- 3. The inputs of a family are content-addressed -------------------------------------------


@pytest.fixture(scope="module")
def family() -> tuple[MapFamily, list]:
    spec = MapFamily(family="blocks", count=3, seed=4, walks=50, size=(12, 12), start=(1, 10),
                     goal=(10, 1))  # fmt: skip
    return spec, generate_maps(spec)


def test_a_family_records_each_maps_hash_and_reopens(tmp_path, family):
    spec, maps = family
    write_family(spec, maps, tmp_path)
    entries = json.loads((tmp_path / MANIFEST).read_text())["maps"]
    assert [e["sha256"] for e in entries] == [map_digest(m.grid.text) for m in maps]
    assert [e["sha256"] for e in entries] == [
        file_digest(tmp_path / e["file"])
        for e in entries  # the bytes of a file written here
    ]
    assert load_family(tmp_path)[0] == spec


def rewrite_manifest(folder: Path, change) -> None:
    manifest = json.loads((folder / MANIFEST).read_text())
    change(manifest)
    (folder / MANIFEST).write_text(json.dumps(manifest))


def swap(folder: Path, a: str, b: str) -> None:
    first, second = (folder / a).read_bytes(), (folder / b).read_bytes()
    (folder / a).write_bytes(second)
    (folder / b).write_bytes(first)


@pytest.mark.parametrize(
    ("fault", "message"),
    [
        (lambda f: swap(f, "blocks-s4-000.txt", "blocks-s4-001.txt"),
         r"blocks-s4-000.txt: its text is not that of map blocks-s4-000"),
        (lambda f: rewrite_manifest(f, lambda m: m["maps"].pop()),
         "lists 2 maps where the family declares count = 3"),
        (lambda f: rewrite_manifest(f, lambda m: m["maps"].reverse()), "entry 0 is"),
        (lambda f: rewrite_manifest(f, lambda m: m["maps"][1].pop("sha256")),
         "entry 1 records no sha256"),
        (lambda f: rewrite_manifest(f, lambda m: m["maps"][2].update(shortest_path=3)),
         r"has L\* \d+, the manifest 3"),
        (lambda f: (f / "blocks-s4-002.txt").unlink(), "blocks-s4-002.txt: no such map file"),
    ],
    ids=["swapped files", "entry deleted", "entries reordered", "no hash", "L* edited",
         "file gone"],
)  # fmt: skip
def test_a_changed_family_is_refused_by_name(tmp_path, family, fault, message):
    spec, maps = family
    write_family(spec, maps, tmp_path)
    fault(tmp_path)
    with pytest.raises(MapGenerationError, match=message):
        load_family(tmp_path)
    registry = f"""
[[map_family]]
family = "blocks"
count = 3
seed = 4
walks = 50
size = [12, 12]
start = [1, 10]
goal = [10, 1]
folder = "{tmp_path}"

[[experiment]]
name = "f"
panels = [{{ family = "blocks-s4" }}]
"""
    with pytest.raises(RegistryError, match=message):
        read_registry(registry, "f.toml", None)


def test_windows_line_ends_in_a_family_are_the_same_maps(tmp_path, family):
    spec, maps = family
    write_family(spec, maps, tmp_path)
    for m in maps:
        path = tmp_path / f"{m.grid.name}.txt"
        path.write_bytes(path.read_bytes().replace(b"\n", b"\r\n"))
    _, grids = load_family(tmp_path)
    assert [g.obstacles.tolist() for g in grids] == [m.grid.obstacles.tolist() for m in maps]


@pytest.mark.parametrize(
    ("vary", "message"),
    [
        ("alpha = [1, 1.0]", "has configuration 'x/map_a/alpha=1.0' twice"),
        ("epsilon = [0.01, 0.010]", "has configuration 'x/map_a/epsilon=0.01' twice"),
    ],
)
def test_ids_come_from_the_values_as_configured(vary, message):
    text = f"[[experiment]]\nname = 'x'\npanels = [{{ map = 'map_a', vary = {{ {vary} }} }}]\n"
    with pytest.raises(RegistryError, match=message):
        read_registry(text, "x.toml", None)
    (experiment,) = read_registry(
        "[[experiment]]\nname = 'x'\npanels = [{ map = 'map_a', vary = { alpha = [1] } }]\n",
        "x.toml", None,
    ).values()  # fmt: skip
    assert experiment.configurations[0].config_id == "x/map_a/alpha=1.0"


def test_one_learner_under_two_ids_is_refused():
    text = """[[experiment]]
name = "x"
panels = [{ map = "map_a", vary = { alpha = [0.6] } },
          { map = "map_a", vary = { epsilon = [0.01] } }]
"""
    with pytest.raises(
        RegistryError, match=r"'x/map_a/alpha=0\.6' and 'x/map_a/epsilon=0\.01' are one"
    ):
        read_registry(text, "x.toml", None)


# --- 4. Text is escaped for where it lands ------------------------------------------------------


def test_a_hostile_title_reaches_the_page_as_text(made):
    sweep = results.load_sweep("mine", made, {})
    hostile = results.Sweep("mine", sweep.path, sweep.runs, sweep.metadata, HOSTILE,
                            "A *description* <img src=x onerror=alert(1)>", ())  # fmt: skip
    page = markdown2html_mistune(pages.sweep_heading(hostile))
    assert "<script" not in page and "<img" not in page
    assert "&lt;script&gt;" in page and "<em>description</em>" in page
    heading = html.unescape(page.split("</h1>")[0])
    assert (
        page.count("<h1") == 1 and "$ # ≠ é_{}" in heading
    )  # one heading: the line break is a space
    caption = markdown2html_mistune(figures.curve_caption(
        pages.markdown_rows(_summary(sweep)),
        pages.markdown_text(HOSTILE),
    ))  # fmt: skip
    assert "<script" not in caption
    view = reading.table_view(pd.DataFrame({"map": ["<b>m</b>"], "runs": [3]}))._repr_html_()
    assert "<b>m</b>" not in view and "&lt;b&gt;m&lt;/b&gt;" in view


def _summary(sweep: results.Sweep) -> pd.DataFrame:
    from rsrl.statistics import summaries

    return summaries.config_summary(sweep.runs, n_boot=N_BOOT).assign(map="<script>m</script>")


def test_latex_escapes_every_user_string():
    assert latex.escape("a\n\nb\tc  d") == "a b c d"  # never a paragraph break
    assert latex.escape("β ≠ é ñ ü ß ☃ \x07") == (
        r"$\beta$ $\neq$ \'{e} \~{n} \"{u} \ss{} \texttt{U+2603} \texttt{U+0007}"
    )
    tex = latex.latex_table(pd.DataFrame({"map": ["alpha"], "runs": [1]}), "t", title=HOSTILE)
    caption = next(line for line in tex.splitlines() if line.startswith(r"\caption"))
    assert caption == (
        r"\caption{x\textless{}script\textgreater{}alert(\texttt{\char34}$\beta$\texttt{\char34})"
        r"\textless{}/script\textgreater{} \& 50\% \$ \# $\neq$ \'{e}\_\{\}}"
    )
    _, body = _rows(tex)
    assert body == [["alpha", "1"]]  # a map called alpha is a map, not the parameter α
    named = latex.latex_table(pd.DataFrame({"parameter": ["alpha, ep_rule"], "x": [1.0]}), "p")
    assert r"$\alpha$, $Ep_{\textrm{rule}}$" in named


def _rows(tex: str) -> tuple[list[str], list[list[str]]]:
    from test_latex import rows_of

    return rows_of(tex)


def test_parameters_print_as_configured_and_every_ci_as_one_interval():
    frame = pd.DataFrame(
        {"map": ["m"], "ep_rule": [20.0], "alpha": [0.125], "median_settling_episode": [7.0],
         "settling_ci_low": [5.0], "settling_ci_high": [np.inf]}
    )  # fmt: skip
    heading, body = _rows(latex.latex_table(frame, "t"))
    assert heading[:3] == ["map", r"$Ep_{\textrm{rule}}$", r"$\alpha$"]
    assert heading[-1] == latex.CI_HEADING and len(heading) == 5
    assert body == [["m", "20", "0.125", "7", r"[5, $\infty$]"]]


def test_csv_keeps_hostile_text_as_written(tmp_path):
    frame = pd.DataFrame({"map": [HOSTILE, "a,b", '"q"', "#"], "runs": [1, 2, 3, 4]})
    path = tables.write_csv(frame, tmp_path / "c.csv", source="x.parquet\n(sha)")
    assert path.read_text().splitlines()[0] == "# source: x.parquet (sha)"
    pd.testing.assert_frame_equal(pd.read_csv(path, comment="#"), frame)


@pytest.mark.slow
@pytest.mark.skipif(
    not any(shutil.which(e) for e in TEX_ENGINES[:2]),
    reason="no pdflatex or lualatex: the overfull-box check needs one (Debian: "
    "texlive-latex-recommended)",
)
def test_a_bundle_of_hostile_names_compiles_without_an_overfull_box(made, tmp_path):
    data = tmp_path / "data"
    shutil.copytree(made, data)
    room = tmp_path / "a_b-c.d#e&f.txt"
    room.write_text("S......\n.##.#..\n.#...#.\n...#..G\n")
    name = "x" * 20 + "_y-z.w" * 6
    rsrl.run(room, seeds=2, episodes=3, data=data, name=name)
    sweep = write_sweep(tmp_path, SMALL.format(alpha="0.5, 0.25").replace(
        'title = "Small"', f"title = {json.dumps(HOSTILE)}"
    ))  # fmt: skip
    assert main(["run", "small", "--experiments", str(sweep), "--seeds", "2", "--episodes", "3",
                 "--out", str(data)]) == 0  # fmt: skip
    registry = STUDY.registry([sweep])
    out = tmp_path / "b"
    bundle.write_bundle(data, out, ["fig5", name, "small"], registry, study=STUDY, n_boot=N_BOOT)
    plt.close("all")
    preview = (out / "tables" / "preview.tex").read_text()
    assert "<script>" not in preview and r"\textless{}script\textgreater{}" in preview
    engine = next(e for e in TEX_ENGINES[:2] if shutil.which(e))
    result = subprocess.run(
        [engine, "-interaction=nonstopmode", "-halt-on-error", "preview.tex"],
        cwd=out / "tables", capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    log = (out / "tables" / "preview.log").read_text(errors="replace")
    assert result.returncode == 0, result.stdout[-2000:]
    assert "Overfull \\hbox" not in log, re.findall(r"Overfull \\hbox.*", log)


# --- 5. The Python API refuses as the command line does -----------------------------------------


@pytest.mark.parametrize(
    ("keywords", "flags", "message"),
    [
        ({"root_seed": -1}, ["--root-seed", "-1"],
         "root_seed = -1 is out of range; allowed: root_seed >= 0"),
        ({"root_seed": 1.5}, None, "root_seed = 1.5 is not a whole number"),
        ({"jobs": "2"}, None, "jobs = '2' is not a whole number"),
        ({"jobs": 0}, ["--jobs", "0"], "jobs = 0 is out of range; allowed: jobs >= 1"),
        ({"backend": "nope"}, ["--backend", "nope"],
         "backend = 'nope' is unknown; allowed: loky, dask"),
        ({"scheduler": "tcp://h:1"}, ["--scheduler", "tcp://h:1"],
         "scheduler = 'tcp://h:1' with backend 'loky'; allowed: a scheduler with backend"),
        ({"seeds": 0}, ["--seeds", "0"], "seeds = 0 is out of range; allowed: 1 <= seeds"),
        ({"alpha": 1.5}, ["--alpha", "1.5"], "alpha = 1.5 is out of range; allowed: 0 < alpha"),
        ({"name": "../x"}, ["--name", "../x"], "name = '../x' is not a name; allowed: ASCII"),
        ({"name": "résumé"}, ["--name", "résumé"], "name = 'résumé' is not a name; allowed: ASCII"),
        ({"alfa": 0.5}, None, "unknown parameter 'alfa'; allowed: "),
    ],
)  # fmt: skip
def test_the_api_refuses_bad_values_with_the_command_lines_message(
    keywords, flags, message, tmp_path, capfd
):
    data = tmp_path / "d"
    with pytest.raises(rsrl.InputError) as caught:
        rsrl.run("map_a", seeds=keywords.pop("seeds", 2), episodes=3, data=data, **keywords)
    assert str(caught.value).startswith(message) and "\n" not in str(caught.value)
    assert "alfa" not in keywords or "alpha, epsilon, gamma" in str(caught.value)
    if flags is not None:
        args = ["run", "--map", "map_a", "--episodes", "3", "--out", str(data)]
        assert cli(*args, *(["--seeds", "2"] if "--seeds" not in flags else []), *flags) == 2
        err = one_line(capfd, message)
        assert err == f"rsrl: error: {flags[0]}: {caught.value}\n"
    assert not data.exists()


def test_numpy_scalars_are_numbers(tmp_path):
    table = rsrl.run(
        "map_a", seeds=np.int64(2), episodes=np.int32(3), root_seed=np.uint8(1),
        jobs=np.int64(1), alpha=np.float32(0.5), ep_rule=np.int64(2), data=tmp_path,
    )  # fmt: skip
    assert len(table) == 2 * (2 + 3) and set(table["alpha"]) == {float(np.float32(0.5))}
    assert set(table["ep_rule"]) == {2}


# --- 6. Names are names everywhere ---------------------------------------------------------------


@pytest.mark.parametrize("name", ["../x", "/abs", ".hidden", "résumé", "all", "a" * 65, ""])
def test_every_command_refuses_a_name_that_is_not_one(made, tmp_path, capfd, name):
    commands = (
        ["report", name, "--data", str(made), "--reports", str(tmp_path / "r")],
        ["export", name, "--data", str(made), "--out", str(tmp_path / "e")],
        ["run", "--map", "map_a", "--name", name, "--out", str(tmp_path / "d")],
        *([["run", name, "--out", str(tmp_path / "d")]] if name != "all" else []),
    )
    for args in commands:
        assert cli(*args) == 2
        one_line(capfd, "is not a name; allowed: ASCII letters, digits")
    with pytest.raises(rsrl.InputError, match="is not a name; allowed: ASCII letters"):
        rsrl.run("map_a", name=name, data=tmp_path / "d")
    assert not any((tmp_path / f).exists() for f in ("r", "e", "d"))
