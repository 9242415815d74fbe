"""Notebook execution: no plain-TCP kernel warning, and a failing cell reported in one line."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import nbformat
import pytest
from jupyter_client.kernelspec import KernelSpecManager

from rsrl.cli import main
from rsrl.publish import pages


@pytest.fixture(scope="module", autouse=True)
def kernel_installed():
    if pages.KERNEL not in KernelSpecManager().find_kernel_specs():
        pytest.fail(f"kernel {pages.KERNEL!r} is not installed: run `make install`")


def write_notebook(path: Path, *sources: str) -> Path:
    """A notebook of a ``parameters`` cell (x = 1), a markdown cell, then `sources` as code."""
    notebook = nbformat.v4.new_notebook()
    notebook.metadata["kernelspec"] = {"name": pages.KERNEL, "display_name": "rsrl"}
    notebook.cells = [
        nbformat.v4.new_code_cell("x = 1", metadata={"tags": ["parameters"]}),
        nbformat.v4.new_markdown_cell("A report."),
        *(nbformat.v4.new_code_cell(source) for source in sources),
    ]
    nbformat.write(notebook, path)
    return path


def test_execute_runs_the_cells_without_the_plain_tcp_warning(tmp_path, capfd):
    path = write_notebook(tmp_path / "good.ipynb", "print(x * 2)")
    executed = pages.execute(path, {"x": 21})
    assert executed.cells[-1].outputs[0]["text"] == "42\n"
    captured = capfd.readouterr()
    assert "without encryption" not in captured.err + captured.out
    assert sorted(p.name for p in tmp_path.iterdir()) == ["good.ipynb"]  # no socket files left


def test_a_failing_cell_is_one_line_and_the_partial_notebook_is_kept(tmp_path, monkeypatch):
    monkeypatch.setattr(pages, "FAILED_DIR", tmp_path / "failed")
    path = write_notebook(tmp_path / "bad.ipynb", "y = x + 1", "raise ValueError('no data')", "z")
    with pytest.raises(pages.NotebookError) as caught:
        pages.execute(path)
    saved = tmp_path / "failed" / "bad.ipynb"
    assert str(caught.value) == (
        "bad.ipynb: cell 4 failed (ValueError: no data); "
        f"the partially executed notebook is {saved}"
    )
    cells = nbformat.read(saved, as_version=4).cells
    assert [cells[0].execution_count, cells[2].execution_count] == [1, 2]
    assert cells[3].outputs[0]["output_type"] == "error"
    assert cells[4].execution_count is None  # not reached


def test_rsrl_report_ends_a_failing_notebook_with_one_line(tmp_path, monkeypatch, capsys):
    def failing(page, *args, **kwargs):
        raise pages.NotebookError(
            f"{page.notebook.name}: cell 3 failed (KeyError: 'x'); kept at /k"
        )

    # a verified fig5 (every table a report reads is verified), the smallest there is
    assert main(["run", "fig5", "--seeds", "1", "--episodes", "1", "--jobs", "1", "--out",
                 str(tmp_path / "data")]) == 0  # fmt: skip
    capsys.readouterr()
    monkeypatch.setattr(pages, "render", failing)
    code = main(["report", "fig1_maps", "--data", str(tmp_path / "data"),
                 "--reports", str(tmp_path / "reports")])  # fmt: skip
    assert code == 1
    err = capsys.readouterr().err
    assert err == "rsrl: error: fig1_maps.ipynb: cell 3 failed (KeyError: 'x'); kept at /k\n"


@pytest.mark.slow
def test_rsrl_run_and_report_print_no_warnings(tmp_path):
    """The commands `make report` runs, as a user sees them: nothing on stderr."""
    rsrl = Path(sys.executable).with_name("rsrl")
    commands = [
        [rsrl, "run", "fig5", "--seeds", "3", "--episodes", "20", "--jobs", "1"],
        [rsrl, "report", "table1"],
    ]
    for command in commands:
        done = subprocess.run(command, cwd=tmp_path, capture_output=True, text=True, timeout=300)
        assert done.returncode == 0, done.stderr
        assert done.stderr == ""
        assert "warning" not in done.stdout.lower()
    assert (tmp_path / "reports" / "table1.html").is_file()
