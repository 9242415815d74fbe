"""The mechanisms behind the promises, each tested at its own level (not only through tables):
the cache's key and array digest, whole-file writes observed while written and failed between
write and rename, the run's random-stream protocol, the settling plateau's default tail, the
greedy route's tie rule, Windows line ends in map files and the LaTeX caption's escaping."""

from __future__ import annotations

import errno
import os
import zipfile
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pytest

from rsrl import files
from rsrl.execution import runs
from rsrl.execution.cache import Cache, unit_key, unit_label
from rsrl.execution.registry import read_registry
from rsrl.execution.runs import run_chunk
from rsrl.execution.store import record_path, write_table, write_tables
from rsrl.model.config import FIELD_NAMES, LearnerConfig
from rsrl.model.engine import _greedy_route_length, run_fast
from rsrl.model.families import MapFamily, generate_maps, write_family
from rsrl.model.grid import load_map, parse_map
from rsrl.model.learner import run_generator
from rsrl.model.reference import greedy_route_length
from rsrl.model.rules import PAPER_RULES
from rsrl.publish import latex, tables
from rsrl.statistics.endpoints import TAIL, final_plateau, settling_episode

ROOM = "S......\n.##.#..\n.#...#.\n...#..G\n"

# --- The cache: a key of everything that shapes a unit, a digest of what it holds ----------------

CHANGED = {
    "method": ({"ep_rule": 0}, {"method": "qlearning"}),
    "alpha": ({}, {"alpha": 0.5}),
    "epsilon": ({}, {"epsilon": 0.2}),
    "gamma": ({}, {"gamma": 0.9}),
    "ep_rule": ({}, {"ep_rule": 10}),
    "r_goal": ({}, {"r_goal": 500.0}),
    "r_rule_step": ({}, {"r_rule_step": 0.5}),
    "r_learn_step": ({}, {"r_learn_step": -2.0}),
    "max_steps": ({}, {"max_steps": 500}),
    "rules": ({}, {"rules": "wall-follow"}),
    "learner": ({}, {"learner": "sarsa"}),
    "heuristic_scale": ({"method": "heuristic-init", "ep_rule": 0}, {"heuristic_scale": 2.0}),
    "q_init": ({"method": "optimistic-init", "ep_rule": 0}, {"q_init": 10.0}),
}
"""Per parameter: the configuration it is changed from, and the change."""


def test_every_parameter_is_part_of_the_cache_key():
    assert set(CHANGED) == set(FIELD_NAMES)  # a new parameter needs a line here
    grid = parse_map(ROOM, source="room.txt")
    for name, (base, change) in CHANGED.items():
        before = LearnerConfig().with_changes(**base)
        after = before.with_changes(**change)
        assert unit_key(grid, before, 0, 10) != unit_key(grid, after, 0, 10), name


def test_the_map_seed_and_episodes_are_part_of_the_cache_key():
    learner = LearnerConfig()
    grid = parse_map(ROOM, source="room.txt")
    key = unit_key(grid, learner, 0, 10)
    walled = parse_map(ROOM.replace("S......", "S....#."), source="room.txt")
    moved = parse_map(ROOM, source="room.txt", start=(1, 3))
    elsewhere = parse_map(ROOM, source="room.txt", goal=(5, 0))
    others = [unit_key(g, learner, 0, 10) for g in (walled, moved, elsewhere)]
    others += [unit_key(grid, learner, 1, 10), unit_key(grid, learner, 0, 11)]
    assert len({key, *others}) == 6
    renamed = parse_map(ROOM, source="other.txt")  # the name is not the map
    assert unit_key(renamed, learner, 0, 10) == key


@pytest.fixture
def saved(tmp_path: Path) -> tuple[Cache, str, LearnerConfig, runs.Chunk]:
    grid = parse_map(ROOM, source="room.txt")
    learner = LearnerConfig(ep_rule=2)
    chunk = run_chunk(grid, learner, range(0, 3), 4)
    cache = Cache(tmp_path)
    key = unit_key(grid, learner, 0, 4)
    cache.save(key, chunk, learner)
    return cache, key, learner, chunk


def rewrite_unit(path: Path, change) -> None:
    """The unit at `path` with its members changed by `change(dict of arrays)`, as a valid zip."""
    with np.load(path, allow_pickle=False) as stored:
        arrays = {name: stored[name] for name in stored.files}
    change(arrays)
    with path.open("wb") as handle:
        np.savez(handle, **arrays)


def test_a_unit_whose_arrays_differ_from_its_digest_is_refused(saved, capsys):
    cache, key, learner, chunk = saved
    loaded = cache.load(key, range(0, 3), 6, learner)
    assert loaded is not None and np.array_equal(loaded.steps, chunk.steps)
    path = cache.path(key, range(0, 3))

    def one_more_step(arrays):
        arrays["steps"] = arrays["steps"].copy()
        arrays["steps"][1, 2] += 1  # label and digest kept: only the digest can tell

    rewrite_unit(path, one_more_step)
    assert zipfile.is_zipfile(path)
    assert cache.load(key, range(0, 3), 6, learner) is None
    assert "its arrays do not match their digest" in capsys.readouterr().err
    assert not path.exists()


