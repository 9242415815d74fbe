"""Random map families: determinism by seed, constraints on every map, shapes, files, refusals."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from rsrl.cli import main
from rsrl.model.engine import rule_walk_lengths
from rsrl.model.families import (
    MANIFEST,
    MapFamily,
    MapGenerationError,
    free_cells_connected,
    generate,
    generate_maps,
    is_filled_rectangle,
    load_family,
    map_text,
    obstacle_components,
    write_family,
    write_maps,
)
from rsrl.model.grid import load_map, parse_map, shortest_path

SMALL = {"count": 4, "walks": 250}
"""Four maps, 250 walks each: three batches of walks, the last one short."""


@pytest.fixture(scope="module")
def families() -> dict[str, tuple[MapFamily, list]]:
    specs = {
        "blocks": MapFamily("blocks", seed=1, shortest_path=(38, 44), **SMALL),
        "pockets": MapFamily("pockets", seed=1, shortest_path=(38, 46), **SMALL),
    }
    return {name: (spec, generate_maps(spec)) for name, spec in specs.items()}


def texts(grids) -> list[str]:
    return [grid.text for grid in grids]


# --- determinism ------------------------------------------------------------------------------


@pytest.mark.parametrize("family", ["blocks", "pockets"])
def test_same_seed_same_maps_other_seed_other_maps(family: str, families):
    spec, maps = families[family]
    assert texts(generate(spec)) == texts(m.grid for m in maps)
    other = generate(MapFamily(family, seed=2, shortest_path=spec.shortest_path, **SMALL))
    assert all(a != b for a, b in zip(texts(other), texts(m.grid for m in maps), strict=True))


def test_map_k_does_not_depend_on_the_count(families):
    maps = families["pockets"][1]
    fewer = generate(MapFamily("pockets", seed=1, count=2, walks=250, shortest_path=(38, 46)))
    assert texts(fewer) == texts(m.grid for m in maps[:2])


def test_maps_are_named_by_family_seed_and_index(families):
    assert [m.grid.name for m in families["blocks"][1]] == [f"blocks-s1-00{k}" for k in range(4)]
    assert MapFamily("blocks", count=1000, seed=3).map_name(7) == "blocks-s3-007"
    assert MapFamily("blocks", count=1001, seed=3).map_name(7) == "blocks-s3-0007"


# --- constraints on every map ----------------------------------------------------------------


@pytest.mark.parametrize("family", ["blocks", "pockets"])
def test_every_map_meets_every_constraint(family: str, families):
    spec, maps = families[family]
    lo, hi = spec.shortest_path
    for index, generated in enumerate(maps):
        grid = generated.grid
        assert generated.index == index
        assert (grid.width, grid.height) == (22, 22)
        assert grid.start == (2, 21) and grid.goal == (21, 2)
        path = shortest_path(grid)
        assert path is not None and lo <= len(path) - 1 == grid.shortest_path <= hi
        assert spec.obstacle_target <= grid.obstacles.sum() < spec.obstacle_target + 25
        assert free_cells_connected(grid.obstacles, grid.start)
        # The walks again, from the stream the module documents: one call, all walks.
        stream = np.random.SeedSequence(spec.seed, spawn_key=(index, generated.attempt, 1))
        cap = 100 * grid.shortest_path
        lengths = rule_walk_lengths(grid, np.random.default_rng(stream), 250, max_steps=cap)
        assert generated.walk_cap == cap
        assert generated.walk_success == np.mean(lengths <= cap) >= 0.95
        assert generated.walk_median == np.median(lengths)


def test_a_map_whose_walks_fall_short_is_rejected_and_the_next_attempt_taken():
    # Rules cannot walk a map in exactly L* steps every time, so nothing is accepted.
    strict = MapFamily("blocks", count=1, seed=0, walk_cap_factor=1, walk_success=1.0,
                       max_attempts=5, walks=100)  # fmt: skip
    with pytest.raises(MapGenerationError, match="5 rule walks too rarely reach the goal"):
        generate(strict)
    loose = MapFamily("blocks", count=1, seed=0, walk_cap_factor=1, walk_success=0.01, walks=100)
    accepted = generate_maps(loose)[0]
    assert 0.01 <= accepted.walk_success < 1


def test_walk_success_one_accepts_a_map_on_which_every_walk_arrives():
    generated = generate_maps(MapFamily("blocks", 1, 0, density=0.0, walk_success=1.0, walks=100))
    assert generated[0].walk_success == 1.0 and not generated[0].grid.obstacles.any()


def test_walk_median_range_selects_maps_the_rules_find_hard():
    spec = MapFamily("pockets", count=2, seed=4, walks=200, walk_median=(3, 100))
    for generated in generate_maps(spec):
        assert generated.walk_median >= 3 * generated.grid.shortest_path


# --- shapes ----------------------------------------------------------------------------------


def test_components_and_rectangles_on_hand_made_layouts():
    diagonal = np.array([[True, False], [False, True]])
    assert sorted(map(sorted, obstacle_components(diagonal))) == [[(0, 0)], [(1, 1)]]
    assert sorted(obstacle_components(diagonal, diagonal=True)[0]) == [(0, 0), (1, 1)]
    assert not is_filled_rectangle([(0, 0), (1, 1)])
    ell = np.array([[True, False], [True, True]])
    assert len(obstacle_components(ell)) == 1
    assert not is_filled_rectangle(obstacle_components(ell)[0])
    assert is_filled_rectangle([(3, 4), (4, 4), (3, 5), (4, 5)])
    grid = load_map("map_a")  # seven separate blocks, 63 cells in all
    blocks = obstacle_components(grid.obstacles, diagonal=True)
    assert len(blocks) == 7 and sum(map(len, blocks)) == 63
    assert all(is_filled_rectangle(block) for block in blocks)
    assert not all(is_filled_rectangle(c) for c in obstacle_components(load_map("map_b").obstacles))


def test_free_cells_connected_sees_a_sealed_cell():
    sealed = parse_map("S.#.\n.#.#\n..#G\n....\n").obstacles  # (2, 2) is walled in
    assert not free_cells_connected(sealed, (0, 3))
    assert free_cells_connected(parse_map("S.#.\n.#..\n..#G\n....\n").obstacles, (0, 3))


def test_blocks_are_separate_rectangles_off_the_border(families):
    for generated in families["blocks"][1]:
        obstacles = generated.grid.obstacles
        blocks = obstacle_components(obstacles, diagonal=True)
        assert blocks and all(is_filled_rectangle(block) for block in blocks)
        for block in blocks:
            sides = {x for x, _ in block}, {y for _, y in block}
            assert all(2 <= len(side) <= 5 for side in sides)
        assert not (obstacles[0].any() or obstacles[-1].any())
        assert not (obstacles[:, 0].any() or obstacles[:, -1].any())


def test_pockets_have_a_concave_obstacle(families):
    # At density 0.005 a layout is one shape, a straight wall or a corridor three times in ten.
    sparse = generate_maps(MapFamily("pockets", count=12, seed=0, density=0.005, walks=50))
    assert any(generated.attempt > 0 for generated in sparse)
    for generated in [*families["pockets"][1], *sparse]:
        components = obstacle_components(generated.grid.obstacles)
        assert any(not is_filled_rectangle(c) for c in components)


# --- files -----------------------------------------------------------------------------------


def test_map_text_puts_the_top_row_first():
    obstacles = np.array([[False, True, False], [False, False, True]])  # row y = 0 first
    assert map_text(obstacles, start=(0, 1), goal=(2, 0)) == "S.#\n.#G\n"


def test_written_maps_read_back_to_equal_grids(tmp_path: Path, families):
    grids = [m.grid for m in families["pockets"][1]]
    paths = write_maps(grids, tmp_path / "maps")
    assert [p.name for p in paths] == [f"{g.name}.txt" for g in grids]
    for grid, path in zip(grids, paths, strict=True):
        again = load_map(path)
        assert again.name == grid.name and again.text == grid.text
        assert np.array_equal(again.obstacles, grid.obstacles)
        assert (again.start, again.goal, again.shortest_path) == (
            grid.start, grid.goal, grid.shortest_path,
        )  # fmt: skip
    assert sorted(p.name for p in (tmp_path / "maps").iterdir()) == [p.name for p in paths]


def test_a_family_reopens_from_its_manifest(tmp_path: Path, families):
    spec, maps = families["blocks"]
    paths = write_family(spec, maps, tmp_path)
    assert paths[-1] == tmp_path / MANIFEST
    manifest = json.loads(paths[-1].read_text())
    assert manifest["spec"]["shortest_path"] == [38, 44] and "walk_median" not in manifest["spec"]
    entry = manifest["maps"][2]
    assert entry["name"] == "blocks-s1-002" and entry["file"] == "blocks-s1-002.txt"
    assert entry["shortest_path"] == maps[2].grid.shortest_path
    assert entry["walk_success"] == maps[2].walk_success and entry["walks"] == 250
    again, grids = load_family(tmp_path)
    assert again == spec
    assert texts(grids) == texts(m.grid for m in maps)
    (tmp_path / "blocks-s1-002.txt").write_text(
        "S" + "." * 21 + "\n" + ("." * 22 + "\n") * 20 + "." * 21 + "G\n"
    )
    with pytest.raises(MapGenerationError, match=r"blocks-s1-002.txt: its text is not that of"):
        load_family(tmp_path)


def test_reopening_refuses_a_folder_without_a_manifest(tmp_path: Path):
    with pytest.raises(MapGenerationError, match=r"MANIFEST\.json: cannot read"):
        load_family(tmp_path)
    (tmp_path / MANIFEST).write_text("{}")
    with pytest.raises(MapGenerationError, match="not a map-family manifest"):
        load_family(tmp_path)


def test_write_maps_refuses_a_bundled_name(tmp_path: Path):
    with pytest.raises(MapGenerationError, match="'map_a' cannot be a map file name"):
        write_maps([load_map("map_a")], tmp_path)
    assert not list(tmp_path.iterdir())


# --- refusals --------------------------------------------------------------------------------

BAD = [
    ({"family": "cubes"}, "family", "family = 'cubes' is unknown; allowed: blocks, pockets"),
    ({"count": 0}, "count", "count = 0 is out of range; allowed: 1 <= count <= 100000"),
    ({"count": 2.5}, "count", "count = 2.5 is not a whole number"),
    ({"count": True}, "count", "count = True is not a whole number"),
    ({"seed": -1}, "seed", "seed = -1 is out of range; allowed: seed >= 0"),
    ({"name": "../x"}, "name", "name = '../x' is not allowed"),
    ({"size": (2, 22)}, "size", "size = [2, 22] is out of range; allowed: width and height 3..200"),
    ({"size": (22,)}, "size", "size = (22,) is not a pair of whole numbers"),
    ({"start": (22, 0)}, "start", "start = [22, 0] is outside the grid; allowed: x 0..21"),
    ({"goal": (2, 21)}, "goal", "goal = [2, 21] is the start"),
    ({"density": 1.0}, "density", "density = 1.0 is out of range; allowed: 0 <= density < 1"),
    ({"density": -0.1}, "density", "density = -0.1 is out of range"),
    ({"density": "a lot"}, "density", "density = 'a lot' is not a finite number"),
    ({"density": math.nan}, "density", "density = nan is not a finite number"),
    ({"family": "pockets", "density": 0}, "density", "density = 0 leaves no room for a pocket"),
    ({"shortest_path": (50, 40)}, "shortest_path", "[50, 40] is impossible: lo > hi"),
    ({"shortest_path": (30, 40)}, "shortest_path", "lo is below the Manhattan distance 38"),
    ({"shortest_path": (40, 426)}, "shortest_path", "hi is above 424, one less than the most"),
    ({"shortest_path": (39, 39)}, "shortest_path", "the parity of their Manhattan distance 38"),
    (
        {"shortest_path": (40, 50)},
        "shortest_path",
        "blocks leave the border free, and along it "
        "start and goal are 38 steps apart, so L* is always 38; allowed: lo = 38",
    ),
    ({"shortest_path": (40, 50.5)}, "shortest_path", "shortest_path = 50.5 is not a whole"),
    ({"walk_success": 0}, "walk_success", "walk_success = 0 is out of range; allowed: 0 <"),
    ({"walk_success": 1.5}, "walk_success", "walk_success = 1.5 is out of range"),
    ({"walks": 0}, "walks", "walks = 0 is out of range; allowed: 1 <= walks <= 1000000"),
    ({"walk_cap_factor": 0}, "walk_cap_factor", "walk_cap_factor = 0 is out of range"),
    ({"walk_median": (0.5, 3)}, "walk_median", "walk_median = [0.5, 3] is impossible"),
    ({"walk_median": (4, 3)}, "walk_median", "allowed: 1 <= lo <= hi <= walk_cap_factor"),
    ({"walk_median": (2, 101)}, "walk_median", "walk_median = [2, 101] is impossible"),
    ({"walk_median": 2}, "walk_median", "walk_median = 2 is not a pair of numbers"),
    ({"max_attempts": 0}, "max_attempts", "max_attempts = 0 is out of range"),
]


@pytest.mark.parametrize(("change", "field", "message"), BAD, ids=[b[2][:40] for b in BAD])
def test_bad_parameters_are_refused_naming_the_field(change: dict, field: str, message: str):
    given = {"family": "blocks", "count": 3, "seed": 0, **change}
    with pytest.raises(MapGenerationError) as caught:
        MapFamily(**given)
    assert caught.value.field == field
    assert message in str(caught.value) and "\n" not in str(caught.value)


def test_the_longest_allowed_shortest_path_depends_on_the_density():
    assert MapFamily("blocks", 1, 0, density=0.0, shortest_path=(38, 483)).shortest_path[1] == 483
    with pytest.raises(MapGenerationError, match="hi is above 424"):
        MapFamily("blocks", 1, 0, shortest_path=(38, 483))  # 59 obstacles at density 0.12


def test_unmet_constraints_end_with_the_counted_reasons():
    with pytest.raises(MapGenerationError, match="density not reached") as caught:
        generate(MapFamily("blocks", count=1, seed=0, density=0.8, max_attempts=3))
    assert caught.value.field == "max_attempts"
    assert "map 0 met the constraints in none of 3 attempts (3 density not reached)" in str(
        caught.value
    )
    inland = {"start": (5, 16), "goal": (16, 5)}  # off the border: a detour is possible
    with pytest.raises(MapGenerationError, match="4 L\\* out of range"):
        generate(MapFamily("blocks", 1, 0, shortest_path=(60, 70), max_attempts=4, **inland))


def test_a_registry_table_becomes_a_family():
    table = {"name": "blocks40", "family": "blocks", "count": 40, "seed": 1,
             "shortest_path": [38, 50], "walk_median": [1, 3]}  # fmt: skip
    spec = MapFamily.from_mapping(table, "study.toml")
    assert spec == MapFamily("blocks", 40, 1, name="blocks40", shortest_path=(38, 50),
                             walk_median=(1.0, 3.0))  # fmt: skip
    assert MapFamily.from_mapping(spec.to_mapping(), "again") == spec


@pytest.mark.parametrize(
    ("table", "field", "message"),
    [
        ({"family": "blocks", "count": 4, "seed": 1, "colour": "red"}, "colour",
         "study.toml: map_family: unknown key 'colour'; allowed: family, count, seed, name"),
        ({"name": "b", "family": "blocks", "seed": 1}, "count",
         "study.toml: map_family 'b': missing key 'count'; required: family, count, seed"),
        ({"name": "b", "family": "blocks", "count": 4, "seed": 1, "density": 2}, "density",
         "study.toml: map_family 'b': density = 2 is out of range"),
        ([1, 2], "map_family", "study.toml: map_family is not a table"),
    ],
)  # fmt: skip
def test_bad_registry_tables_are_refused_naming_file_entry_and_field(table, field, message):
    with pytest.raises(MapGenerationError) as caught:
        MapFamily.from_mapping(table, "study.toml")
    assert caught.value.field == field and message in str(caught.value)


# --- command line ----------------------------------------------------------------------------


def test_maps_generate_writes_the_family_and_prints_a_line_per_map(tmp_path: Path, capsys):
    out = tmp_path / "family"
    code = main(["maps", "generate", "pockets", "--count", "3", "--seed", "5", "--walks", "100",
                 "--shortest-path", "38", "46", "--density", "0.1", "--out", str(out)])  # fmt: skip
    assert code == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split(":")[0] for line in lines[:3]] == [f"pockets-s5-00{k}" for k in range(3)]
    assert "rules alone over 100 walks" in lines[0] and "within 100·L*" in lines[0]
    assert lines[3] == f"wrote 3 maps and {out / MANIFEST}"
    spec, grids = load_family(out)
    expected = MapFamily("pockets", 3, 5, density=0.1, shortest_path=(38, 46), walks=100)
    assert spec == expected and texts(grids) == texts(generate(expected))


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        (["cubes", "--count", "3"], "rsrl: error: FAMILY: family = 'cubes' is unknown"),
        (["blocks", "--count", "0"], "rsrl: error: --count: count = 0 is out of range"),
        (["blocks", "--count", "3", "--density", "1"], "rsrl: error: --density: density = 1.0"),
        (["blocks", "--count", "3", "--shortest-path", "50", "40"],
         "rsrl: error: --shortest-path: shortest_path = [50, 40] is impossible: lo > hi"),
        (["blocks", "--count", "3", "--walks", "0"], "rsrl: error: --walks: walks = 0"),
        (["blocks", "--count", "3", "--walk-success", "0"], "rsrl: error: --walk-success:"),
        (["pockets", "--count", "1", "--shortest-path", "60", "70", "--max-attempts", "2"],
         "rsrl: error: map_family 'pockets-s0': map 0 met the constraints in none of 2 attempts"),
    ],
)  # fmt: skip
def test_maps_generate_refuses_bad_input_and_writes_nothing(tmp_path: Path, capsys, arguments,
                                                            message):  # fmt: skip
    out = tmp_path / "family"
    assert main(["maps", "generate", *arguments, "--out", str(out)]) == 2
    error = capsys.readouterr().err
    assert error.startswith(message) and error.count("\n") == 1
    assert not out.exists()


def test_maps_generate_refuses_the_map_option(tmp_path: Path, capsys):
    code = main(["maps", "--map", "map_a", "generate", "blocks", "--count", "1",
                 "--out", str(tmp_path / "x")])  # fmt: skip
    assert code == 2 and "--map belongs to `rsrl maps`" in capsys.readouterr().err
