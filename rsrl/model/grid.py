"""Grid maps: parse and validate map text, shortest paths, the frozen `Grid` object.

A map file is ASCII, one text line per grid row, **top row first** (the file looks like the
picture): ``.`` free, ``#`` obstacle, ``S`` start, ``G`` goal. Coordinates have their origin at
the lower-left cell, ``x`` to the right and ``y`` upwards, both 0-based, so file line 1 is
``y = height - 1`` and column 1 is ``x = 0``. Cells outside the grid count as obstacles.

States are numbered ``s = y * width + x``. Actions are ``0 up (y+1)``, ``1 down (y-1)``,
``2 left (x-1)``, ``3 right (x+1)``.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING

from rsrl.limits import InputError, read_text

if TYPE_CHECKING:
    # numpy is imported where a grid is built: the command line's `--help` and `--version`
    # read `BUNDLED_MAPS` and start without it.
    import numpy as np

ACTIONS = ("up", "down", "left", "right")
ACTION_DELTAS = ((0, 1), (0, -1), (-1, 0), (1, 0))
MAPS_FOLDER = resources.files("rsrl.model").joinpath("maps")
"""The maps that ship with the package, one `NAME.txt` each (the paper's two stand-ins)."""
BUNDLED_MAPS = tuple(
    sorted(entry.name[:-4] for entry in MAPS_FOLDER.iterdir() if entry.name.endswith(".txt"))
)
"""The names of the bundled maps, read off their folder."""
FREE, OBSTACLE, START, GOAL = ".", "#", "S", "G"
ALLOWED_CELLS = (FREE, OBSTACLE, START, GOAL)

Cell = tuple[int, int]


class MapError(InputError):
    """A map that cannot be used; the message names the file, line and column."""


@dataclass(frozen=True, eq=False)
class Grid:
    """A validated, immutable grid map with the tables the learners need.

    `obstacles[y, x]` is True for obstacle cells. `next_state[s, a]` is the state after action
    `a` in state `s` (the same state when the move is blocked), `blocked_count[s]` the number of
    the four neighbours of `s` that are obstacles or outside the grid, and `shortest_path` the
    length in steps of a shortest start-to-goal path (L*).
    """

    name: str
    obstacles: np.ndarray
    start: Cell
    goal: Cell
    text: str
    next_state: np.ndarray = field(init=False, repr=False)
    blocked_count: np.ndarray = field(init=False, repr=False)
    shortest_path: int = field(init=False)

    def __post_init__(self) -> None:
        import numpy as np

        obstacles = np.array(self.obstacles, dtype=bool)
        obstacles.setflags(write=False)
        object.__setattr__(self, "obstacles", obstacles)
        next_state, blocked_count = _transition_tables(obstacles)
        object.__setattr__(self, "next_state", next_state)
        object.__setattr__(self, "blocked_count", blocked_count)
        path = shortest_path(self)
        if path is None:
            raise MapError(f"{self.name}: goal {self.goal} is unreachable from start {self.start}")
        object.__setattr__(self, "shortest_path", len(path) - 1)

    @property
    def height(self) -> int:
        return self.obstacles.shape[0]

    @property
    def width(self) -> int:
        return self.obstacles.shape[1]

    @property
    def n_states(self) -> int:
        return self.width * self.height

    @property
    def start_state(self) -> int:
        return self.state(self.start)

    @property
    def goal_state(self) -> int:
        return self.state(self.goal)

    def state(self, cell: Cell) -> int:
        """State number of cell `(x, y)`."""
        x, y = cell
        return y * self.width + x

    def cell(self, state: int) -> Cell:
        """Cell `(x, y)` of a state number."""
        return state % self.width, state // self.width

    def is_free(self, cell: Cell) -> bool:
        """True when `(x, y)` lies inside the grid and is not an obstacle."""
        x, y = cell
        return 0 <= x < self.width and 0 <= y < self.height and not self.obstacles[y, x]

    def free_actions(self, state: int) -> list[int]:
        """Actions, in action order, whose move from `state` is not blocked."""
        return [a for a in range(4) if self.next_state[state, a] != state]


def _transition_tables(obstacles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per state and action, the state a move leads to (itself when the target cell is an
    obstacle or off the grid), and per state the number of such blocked moves."""
    import numpy as np

    height, width = obstacles.shape
    ys, xs = np.divmod(np.arange(height * width), width)
    next_state = np.empty((height * width, 4), dtype=np.int64)
    for a, (dx, dy) in enumerate(ACTION_DELTAS):
        nx, ny = xs + dx, ys + dy
        free = (nx >= 0) & (nx < width) & (ny >= 0) & (ny < height)
        free[free] = ~obstacles[ny[free], nx[free]]
        next_state[:, a] = np.where(free, ny * width + nx, ys * width + xs)
    blocked_count = (next_state == np.arange(height * width)[:, None]).sum(axis=1)
    next_state.setflags(write=False)
    blocked_count.setflags(write=False)
    return next_state, blocked_count.astype(np.int64)


def shortest_path(grid: Grid, source: Cell | None = None) -> list[Cell] | None:
    """A shortest path from `source` (default the start) to the goal by BFS, or None.

    Neighbours are expanded in action order, so the path returned is deterministic.
    """
    begin = grid.state(source if source is not None else grid.start)
    goal = grid.goal_state
    moves = grid.next_state.tolist()
    parent = {begin: begin}
    queue = deque([begin])
    while queue:
        s = queue.popleft()
        if s == goal:
            path = [s]
            while path[-1] != begin:
                path.append(parent[path[-1]])
            return [grid.cell(p) for p in reversed(path)]
        for t in moves[s]:
            if t not in parent:
                parent[t] = s
                queue.append(t)
    return None


def parse_map(
    text: str,
    source: str = "<map>",
    start: Cell | None = None,
    goal: Cell | None = None,
    name: str | None = None,
) -> Grid:
    """Parse and validate map text; `start`/`goal` given explicitly override `S`/`G`.

    Raises `MapError` naming `source`, line and column for ragged rows, unknown characters,
    missing or repeated `S`/`G`, a start or goal on an obstacle or outside the grid, an
    unreachable goal or an empty map.
    """
    lines = [line.removesuffix("\r") for line in text.split("\n")]
    while lines and not lines[-1]:
        lines.pop()
    if not lines:
        raise MapError(f"{source}:1:1: empty map; expected rows of {' '.join(ALLOWED_CELLS)}")
    if not lines[0]:
        raise MapError(f"{source}:1:1: empty first row; a map starts with its top row")
    import numpy as np

    height, width = len(lines), len(lines[0])
    obstacles = np.zeros((height, width), dtype=bool)
    marks: dict[str, tuple[Cell, int, int]] = {}
    for row, line in enumerate(lines):
        lineno = row + 1
        if len(line) != width:
            column = min(len(line), width) + 1
            raise MapError(
                f"{source}:{lineno}:{column}: row has {len(line)} cells, expected {width} "
                "(the width of the first row)"
            )
        y = height - 1 - row
        for x, char in enumerate(line):
            if char not in ALLOWED_CELLS:
                raise MapError(
                    f"{source}:{lineno}:{x + 1}: unknown character {char!r}; "
                    f"allowed: {' '.join(ALLOWED_CELLS)}"
                )
            if char == OBSTACLE:
                obstacles[y, x] = True
            elif char in (START, GOAL):
                if char in marks:
                    _, first_line, first_col = marks[char]
                    raise MapError(
                        f"{source}:{lineno}:{x + 1}: second {char!r}; "
                        f"the first is at line {first_line}, column {first_col}"
                    )
                marks[char] = ((x, y), lineno, x + 1)
    start = _endpoint(source, "start", START, start, marks, obstacles)
    goal = _endpoint(source, "goal", GOAL, goal, marks, obstacles)
    if start == goal:
        raise MapError(f"{source}:{_position(start, height)}: start and goal are the same cell")
    grid_name = name if name is not None else Path(source).stem
    try:
        return Grid(name=grid_name, obstacles=obstacles, start=start, goal=goal, text=text)
    except MapError:
        raise MapError(
            f"{source}:{_position(goal, height)}: goal {goal} is unreachable from start {start}"
        ) from None


def _position(cell: Cell, height: int) -> str:
    x, y = cell
    return f"{height - y}:{x + 1}"


def _endpoint(
    source: str,
    role: str,
    char: str,
    given: Cell | None,
    marks: dict[str, tuple[Cell, int, int]],
    obstacles: np.ndarray,
) -> Cell:
    height, width = obstacles.shape
    if given is None:
        if char not in marks:
            raise MapError(f"{source}:1:1: no {role} {char!r} in the map and none given")
        return marks[char][0]
    x, y = (int(v) for v in given)
    if not (0 <= x < width and 0 <= y < height):
        raise MapError(
            f"{source}: {role} ({x}, {y}) is outside the grid; allowed x 0..{width - 1}, "
            f"y 0..{height - 1}"
        )
    if obstacles[y, x]:
        raise MapError(f"{source}:{_position((x, y), height)}: {role} ({x}, {y}) is an obstacle")
    return x, y


def load_map(spec: str | Path, start: Cell | None = None, goal: Cell | None = None) -> Grid:
    """A bundled map by name (`map_a`, `map_b`) or a user's map file by path."""
    if str(spec) in BUNDLED_MAPS:
        name = str(spec)
        text = MAPS_FOLDER.joinpath(f"{name}.txt").read_text()
        return parse_map(text, source=f"{name}.txt", start=start, goal=goal, name=name)
    path = Path(spec)
    if not path.exists():
        raise MapError(f"{path}: no such map file; give a path or one of {', '.join(BUNDLED_MAPS)}")
    if path.stem in BUNDLED_MAPS:
        raise MapError(
            f"{path}: a map file may not be named like a bundled map ({', '.join(BUNDLED_MAPS)}); "
            "rename it"
        )
    try:
        text = read_text(path, "map file")
    except InputError as error:
        raise MapError(str(error)) from None
    return parse_map(text, source=str(path), start=start, goal=goal)
