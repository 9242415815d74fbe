"""Every branch of Rule 1 and Rule 2 on maps small enough to check by hand."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import ScriptedRng

from rsrl.model.config import LearnerConfig
from rsrl.model.grid import parse_map
from rsrl.model.rules import (
    DOWN,
    LEFT,
    PAPER_RULES,
    RIGHT,
    TABU_RULES,
    UP,
    WALL_FOLLOW_RULES,
    NoBacktrack,
    RandomMove,
    RuleChain,
    Tabu,
    TowardsGoal,
    WallFollow,
    choose,
    goal_distance,
    observe,
    private_copy,
    start_episode,
)
from rsrl.model.rulespec import resolve_rules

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


# Rules with episode memory. WALL: the goal (2, 0) lies below a wall; the start (2, 4) above it.
WALL = parse_map("..S..\n.....\n.###.\n.....\n..G..\n")
# An isolated free cell (0, 2) with no free neighbour, off the start-goal path.
ISLAND = parse_map(".#.\n##.\nS.G\n")


def test_goal_distance_is_manhattan():
    assert goal_distance(WALL, WALL.state((0, 4))) == 2 + 4
    assert goal_distance(WALL, WALL.goal_state) == 0


def test_wall_follow_in_open_space_is_rule_2():
    for state in range(ROOM.n_states):
        if ROOM.blocked_count[state] == 0 and state != ROOM.goal_state:
            for u in (0.2, 0.7):
                expected = TowardsGoal()(ROOM, state, -1, ScriptedRng([u]))
                assert WallFollow()(ROOM, state, -1, ScriptedRng([u])) == expected


def test_wall_follow_takes_the_other_goalward_move_when_the_preferred_is_blocked():
    rule = WallFollow()
    rule.reset(WALL)
    # (1, 3): dx 1 < |dy| 3, down is the wall, right is free and goal-ward; no draw.
    assert rule(WALL, WALL.state((1, 3)), -1, ScriptedRng([])) == RIGHT
    # (0, 2): |dx| = |dy| = 2, right is the wall, down free: no draw either.
    assert rule(WALL, WALL.state((0, 2)), -1, ScriptedRng([])) == DOWN
    assert not rule.following


def test_wall_follow_hits_the_wall_follows_it_left_handed_and_leaves_it_when_closer():
    rule = WallFollow()
    rule.reset(WALL)
    assert rule(WALL, WALL.start_state, -1, ScriptedRng([])) == DOWN  # goal-ward, down is free
    # (2, 3): aligned with the goal, down is the wall: hit at distance 3, turn right (to the
    # left, as the agent faces down), so the wall is on the left hand.
    walk = [((2, 3), LEFT), ((1, 3), LEFT), ((0, 3), DOWN), ((0, 2), DOWN), ((0, 1), RIGHT)]
    for cell, action in walk:
        assert rule(WALL, WALL.state(cell), -1, ScriptedRng([])) == action, cell
        assert rule.following and rule.hit_distance == 3
    # (0, 1) had distance 3, not closer than the hit: still following. (1, 1) has 2: goal-ward
    # again, a tie between down and right broken by one draw.
    assert rule(WALL, WALL.state((1, 1)), -1, ScriptedRng([0.2])) == DOWN
    assert not rule.following
    assert rule.heading == RIGHT


def test_wall_follow_turns_left_round_a_corner_and_is_reset_at_an_episode_start():
    rule = WallFollow(following=True, heading=UP, hit_distance=1)
    # (4, 2) heading up, the wall's end (3, 2) on the left: straight on.
    assert rule(WALL, WALL.state((4, 2)), -1, ScriptedRng([])) == UP
    # (4, 3): the cell on the left (3, 3) is free: turn left round the wall's corner.
    assert rule(WALL, WALL.state((4, 3)), -1, ScriptedRng([])) == LEFT
    assert rule.heading == LEFT and rule.following
    rule.reset(WALL)
    assert not rule.following


def test_wall_follow_turns_right_in_a_corner_and_back_in_a_dead_end():
    rule = WallFollow(following=True, heading=UP, hit_distance=1)
    # (0, 4) is the top-left corner: left and ahead are off the grid, right is free.
    assert rule(WALL, WALL.state((0, 4)), -1, ScriptedRng([])) == RIGHT
    corridor = parse_map("#.##\nS..G\n")  # the pocket (1, 1) opens downwards only
    rule = WallFollow(following=True, heading=UP, hit_distance=1)
    assert rule(corridor, corridor.state((1, 1)), -1, ScriptedRng([])) == DOWN
    assert rule.heading == DOWN


def test_wall_follow_and_tabu_have_no_move_where_nothing_is_free():
    island = ISLAND.state((0, 2))
    assert WallFollow()(ISLAND, island, -1, ScriptedRng([])) is None
    tabu = Tabu()
    tabu.reset(ISLAND)
    assert tabu(ISLAND, island, -1, ScriptedRng([])) is None


def test_tabu_takes_the_least_visited_neighbour_then_the_nearest_to_the_goal():
    grid = parse_map("...\n.S.\n..G\n")  # start (1, 1), goal (2, 0)
    rule = Tabu()
    rule.reset(grid)
    assert rule.visits[grid.start_state] == 1 and rule.visits.sum() == 1
    start = grid.start_state
    # All four unvisited: down (1, 0) and right (2, 1) are nearest the goal; one draw.
    assert rule(grid, start, -1, ScriptedRng([0.2])) == DOWN
    assert rule(grid, start, -1, ScriptedRng([0.7])) == RIGHT
    rule.observe(start, DOWN, grid.state((1, 0)))
    rule.observe(start, RIGHT, grid.state((2, 1)))
    # Now up (1, 2) and left (0, 1) are the least visited, both at distance 3: one draw.
    assert rule(grid, start, -1, ScriptedRng([0.2])) == UP
    assert rule(grid, start, -1, ScriptedRng([0.7])) == LEFT
    rule.observe(start, LEFT, grid.state((0, 1)))
    assert rule(grid, start, -1, ScriptedRng([])) == UP  # the only least-visited one
    rule.reset(grid)
    assert rule(grid, start, -1, ScriptedRng([0.7])) == RIGHT  # memory gone


def test_random_move_is_uniform_over_all_four_actions_blocked_ones_included():
    corner = ROOM.state((0, 0))  # down and left blocked
    assert [RandomMove()(ROOM, corner, -1, ScriptedRng([u])) for u in (0.1, 0.3, 0.6, 0.9)] == [
        UP, DOWN, LEFT, RIGHT,
    ]  # fmt: skip


def test_chains_pass_reset_and_observe_on_and_runs_get_private_copies():
    chain = RuleChain((TowardsGoal(), Tabu()))
    copy = private_copy(chain)
    assert copy is not chain and copy.rules[1] is not chain.rules[1]
    assert private_copy(PAPER_RULES) is PAPER_RULES  # stateless: shared

    def plain(grid, state, prev, rng):
        return UP

    assert private_copy(plain) is plain
    start_episode(plain, ROOM)  # a plain callable ignores both
    observe(plain, 0, UP, 5)
    start_episode(copy, ROOM)
    observe(copy, ROOM.start_state, RIGHT, ROOM.start_state + 1)
    assert copy.rules[1].visits[ROOM.start_state + 1] == 1
    assert copy.rules[1].visits.sum() == 2


def test_the_new_rules_are_built_in_by_name():
    assert resolve_rules("wall-follow") is WALL_FOLLOW_RULES
    assert resolve_rules("tabu") is TABU_RULES
    assert WALL_FOLLOW_RULES.codes() == (WallFollow.code,)
    assert TABU_RULES.codes() == (Tabu.code,)
    assert LearnerConfig(rules="tabu").rules == "tabu"


def test_memory_rules_never_walk_into_obstacles():
    grid = parse_map("S....#....\n..##.#.##.\n...#......\n.#...##.#.\n....#....G\n")
    rng = np.random.default_rng(4)
    for rules in (WALL_FOLLOW_RULES, TABU_RULES):
        rule = private_copy(rules)
        start_episode(rule, grid)
        state = grid.start_state
        for _ in range(200):
            if state == grid.goal_state:
                break
            action = rule(grid, state, -1, rng)
            assert grid.next_state[state, action] != state
            observe(rule, state, action, int(grid.next_state[state, action]))
            state = int(grid.next_state[state, action])
        assert state == grid.goal_state
