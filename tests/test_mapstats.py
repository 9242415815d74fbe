"""The bundled maps have the properties docs/semantics.md asks of them, measured as in Fig. 1."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rsrl.cli import main
from rsrl.model.engine import rule_walk_lengths
from rsrl.model.grid import load_map
from rsrl.model.learner import run_generator
from rsrl.model.mapstats import walk_lengths, walk_statistics
from rsrl.paper.requirements import map_properties


@pytest.fixture(scope="module")
def statistics():
    return {name: walk_statistics(load_map(name), n_walks=1000) for name in ("map_a", "map_b")}


def test_bundled_maps_meet_spec_section_1(statistics):
    for requirement, met, measured in map_properties(statistics["map_a"], statistics["map_b"]):
        assert met, f"{requirement}: measured {measured}"


def test_walk_w_is_the_first_shallow_trial_of_run_w():
    grid = load_map("map_b")
    lengths = walk_lengths(grid, n_walks=5, root_seed=3)
    for w in range(5):
        again = rule_walk_lengths(grid, run_generator(3, w), 1, max_steps=100 * grid.shortest_path)
        assert again[0] == lengths[w]


def test_walk_statistics_summarise_the_lengths():
    grid = load_map("map_a")
    lengths = walk_lengths(grid, n_walks=200)
    stats = walk_statistics(grid, n_walks=200)
    assert stats.median == np.median(lengths) and stats.mean == pytest.approx(lengths.mean())
    assert stats.within_10 == np.mean(lengths <= 10 * grid.shortest_path)


def test_maps_command_draws_and_prints(tmp_path: Path, capsys):
    assert main(["maps", "--walks", "50", "--out", str(tmp_path)]) == 0
    printed = capsys.readouterr().out
    assert "map_a: L* 38; rules alone over 50 walks" in printed
    assert (tmp_path / "map_a.png").read_bytes()[:4] == b"\x89PNG"
    assert (tmp_path / "map_b.png").exists()
