from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rsrl.model.grid import ACTION_DELTAS, MapError, load_map, parse_map, shortest_path


def test_file_top_row_is_the_highest_y():
    grid = parse_map("S.#\n...\n..G\n")
    assert grid.start == (0, 2)
    assert grid.goal == (2, 0)
    assert grid.obstacles[2, 2]
    assert not grid.obstacles[0, 2]
    assert grid.state((2, 0)) == 2
    assert grid.cell(grid.state((1, 2))) == (1, 2)


def test_moves_follow_action_order_and_blocked_moves_stay():
    grid = parse_map("S.#\n...\n..G\n")
    centre = grid.state((1, 1))
    assert list(grid.next_state[centre]) == [
        grid.state((1, 2)),
        grid.state((1, 0)),
        grid.state((0, 1)),
        grid.state((2, 1)),
    ]
    corner = grid.state((0, 2))  # top-left: up and left are off the grid
    assert grid.next_state[corner, 0] == corner
    assert grid.next_state[corner, 2] == corner
    beside_wall = grid.state((1, 2))  # the obstacle is to its right
    assert grid.next_state[beside_wall, 3] == beside_wall
    assert grid.blocked_count[beside_wall] == 2
    assert grid.blocked_count[centre] == 0


def test_every_move_of_random_maps_is_the_cell_by_cell_rule():
    """Each move leads to the neighbour in its direction, or stays when that neighbour is an
    obstacle or off the grid; blocked moves are counted per state."""
    rng = np.random.default_rng(np.random.SeedSequence(20261217))
    checked = 0
    while checked < 40:
        height, width = rng.integers(1, 9, size=2)
        cells = np.where(rng.random((height, width)) < 0.3, "#", ".")
        free = np.argwhere(cells == ".")
        if len(free) < 2:
            continue
        (sy, sx), (gy, gx) = free[rng.choice(len(free), 2, replace=False)]
        cells[sy, sx], cells[gy, gx] = "S", "G"
        try:
            grid = parse_map("\n".join("".join(row) for row in cells) + "\n")
        except MapError:  # goal unreachable
            continue
        checked += 1
        for y in range(grid.height):
            for x in range(grid.width):
                s = grid.state((x, y))
                moves = [(x + dx, y + dy) for dx, dy in ACTION_DELTAS]
                expected = [grid.state(c) if grid.is_free(c) else s for c in moves]
                assert grid.next_state[s].tolist() == expected
                assert grid.blocked_count[s] == expected.count(s)
        assert grid.next_state.dtype == grid.blocked_count.dtype == np.int64


def test_shortest_path_goes_around_obstacles():
    grid = parse_map("S#G\n.#.\n...\n")
    path = shortest_path(grid)
    assert grid.shortest_path == 6
    assert path[0] == grid.start and path[-1] == grid.goal
    assert all(grid.is_free(cell) for cell in path)
    steps = np.abs(np.diff(np.array(path), axis=0)).sum(axis=1)
    assert (steps == 1).all()


def test_explicit_start_and_goal_override_the_marks():
    grid = parse_map("S..\n...\n..G\n", start=(1, 1), goal=(0, 0))
    assert grid.start == (1, 1) and grid.goal == (0, 0)
    assert grid.shortest_path == 2


def test_grid_is_frozen():
    grid = parse_map("SG\n")
    with pytest.raises(ValueError, match="read-only"):
        grid.obstacles[0, 0] = True
    with pytest.raises(AttributeError):
        grid.start = (1, 0)


@pytest.mark.parametrize(
    ("text", "kwargs", "message"),
    [
        ("", {}, r"m\.txt:1:1: empty map"),
        ("\nS..\n..G\n", {}, r"m\.txt:1:1: empty first row"),
        ("S.. \n...\n..G\n", {}, r"m\.txt:1:4: unknown character ' '"),
        ("S..\n...\n..G \n", {}, r"m\.txt:3:4: row has 4 cells, expected 3"),
        ("S.\t\n...\n..G\n", {}, r"m\.txt:1:3: unknown character '\\t'"),
        ("\n\n", {}, r"m\.txt:1:1: empty map"),
        ("S..\n..\n..G\n", {}, r"m\.txt:2:3: row has 2 cells, expected 3"),
        ("S..\n.x.\n..G\n", {}, r"m\.txt:2:2: unknown character 'x'; allowed: \. # S G"),
        ("...\n...\n..G\n", {}, r"m\.txt:1:1: no start 'S'"),
        ("S..\n...\n...\n", {}, r"m\.txt:1:1: no goal 'G'"),
        ("S..\n..S\n..G\n", {}, r"m\.txt:2:3: second 'S'; the first is at line 1, column 1"),
        ("SG.\n..G\n", {}, r"m\.txt:2:3: second 'G'"),
        ("S.#\n...\n..G\n", {"start": (2, 2)}, r"m\.txt:1:3: start \(2, 2\) is an obstacle"),
        ("S..\n...\n..G\n", {"goal": (3, 0)}, r"m\.txt: goal \(3, 0\) is outside the grid"),
        ("S..\n...\n..G\n", {"start": (0, -1)}, r"start \(0, -1\) is outside the grid"),
        ("S#.\n##.\n..G\n", {}, r"m\.txt:3:3: goal \(2, 0\) is unreachable from start \(0, 2\)"),
        ("S..\n...\n..G\n", {"start": (2, 0)}, r"start and goal are the same cell"),
    ],
)
def test_bad_maps_are_refused_with_file_line_and_column(text, kwargs, message):
    with pytest.raises(MapError, match=message):
        parse_map(text, source="m.txt", **kwargs)


def test_user_map_file_loads_by_path(tmp_path: Path):
    path = tmp_path / "mine.txt"
    path.write_text("S.\n.G\n")
    grid = load_map(path)
    assert grid.name == "mine"
    assert grid.shortest_path == 2


def test_missing_and_binary_map_files_are_refused(tmp_path: Path):
    with pytest.raises(MapError, match="no such map file"):
        load_map(tmp_path / "absent.txt")
    binary = tmp_path / "bin.txt"
    binary.write_bytes(b"\xff\xfe\x00")
    with pytest.raises(MapError, match=r"bin\.txt:1:1: not text \(byte 0xff\)"):
        load_map(binary)
    latin = tmp_path / "latin.txt"
    latin.write_bytes(b"S..\n.\xe9.\n..G\n")
    with pytest.raises(MapError, match=r"latin\.txt:2:2: not text \(byte 0xe9\)"):
        load_map(latin)


def test_a_user_file_may_not_take_a_bundled_maps_name(tmp_path: Path):
    (tmp_path / "map_b.txt").write_text("S.\n.G\n")
    with pytest.raises(MapError, match="may not be named like a bundled map"):
        load_map(tmp_path / "map_b.txt")


@pytest.mark.parametrize("name", ["map_a", "map_b"])
def test_bundled_maps_have_the_papers_frame(name: str):
    grid = load_map(name)
    assert (grid.width, grid.height) == (22, 22)
    assert grid.start == (2, 21)
    assert grid.goal == (21, 2)
    assert grid.shortest_path >= 38


@pytest.mark.parametrize("name", ["map_a", "map_b"])
def test_every_free_cell_of_a_bundled_map_is_reachable(name: str):
    grid = load_map(name)
    free = [(x, y) for y in range(grid.height) for x in range(grid.width) if grid.is_free((x, y))]
    assert all(shortest_path(grid, cell) is not None for cell in free)
