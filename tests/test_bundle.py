"""Exports and the paper bundle on tiny data: every format, sources named, provenance that holds."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path

import matplotlib.pyplot as plt
import pandas as pd
import pytest
from test_latex import TEX_ENGINES, rows_of
from test_style import media_box, pdf_fonts

from rsrl import provenance
from rsrl.cli import main
from rsrl.execution.registry import select
from rsrl.execution.runner import Settings, run_experiments
from rsrl.execution.store import read_metadata, read_table, write_table
from rsrl.files import file_digest
from rsrl.paper import STUDY
from rsrl.publish import bundle, style
from rsrl.publish.study import Study

EXPERIMENTS = ["fig2", "fig5"]
SEEDS, EPISODES, N_BOOT = 3, 20, 50


@pytest.fixture(scope="module")
def tiny_data(tmp_path_factory) -> Path:
    data = tmp_path_factory.mktemp("data")
    settings = Settings(seeds=SEEDS, episodes=EPISODES, root_seed=0, jobs=1, out=data)
    run_experiments(select(STUDY.registry(), EXPERIMENTS), settings)
    return data


@pytest.fixture(scope="module")
def paper(tiny_data: Path, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("paper")
    bundle.write_bundle(
        tiny_data,
        out,
        EXPERIMENTS,
        STUDY.registry(),
        study=STUDY,
        n_boot=N_BOOT,
        command=["rsrl", "test"],
    )
    plt.close("all")
    return out


def source_of(data: Path, name: str) -> str:
    return f"{name}.parquet (sha256 {file_digest(data / f'{name}.parquet')})"


def test_export_writes_every_format_each_naming_its_data(tiny_data: Path, tmp_path: Path):
    written = bundle.export(
        tiny_data,
        tmp_path,
        EXPERIMENTS,
        bundle.FORMATS,
        STUDY.registry(),
        study=STUDY,
        n_boot=N_BOOT,
    )
    assert len(written) == len(set(written)) and all(p.exists() for p in written)
    names = {p.name for p in tmp_path.iterdir() if not p.name.startswith(".")}
    for name in EXPERIMENTS:
        own = {p.name for p in (tmp_path / "experiments" / name).iterdir()}
        assert {"episodes.csv", "episodes.parquet", "runs.csv", "runs.parquet"} <= own
        assert {f"convergence.{ext}" for ext in ("csv", "parquet", "tex")} <= own
        assert "episodes.tex" not in own and "runs.tex" not in own  # too long
    assert {"claims.tex", "claims_sensitivity.tex", "table1.tex", "table1_outcomes.tex"} <= names
    assert "experiments" in names and not any(n.startswith("fig") for n in names)

    source = source_of(tiny_data, "fig5")
    original = read_table(tiny_data / "fig5.parquet")
    episodes_csv = tmp_path / "experiments" / "fig5" / "episodes.csv"
    assert episodes_csv.read_text().splitlines()[0] == f"# source: {source}"
    pd.testing.assert_frame_equal(
        pd.read_csv(episodes_csv, comment="#"), original, check_dtype=False
    )
    own = tmp_path / "experiments" / "fig5"
    pd.testing.assert_frame_equal(read_table(own / "episodes.parquet"), original)
    assert read_metadata(own / "episodes.parquet")["source"] == source

    runs = pd.read_csv(own / "runs.csv", comment="#")
    assert len(runs) == SEEDS * 4  # two maps, two methods
    assert {"converged", "convergence_episode", "steps_to_convergence"} <= set(runs.columns)
    assert {"settled", "settling_episode", "steps_to_settling"} <= set(runs.columns)

    tex = (own / "convergence.tex").read_text()
    assert tex.splitlines()[0] == f"% source: {source}"
    heading, body = rows_of(tex)
    assert len(body) == 4
    assert heading[:2] == ["map", "method"]
    assert all(len(row) == len(heading) for row in body)
    _, parameters = rows_of((tmp_path / "table1.tex").read_text())
    assert [row[0] for row in parameters][:2] == [r"$\alpha$", r"$\varepsilon$"]
    assert len(parameters) == 7


def test_bundle_provenance_matches_the_data_and_every_file(tiny_data: Path, paper: Path):
    record = json.loads((paper / "PROVENANCE.json").read_text())
    assert [d["file"] for d in record["data"]] == [f"{n}.parquet" for n in EXPERIMENTS]
    for entry in record["data"]:
        assert entry["sha256"] == file_digest(tiny_data / entry["file"])
        assert (entry["root_seed"], entry["seeds"], entry["episodes"]) == (0, SEEDS, EPISODES)
    assert record["git_commit"] + ("+dirty" if record["git_dirty"] else "") == (
        provenance.git_commit()
    )
    assert record["package_version"] == provenance.package_version()
    assert record["command"] == ["rsrl", "test"]
    assert set(record["dependencies"]) >= {"numpy", "numba", "pandas", "matplotlib"}
    listed = {entry["path"]: entry for entry in record["files"]}
    on_disk = {
        p.relative_to(paper).as_posix()
        for p in paper.rglob("*")
        if p.is_file() and not p.name.startswith("PROVENANCE")
    }
    assert set(listed) == on_disk
    for path, entry in listed.items():
        assert entry["sha256"] == file_digest(paper / path)
    assert listed["experiments/fig5/curves.pdf"]["source"] == ["fig5.parquet"]
    assert listed["tables/claims.tex"]["source"] == ["fig2.parquet", "fig5.parquet"]
    text = (paper / "PROVENANCE.md").read_text()
    assert all(entry["sha256"] in text for entry in record["data"])


def test_bundle_figures_are_column_wide_truetype_and_name_their_data(tiny_data, paper):
    assert {p.stem for p in (paper / "figures").iterdir()} == {"fig1_maps"}
    for name in EXPERIMENTS:
        own = {p.name for p in (paper / "experiments" / name).iterdir()}
        figures = {
            f"{k}.{e}" for k in ("curves", "convergence", "steps") for e in ("pdf", "svg", "png")
        }
        assert own == figures | {"convergence.csv", "convergence.tex"}
    for pdf in paper.rglob("*.pdf"):
        data = pdf.read_bytes()
        assert "Type3" not in pdf_fonts(data), pdf.name
        assert media_box(data)[2] == pytest.approx(252.0, abs=0.01), pdf.name
    source = source_of(tiny_data, "fig2")
    escaped = re.sub(r"([()])", r"\\\1", source).encode()
    own = paper / "experiments" / "fig2"
    assert escaped in (own / "convergence.pdf").read_bytes()
    assert f"<dc:source>{source}</dc:source>" in (own / "curves.svg").read_text()


def test_bundle_tables_and_claims(tiny_data: Path, paper: Path):
    tables = {p.name for p in (paper / "tables").iterdir()}
    expected = {"claims", "claims_sensitivity", "table1", "table1_outcomes"}
    assert tables == {f"{n}.{e}" for n in expected for e in ("csv", "tex")} | {"preview.tex"}
    claims = pd.read_csv(paper / "tables" / "claims.csv", comment="#")
    assert {claim.split()[0] for claim in claims["claim"]} == {"C2", "C5"}
    assert set(claims["verdict"]) <= {"reproduced", "not reproduced", "contradicted",
                                      "inconclusive"}  # fmt: skip
    text = (paper / "claims.md").read_text()
    assert all(f"**{r.claim} on {r.map}: {r.verdict}.**" in text for r in claims.itertuples())
    heading, body = rows_of((paper / "tables" / "claims.tex").read_text())
    assert heading[:5] == ["claim", "map", "endpoint", "counted in", "verdict"]
    assert len(body) == len(claims)
    preview = (paper / "tables" / "preview.tex").read_text()
    floats = re.findall(r"\\begin\{table\*?\}", preview)  # table* when wider than a column
    assert len(floats) == len(expected) + len(EXPERIMENTS)


@pytest.mark.skipif(
    not any(shutil.which(e) for e in TEX_ENGINES),
    reason="no TeX engine (pdflatex, lualatex, tectonic)",
)
def test_bundle_tables_compile(paper: Path, tmp_path: Path):
    engine = next(e for e in TEX_ENGINES if shutil.which(e))
    shutil.copy(paper / "tables" / "preview.tex", tmp_path)
    command = [engine, "preview.tex"] if engine == "tectonic" else [
        engine, "-interaction=nonstopmode", "-halt-on-error", "preview.tex"
    ]  # fmt: skip
    result = subprocess.run(command, cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stdout[-2000:]


def test_cli_export_latex_only_and_refusals(tiny_data: Path, tmp_path: Path, capsys):
    out = tmp_path / "tex"
    args = ["export", "fig5", "--format", "latex", "--data", str(tiny_data), "--out", str(out)]
    assert main(args) == 0
    expected = ["claims.tex", "claims_sensitivity.tex", "experiments/fig5/convergence.tex",
                "table1.tex", "table1_outcomes.tex"]  # fmt: skip
    assert sorted(p.relative_to(out).as_posix() for p in out.rglob("*.tex")) == expected
    printed = capsys.readouterr().out.splitlines()
    assert sorted(printed) == [f"wrote {out / name}" for name in expected]

    blocker = tmp_path / "file"
    blocker.write_text("")
    assert main(["export", "--bundle", str(blocker / "paper"), "--data", str(tiny_data)]) == 2
    assert f"--bundle = {blocker / 'paper'}: {blocker} is not a folder" in capsys.readouterr().err
    bundle_and_format = ["export", "--bundle", str(tmp_path / "b"), "--format", "csv"]
    assert main([*bundle_and_format, "--data", str(tiny_data)]) == 2
    assert "--format applies to tables" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_:
        main(["export", "--bundle", str(tmp_path / "b"), "--figure-width", "poster"])
    assert exit_.value.code == 2
    assert not (tmp_path / "b").exists()


def test_a_new_bundle_removes_what_the_old_one_wrote_and_only_that(tiny_data, paper, tmp_path):
    out = tmp_path / "paper"
    shutil.copytree(paper, out)
    (out / "notes.txt").write_text("the researcher's own")
    (out / "figures" / "mine.pdf").write_bytes(b"%PDF mine")
    bundle.write_bundle(tiny_data, out, ["fig5"], STUDY.registry(), study=STUDY, n_boot=N_BOOT)
    plt.close("all")
    assert not (out / "experiments" / "fig2" / "curves.pdf").exists()
    assert not (out / "experiments" / "fig2" / "convergence.tex").exists()
    assert (out / "experiments" / "fig5" / "curves.pdf").is_file()
    assert (out / "notes.txt").read_text() == "the researcher's own"
    assert (out / "figures" / "mine.pdf").read_bytes() == b"%PDF mine"
    listed = {e["path"] for e in json.loads((out / "PROVENANCE.json").read_text())["files"]}
    assert "figures/mine.pdf" not in listed and "experiments/fig5/curves.pdf" in listed
    assert all((out / name).is_file() for name in listed)


def test_an_experiment_on_many_maps_gets_tables_but_no_per_map_figures(tiny_data, tmp_path):
    episodes = read_table(tiny_data / "fig5.parquet")
    metadata = read_metadata(tiny_data / "fig5.parquet")
    first = episodes[episodes["map"] == "map_a"]
    names = [f"m{k}" for k in range(style.MAX_PANELS["column"] + 1)]
    many = pd.concat(
        [first.assign(map=n, config_id=first["config_id"].str.replace("map_a", n)) for n in names]
    ).assign(experiment="many")
    maps = {n: metadata["maps"]["map_a"] for n in names}
    write_table(many, tmp_path / "data" / "many.parquet", {**metadata, "experiment": "many",
                                                           "maps": maps})  # fmt: skip
    out = tmp_path / "paper"
    bundle.write_bundle(
        tmp_path / "data", out, ["many"], STUDY.registry(), study=STUDY, n_boot=N_BOOT
    )
    assert not (out / "figures").exists() and not list(out.rglob("*.pdf"))
    _, body = rows_of((out / "experiments" / "many" / "convergence.tex").read_text())
    assert len(body) == len(names) * 2  # each map with RSRL and Q-learning


def test_a_study_without_tables_or_maps_figure_gets_the_generic_bundle_only(tiny_data, tmp_path):
    """What is the paper's (Table I, the maps figure, the claims heading) comes from its study."""
    plain = Study("plain", "Plain", "", STUDY.registries, {}, claims_heading="Plain claims")
    out = tmp_path / "plain"
    bundle.write_bundle(tiny_data, out, ["fig5"], plain.registry(), study=plain, n_boot=N_BOOT)
    plt.close("all")
    tables = {p.name for p in (out / "tables").iterdir()}
    assert "claims.tex" in tables and not {"table1.tex", "table1_outcomes.csv"} & tables
    assert not (out / "figures").exists()
    assert (out / "claims.md").read_text().startswith("# Plain claims\n")