def test_a_unit_labelled_as_another_is_refused(saved, capsys):
    cache, key, learner, _ = saved
    path = cache.path(key, range(0, 3))
    other = unit_label(key, range(0, 3), 6, learner.with_changes(alpha=0.5))
    rewrite_unit(path, lambda arrays: arrays.update(label=np.array(other)))
    assert cache.load(key, range(0, 3), 6, learner) is None
    assert "it holds another unit" in capsys.readouterr().err


# --- Whole-file writes ------------------------------------------------------------------------


def test_the_target_is_untouched_while_its_temporary_is_written(tmp_path):
    target = tmp_path / "t.txt"
    target.write_text("old")
    seen = []

    def write(temporary: Path) -> None:
        seen.append((temporary, target.read_text()))
        temporary.write_text("new")
        seen.append((temporary, target.read_text()))

    files.atomic_write(target, write)
    (temporary, first), (_, second) = seen
    assert temporary != target and temporary.parent == target.parent
    assert temporary.name.startswith(f".rsrl-{os.getpid()}-t.txt.")
    assert first == second == "old"  # the old file, whole, until the rename
    assert target.read_text() == "new" and not temporary.exists()
    assert oct(target.stat().st_mode & 0o777) == "0o644"


def test_a_failure_while_writing_or_before_the_rename_leaves_the_old_file(tmp_path, monkeypatch):
    target = tmp_path / "t.txt"
    target.write_text("old")

    def broken(temporary: Path) -> None:
        temporary.write_text("half")
        raise RuntimeError("stopped")

    with pytest.raises(RuntimeError):
        files.atomic_write(target, broken)
    assert target.read_text() == "old" and os.listdir(tmp_path) == ["t.txt"]

    def full_disk(source, destination):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(files.os, "replace", full_disk)
    with pytest.raises(OSError, match="No space left") as caught:
        files.atomic_write(target, lambda t: t.write_text("new"))
    assert caught.value.filename == str(target)
    assert target.read_text() == "old" and os.listdir(tmp_path) == ["t.txt"]


def _table(tmp_path: Path) -> Path:
    return write_table(pd.DataFrame({"x": [1]}), tmp_path / "w.parquet", {"a": 1})


def _csv(tmp_path: Path) -> Path:
    return tables.write_csv(pd.DataFrame({"x": [1]}), tmp_path / "w.csv", "s")


def _latex(tmp_path: Path) -> Path:
    return latex.write_latex_table(pd.DataFrame({"x": [1]}), tmp_path, "w")


def _unit(tmp_path: Path) -> Path:
    chunk = run_chunk(parse_map(ROOM, source="room.txt"), LearnerConfig(ep_rule=1), range(1), 1)
    return Cache(tmp_path).save("k", chunk, LearnerConfig(ep_rule=1))


def _family(tmp_path: Path) -> Path:
    spec = MapFamily(family="blocks", count=1, seed=0, walks=20, size=(8, 8), start=(1, 6),
                     goal=(6, 1))  # fmt: skip
    return write_family(spec, generate_maps(spec), tmp_path)[0]


@pytest.mark.parametrize("writer", [_table, _csv, _latex, _unit, _family])
def test_every_writer_replaces_its_file_only_by_a_rename(writer, tmp_path, monkeypatch):
    path = writer(tmp_path)
    before = path.read_bytes()
    monkeypatch.setattr(files.os, "replace", lambda *_: (_ for _ in ()).throw(OSError(5, "EIO")))
    with pytest.raises(OSError):
        writer(tmp_path)
    assert path.read_bytes() == before
    assert not [p for p in tmp_path.rglob("*") if p.name.endswith(files.TEMPORARY_SUFFIX)]


def test_a_table_that_fails_midway_leaves_the_old_table_and_its_record(tmp_path):
    path = _table(tmp_path)
    table, record = path.read_bytes(), record_path(path).read_text()

    def batches():
        yield pa.Table.from_pandas(pd.DataFrame({"x": [2]}))
        raise RuntimeError("the runner stopped")

    with pytest.raises(RuntimeError):
        write_tables(batches(), path, {"a": 2})
    assert path.read_bytes() == table and record_path(path).read_text() == record


# --- The run's random stream ------------------------------------------------------------------


def stream(root: int, run: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence(root, spawn_key=(run,)))


def test_run_i_draws_from_its_spawn_key_not_from_seed_arithmetic():
    for root, run in ((0, 0), (7, 3), (123, 40)):
        drawn = run_generator(root, run).random(5)
        assert np.array_equal(drawn, stream(root, run).random(5))
        unsafe = np.random.default_rng(np.random.SeedSequence(root + run)).random(5)
        assert not np.array_equal(drawn, unsafe)
    # seed + i arithmetic makes (root 1, run 0) and (root 0, run 1) one stream; spawn keys do not
    assert not np.array_equal(run_generator(1, 0).random(3), run_generator(0, 1).random(3))


