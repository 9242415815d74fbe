"""Every notebook executes headlessly on tiny data (plain nbclient, the path `make report` takes),
none is committed with outputs, and the HTML holds the figures and the tables."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest
from jupyter_client.kernelspec import KernelSpecManager

from rsrl import paths, report
from rsrl.cli import main
from rsrl.experiments.registry import load_registry, select
from rsrl.runner import Settings, run_experiments

NOTEBOOKS = sorted(paths.NOTEBOOKS.glob("*.ipynb"))


def test_every_report_has_its_notebook_and_none_has_outputs():
    assert {p.stem for p in NOTEBOOKS} == set(report.REPORTS)
    for path in NOTEBOOKS:
        notebook = json.loads(path.read_text())
        code = [c for c in notebook["cells"] if c["cell_type"] == "code"]
        assert all(not c["outputs"] and c["execution_count"] is None for c in code), path.name
        tagged = [c for c in code if "parameters" in c["metadata"].get("tags", [])]
        assert len(tagged) == 1, f"{path.name} needs exactly one cell tagged parameters"
        assert notebook["metadata"]["kernelspec"]["name"] == report.KERNEL


@pytest.fixture(scope="module")
def tiny_data(tmp_path_factory) -> Path:
    if report.KERNEL not in KernelSpecManager().find_kernel_specs():
        pytest.fail(f"kernel {report.KERNEL!r} is not installed: run `make install`")
    data = tmp_path_factory.mktemp("data")
    settings = Settings(seeds=4, episodes=30, root_seed=0, jobs=1, out=data)
    run_experiments(select(load_registry(), ["all"]), settings)
    return data


@pytest.fixture(scope="module")
def rendered(tiny_data: Path, tmp_path_factory) -> Path:
    reports = tmp_path_factory.mktemp("reports")
    code = main(["report", "--data", str(tiny_data), "--reports", str(reports)])
    assert code == 0
    return reports


@pytest.mark.parametrize("name", sorted(report.REPORTS))
def test_each_report_renders_with_figures_and_without_code(rendered: Path, name: str):
    page = (rendered / f"{name}.html").read_text()
    assert "data:image/png;base64" in page
    assert "Traceback" not in page
    assert "from rsrl import" not in page  # code cells are hidden
    assert (rendered / f"{name}.html").stat().st_size < 2_000_000


def test_reports_hold_their_tables_and_verdicts(rendered: Path):
    fig2 = (rendered / "fig2_learning_rate.html").read_text()
    assert "converged_fraction" in fig2 and "Claim C2" in fig2
    assert "C2 on map_a: " in fig2 and "C2 on map_b: " in fig2
    table1 = (rendered / "table1.html").read_text()
    assert "R_rule-step" in table1 and "median convergence episode" in table1
    fig1 = (rendered / "fig1_maps.html").read_text()
    assert "matches the stored run episode for episode: True" in fig1
    assert "median walk" in fig1


def test_figures_in_three_formats_and_the_csv_tables(rendered: Path):
    for stem in ("fig1_maps", "fig2", "fig3", "fig4", "fig5", "fig5_steps"):
        for suffix in ("png", "svg", "pdf"):
            assert (rendered / "figures" / f"{stem}.{suffix}").stat().st_size > 0
    claims = pd.read_csv(rendered / "tables" / "claims.csv")
    assert set(claims["claim"]) == {"C2", "C3", "C4", "C5"}
    assert set(claims["verdict"]) <= {"reproduced", "not reproduced"}
    sensitivity = pd.read_csv(rendered / "tables" / "claims_sensitivity.csv")
    assert list(sensitivity.columns[:2]) == ["claim", "map"]
    assert len(sensitivity) == len(claims)
    assert (sensitivity["tolerance 1.1"].to_numpy() == claims["verdict"].to_numpy()).all()
    convergence = pd.read_csv(rendered / "tables" / "convergence.csv")
    assert len(convergence) == 28 and {"ci_low", "ci_high", "parameter", "value"} <= set(
        convergence.columns
    )


def test_index_links_every_report_under_the_claims_table(rendered: Path):
    index = (rendered / "index.html").read_text()
    assert index.index("<h2>Claims</h2>") < index.index("<h2>Reports</h2>")
    for name in report.REPORTS:
        assert f"href='{name}.html'" in index
    assert index.count("<tr class=") == len(pd.read_csv(rendered / "tables" / "claims.csv"))


def test_export_writes_the_episode_tables_as_csv(tiny_data: Path, tmp_path: Path):
    assert (
        main(["export", "--format", "csv", "--data", str(tiny_data), "--out", str(tmp_path)]) == 0
    )
    exported = pd.read_csv(tmp_path / "fig5.csv", comment="#")
    pd.testing.assert_frame_equal(
        exported, pd.read_parquet(tiny_data / "fig5.parquet"), check_dtype=False
    )


def test_report_refuses_unknown_names_and_missing_data(tmp_path: Path, capfd):
    assert main(["report", "fig9", "--data", str(tmp_path)]) == 2
    assert "unknown report 'fig9'; allowed: fig1_maps" in capfd.readouterr().err
    assert main(["report", "--data", str(tmp_path), "--reports", str(tmp_path / "r")]) == 2
    assert "no fig2.parquet; run `rsrl run fig2 fig3 fig4 fig5` first" in capfd.readouterr().err
    assert not (tmp_path / "r").exists()


def test_export_and_report_refuse_bad_names_and_unreadable_files(tiny_data, tmp_path, capfd):
    assert main(["export", str(tmp_path / "abs"), "--data", str(tiny_data)]) == 2
    assert "is not a plain file name" in capfd.readouterr().err
    junk = tmp_path / "junk"
    junk.mkdir()
    (junk / "fig2.parquet").write_text("not parquet")
    assert main(["export", "fig2", "--data", str(junk), "--out", str(tmp_path / "e")]) == 2
    assert "fig2.parquet: not readable parquet" in capfd.readouterr().err
    assert main(["report", "--index", "--reports", str(tmp_path / "r")]) == 2
    assert "no convergence.csv; run `rsrl report --tables` first" in capfd.readouterr().err
    assert main(["info", str(junk / "fig2.parquet")]) == 2
    assert "not a parquet file" in capfd.readouterr().err
    assert not (tmp_path / "e").exists() and not (tmp_path / "r").exists()
