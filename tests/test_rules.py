"""Every branch of Rule 1 and Rule 2 on maps small enough to check by hand."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import ScriptedRng

from rsrl.grid import parse_map
from rsrl.rules import (
    DOWN,
    LEFT,
    PAPER_RULES,
    RIGHT,
    UP,
    NoBacktrack,
    RuleChain,
    TowardsGoal,
    choose,
)

ROOM = parse_map(".......\n.......\n.......\n.......\n.......\n.......\nS.....G\n")


def test_choose_takes_floor_of_u_times_k_and_draws_nothing_when_forced():
    assert choose([7], ScriptedRng([])) == 7
    assert choose([4, 5, 6], ScriptedRng([0.0])) == 4
    assert choose([4, 5, 6], ScriptedRng([0.34])) == 5
    assert choose([4, 5, 6], ScriptedRng([0.999999])) == 6


@pytest.mark.parametrize(
    ("cell", "action"),
    [
        ((2, 2), RIGHT),  # goal (6, 0): dx 4 > |dy| 2
        ((5, 4), DOWN),  # dx 1 < |dy| 4
    ],
)
def test_rule2_moves_along_the_larger_distance(cell, action):
    assert TowardsGoal()(ROOM, ROOM.state(cell), -1, ScriptedRng([])) == action


def test_rule2_breaks_equal_distances_at_random_between_the_goalward_moves():
    state = ROOM.state((3, 3))  # goal (6, 0): dx 3, dy -3
    assert TowardsGoal()(ROOM, state, -1, ScriptedRng([0.2])) == DOWN
    assert TowardsGoal()(ROOM, state, -1, ScriptedRng([0.7])) == RIGHT
    grid = parse_map("G......\n.......\n.......\n.......\n......S\n")  # goal up-left
    state = grid.state((3, 2))  # dx -3, dy 2 -> left
    assert TowardsGoal()(grid, state, -1, ScriptedRng([])) == LEFT
    state = grid.state((2, 2))  # dx -2, dy 2 -> up or left
    assert TowardsGoal()(grid, state, -1, ScriptedRng([0.1])) == UP
    assert TowardsGoal()(grid, state, -1, ScriptedRng([0.9])) == LEFT


def test_rule2_does_not_apply_next_to_an_obstacle_or_the_edge():
    grid = parse_map("S....\n.....\n..#..\n.....\n....G\n")
    assert TowardsGoal()(grid, grid.state((2, 3)), -1, ScriptedRng([])) is None  # above '#'
    assert TowardsGoal()(grid, grid.state((0, 2)), -1, ScriptedRng([])) is None  # edge
    assert TowardsGoal()(grid, grid.state((1, 1)), -1, ScriptedRng([])) is not None


def test_rule1_in_a_dead_end_takes_the_only_free_move_even_backwards():
    grid = parse_map("#.##\nS..G\n")  # the pocket (1, 1) opens downwards only
    pocket = grid.state((1, 1))
    below = grid.state((1, 0))
    assert NoBacktrack()(grid, pocket, below, ScriptedRng([])) == DOWN


def test_rule1_in_a_corridor_does_not_go_back():
    grid = parse_map("####\nS..G\n####\n")
    middle = grid.state((1, 1))
    assert NoBacktrack()(grid, middle, grid.state((0, 1)), ScriptedRng([])) == RIGHT
    assert NoBacktrack()(grid, middle, grid.state((2, 1)), ScriptedRng([])) == LEFT


def test_rule1_picks_uniformly_among_free_moves_other_than_back():
    grid = parse_map("#.##\nS..G\n")
    junction = grid.state((1, 0))  # free: up (pocket), left (start), right
    came_from_start = grid.state((0, 0))
    rule = NoBacktrack()
    assert rule(grid, junction, came_from_start, ScriptedRng([0.3])) == UP
    assert rule(grid, junction, came_from_start, ScriptedRng([0.6])) == RIGHT
    # At the start of an episode nothing is excluded: three candidates.
    assert rule(grid, junction, -1, ScriptedRng([0.5])) == LEFT


def test_paper_rules_use_rule2_in_open_space_and_rule1_elsewhere():
    open_cell = ROOM.state((2, 2))
    edge_cell = ROOM.state((0, 0))  # start corner: left and down blocked
    assert PAPER_RULES(ROOM, open_cell, -1, ScriptedRng([])) == RIGHT
    assert PAPER_RULES(ROOM, edge_cell, -1, ScriptedRng([0.9])) == RIGHT
    assert PAPER_RULES(ROOM, edge_cell, -1, ScriptedRng([0.1])) == UP


def test_a_user_rule_chains_before_the_papers():
    def always_down_when_possible(grid, state, prev, rng):
        return DOWN if grid.next_state[state, DOWN] != state else None

    chain = RuleChain((always_down_when_possible, *PAPER_RULES.rules))
    assert chain.codes() is None
    assert PAPER_RULES.codes() == (TowardsGoal.code, NoBacktrack.code)
    assert chain(ROOM, ROOM.state((2, 2)), -1, ScriptedRng([])) == DOWN
    # On the bottom row down is blocked: the chain falls through to Rule 1 (up, left, right).
    assert chain(ROOM, ROOM.state((2, 0)), -1, ScriptedRng([0.9])) == RIGHT


def test_rules_never_walk_into_obstacles():
    grid = parse_map("S....#....\n..##.#.##.\n...#......\n.#...##.#.\n....#....G\n")
    rng = np.random.default_rng(3)
    for state in range(grid.n_states):
        if not grid.is_free(grid.cell(state)):
            continue
        for prev in [-1, *grid.next_state[state]]:
            action = PAPER_RULES(grid, state, int(prev), rng)
            assert grid.next_state[state, action] != state