def test_a_chunk_runs_each_seed_on_its_own_stream_whatever_the_chunking():
    grid = parse_map(ROOM, source="room.txt")
    learner = LearnerConfig(ep_rule=3, epsilon=0.3)
    chunk = run_chunk(grid, learner, range(2, 5), 6, root_seed=9)
    for row, run in enumerate(range(2, 5)):
        alone = run_fast(grid, learner, 6, stream(9, run), PAPER_RULES)
        assert np.array_equal(chunk.steps[row], alone.steps)
        assert chunk.route_length[row] == alone.route_length
    whole = run_chunk(grid, learner, range(0, 5), 6, root_seed=9)
    assert np.array_equal(whole.steps[2:], chunk.steps)


# --- Defaults that callers override ------------------------------------------------------------


def test_the_settling_plateau_reads_the_last_fifty_episodes_by_default():
    # 50 episodes of 12 steps, then 30 of 11 and 20 of 10: the mode of the last 50 is 11, of the
    # last 20 is 10, of all 100 is 12.
    steps = np.array([12] * 50 + [11] * 30 + [10] * 20)
    reached = np.ones_like(steps, dtype=bool)
    assert TAIL == 50
    assert final_plateau(steps, reached) == 11
    assert (final_plateau(steps, reached, tail=20), final_plateau(steps, reached, tail=100)) == (
        10,
        12,
    )
    assert settling_episode(steps, reached) == 1  # ceil(1.1 * 11) = 13: every episode passes
    assert settling_episode(steps, reached, tail=20) == 51  # ceil(1.1 * 10) = 11: the 12s fail


# --- The greedy route's tie rule ---------------------------------------------------------------


def test_the_greedy_route_breaks_ties_by_the_first_action_in_order():
    grid = parse_map("S.\n.G\n", source="square.txt")  # start (0, 1), goal (1, 0)
    q = np.zeros((grid.n_states, 4))
    q[grid.start_state] = [0, 5, 0, 5]  # down and right tie: down (1) comes first
    q[grid.state((0, 0))] = [0, 0, 0, 5]  # then right, into the goal
    q[grid.state((1, 1))] = [5, 0, 0, 0]  # right first would go here, then bump up: a loop
    assert greedy_route_length(grid, q) == 2
    assert _greedy_route_length(grid.next_state, q, grid.start_state, grid.goal_state) == 2
    assert runs.greedy_path(grid, q) == [(0, 1), (0, 0), (1, 0)]
    q[grid.start_state] = [0, 5, 0, 6]  # a larger value wins over the order
    assert greedy_route_length(grid, q) == -1
    assert _greedy_route_length(grid.next_state, q, grid.start_state, grid.goal_state) == -1


# --- Windows line ends --------------------------------------------------------------------------


def test_windows_line_ends_read_as_the_same_map(tmp_path):
    unix = tmp_path / "room.txt"
    unix.write_text(ROOM)
    windows = tmp_path / "windows" / "room.txt"
    windows.parent.mkdir()
    windows.write_bytes(ROOM.replace("\n", "\r\n").encode())
    a, b = load_map(unix), load_map(windows)
    assert (a.obstacles.tolist(), a.start, a.goal) == (b.obstacles.tolist(), b.start, b.goal)
    assert a.shortest_path == b.shortest_path
    learner = LearnerConfig()
    assert unit_key(a, learner, 0, 5) == unit_key(b, learner, 0, 5)  # the same cache units
    assert parse_map("S.\r\n.G", source="x").obstacles.shape == (2, 2)  # no final line end
    registry = """[[experiment]]
name = "x"
panels = [{ map = "room.txt", vary = { alpha = [0.5] } },
          { map = "windows/room.txt", vary = { alpha = [0.25] } }]
"""
    (experiment,) = read_registry(registry, "x.toml", tmp_path).values()  # one map, not two
    assert [c.grid.name for c in experiment.configurations] == ["room", "room"]


# --- The LaTeX caption ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("title", "caption"),
    [
        ("50% of runs & more", r"50\% of runs \& more"),
        ("two\nlines\n\nand a paragraph", "two lines and a paragraph"),
        ("$x_1$ {a} #3 ~ ^ \\", r"\$x\_1\$ \{a\} \#3 \textasciitilde{} \textasciicircum{} "
         r"\textbackslash{}"),
        ("α ≤ β", r"$\alpha$ $\leq$ $\beta$"),
    ],
)  # fmt: skip
def test_the_caption_is_escaped(title, caption):
    tex = latex.latex_table(pd.DataFrame({"x": [1]}), "t", title=title)
    assert rf"\caption{{{caption}}}" in tex.splitlines()
    assert latex.caption("my_table\nname") == "My table name"
