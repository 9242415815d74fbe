"""The explorer: one run traced cell by cell is the run itself, and `notebooks/explore.ipynb`
runs with its widgets driven from code, on tiny parameters."""

from __future__ import annotations

import contextlib
import io
import itertools
import json
from pathlib import Path

import matplotlib.pyplot as plt
import nbformat
import numpy as np
import pytest

from rsrl.execution.trace import sample_runs, trace_run
from rsrl.model.engine import run_fast
from rsrl.model.grid import parse_map
from rsrl.model.learner import run_generator
from rsrl.model.rulespec import resolve_rules
from rsrl.paper import STUDY
from rsrl.publish import explorer as explorer_module
from rsrl.publish import figures, pages

EXPLORE = Path(__file__).resolve().parents[1] / "notebooks" / "explore.ipynb"
ROOM = "S......\n.##.#..\n.#...#.\n...#..G\n"


@pytest.mark.parametrize("method", ["rsrl", "random-trials", "qlearning"])
def test_a_traced_run_is_the_run_and_its_paths_are_its_trials(method):
    grid = parse_map(ROOM, name="room")
    config = STUDY.base_config("room", method).with_changes(
        ep_rule=6 if method != "qlearning" else 0, alpha=0.5
    )
    trace = trace_run(grid, config, 15, run_generator(0, 2))
    plain = run_fast(grid, config, 15, run_generator(0, 2), resolve_rules(config.rules))
    assert np.array_equal(trace.result.steps, plain.steps)
    assert np.array_equal(trace.result.q, plain.q)
    assert len(trace.paths) == config.ep_rule
    for path, steps in zip(trace.paths, plain.steps, strict=False):
        assert path[0] == grid.start and len(path) == steps + 1  # a cell per step, and the start
        assert path[-1] == grid.goal or steps == config.max_steps
        assert all(abs(a[0] - b[0]) + abs(a[1] - b[1]) <= 1 for a, b in itertools.pairwise(path))
    visits = np.zeros((grid.height, grid.width), dtype=int)
    for x, y in (cell for path in trace.paths for cell in path):
        visits[y, x] += 1
    assert np.array_equal(trace.visits, visits)
    assert trace.route[0] == grid.start


def test_sample_runs_are_the_packages_runs_in_memory():
    grid = parse_map(ROOM, name="room")
    config = STUDY.base_config("room").with_changes(ep_rule=4)
    table = sample_runs(grid, config, 3, 10, root_seed=5)
    assert sorted(table["seed"].unique()) == [0, 1, 2] and len(table) == 3 * 14
    run1 = run_fast(grid, config, 10, run_generator(5, 1), resolve_rules("paper"))
    assert np.array_equal(table[table["seed"] == 1]["steps"].to_numpy(), run1.steps)


DRIVE = """
explorer.map.value = "map_b"  # the sliders move to map_b's base parameters (Table I)
assert (explorer.alpha.value, explorer.ep_rule.value) == (0.12, 150)
explorer.method.value = "qlearning"
explorer.alpha.value = 0.3
explorer.button.click()
last = explorer.last
assert (last.grid.name, last.config.method, last.config.alpha, last.config.ep_rule) == (
    "map_b", "qlearning", 0.3, 0)
assert len(last.runs) == seeds and not last.trace.paths
assert set(last.figures) == {"learning", "survival near-optimal", "survival settling", "run"}

explorer.text.value = "S..#\\n.#..\\n...G\\n"  # a map of one's own: the choice follows the text
assert explorer.map.value == "(the map typed below)"
explorer.method.value = "rsrl"
explorer.rules.value = "tabu"
explorer.ep_rule.value = 5
explorer.button.click()
last = explorer.last
assert last.grid.name == "typed" and last.grid.shortest_path == 5
assert last.config.rules == "tabu" and len(last.trace.paths) == 5
assert "runs × 10 learning episodes on typed (L* = 5)" in explorer.message.value

explorer.text.value = "S..#\\n"  # no goal: said in one line, nothing recomputed
explorer.button.click()
assert explorer.last is last and explorer.message.value.startswith("<b>Not run:</b>")
assert "the map box" in explorer.message.value
print("driven")
"""


def test_the_explorer_notebook_runs_with_its_widgets_driven_from_code(monkeypatch):
    """The notebook's cells run in order, tiny parameters injected after its parameters cell,
    then `DRIVE` moves the widgets. They run in this process, with ipywidgets' own kernel-less
    comms: executed in a kernel through nbclient, a notebook whose Output widget clears and
    redraws sometimes waits forever for a message the kernel already sent (an nbclient fault,
    whatever the load), which a test must not inherit."""
    notebook = json.loads(EXPLORE.read_text())
    code = [c for c in notebook["cells"] if c["cell_type"] == "code"]
    assert all(not c["outputs"] and c["execution_count"] is None for c in code)
    assert notebook["metadata"]["kernelspec"]["name"] == pages.KERNEL
    driven = nbformat.read(EXPLORE, as_version=4)
    pages.inject_parameters(driven, {"seeds": 3, "episodes": 10, "n_boot": 20})
    driven.cells.append(nbformat.v4.new_code_cell(DRIVE))
    shown = []
    monkeypatch.setattr(explorer_module, "display", shown.append)
    monkeypatch.setattr(figures, "show", lambda fig: plt.close(fig))
    namespace: dict[str, object] = {}
    with contextlib.redirect_stdout(io.StringIO()) as printed:
        for index, cell in enumerate(c for c in driven.cells if c.cell_type == "code"):
            exec(compile(cell.source, f"explore.ipynb code cell {index}", "exec"), namespace)
    assert printed.getvalue().endswith("driven\n")
    assert [type(widget).__name__ for widget in shown] == ["VBox"]  # the explorer, once
