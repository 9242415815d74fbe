"""Seeded families of random solvable maps: separate blocks, or pockets and walls.

A family is declared as data (`MapFamily`, for example a TOML table) and generated
deterministically by rejection sampling. Map `k`, attempt `a` draws its layout from
``SeedSequence(seed, spawn_key=(k, a, 0))`` and runs its rule-only walks on one generator of
``SeedSequence(seed, spawn_key=(k, a, 1))``; map `k` is its first attempt that meets every
constraint, and a family that cannot meet them within `max_attempts` attempts is refused.
The walks thus come from the map's own streams, not from the run seeds a study will use.

Families (definitions in ``docs/map-families.md``):

- ``blocks``: filled rectangles, sides 2 to 5 cells, each at least one free cell (diagonals
  included) away from every other block and from the border: convex obstacles that never touch.
- ``pockets``: U shapes, L shapes, walls with a gap and corridors between parallel walls,
  anywhere but on the start or the goal, free to touch and overlap; a map needs at least one
  concave obstacle (a connected obstacle that is not a filled rectangle).

Every map of every family has all its free cells connected, L* within `shortest_path`, rules
alone (`rsrl.model.rules.PAPER_RULES`) that reach the goal within ``walk_cap_factor·L*`` steps in at
least a share `walk_success` of `walks` walks, and, when `walk_median` is given, a median walk
within that range of multiples of L*. The same spec gives the same maps with the same numpy.

A family written to a folder is content-addressed: its manifest records each map's SHA-256
(`map_digest`), and reopening it (`load_family`) verifies every map against it and compares
what is there with what the spec declares (its count, each map's index, name and file), so a
swapped, edited or missing map file, or an entry deleted from the manifest, is refused.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections import Counter, deque
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from rsrl.files import atomic_write
from rsrl.limits import NAME, InputError
from rsrl.model.grid import (
    BUNDLED_MAPS,
    GOAL,
    OBSTACLE,
    START,
    Cell,
    Grid,
    MapError,
    load_map,
    parse_map,
)
from rsrl.provenance import provenance

FAMILIES = ("blocks", "pockets")
DEFAULT_DENSITY = {"blocks": 0.12, "pockets": 0.12}
"""Obstacle shares of the bundled maps (map_a 13 %, map_b 12.6 %), rounded down."""
REQUIRED_KEYS = ("family", "count", "seed")
MANIFEST = "MANIFEST.json"
LAYOUT_STREAM, WALK_STREAM = 0, 1
WALK_BATCH = 100
PLACEMENT_TRIES = 200
"""Consecutive shapes that do not fit before an attempt gives up reaching the density."""
BLOCK_SIDES = (2, 5)
MAX_SIDE = 200
MAX_COUNT = 100_000
MAX_WALKS = 1_000_000
MAX_ATTEMPTS = 100_000
MAX_CAP_FACTOR = 10_000
"""Upper bounds that keep one family's work and files within reason."""


class MapGenerationError(InputError):
    """Bad generator parameters, or constraints no attempt met; `field` names the parameter."""

    def __init__(self, field: str, message: str) -> None:
        super().__init__(message, field)


@dataclass(frozen=True)
class MapFamily:
    """A family of random maps and the constraints each map meets; validated at construction.

    `size` is (width, height); `start` and `goal` are cells (x, y), origin lower-left. `density`
    is the obstacle share each map reaches (at least; by less than one more shape), by default
    the family's own. `shortest_path` is the allowed range of L*, by default any length;
    `walk_median`, if given, the allowed range of the median rule-only walk in multiples of L*
    (e.g. ``(2, 100)``: maps the rules handle badly). Map `k` is named ``FAMILY-sSEED-k`` (`k`
    with at least three digits).
    """

    family: str
    count: int
    seed: int
    name: str | None = None
    size: tuple[int, int] = (22, 22)
    start: Cell = (2, 21)
    goal: Cell = (21, 2)
    density: float | None = None
    shortest_path: tuple[int, int] | None = None
    walk_success: float = 0.95
    walks: int = 1000
    walk_cap_factor: int = 100
    walk_median: tuple[float, float] | None = None
    max_attempts: int = 1000

    def __post_init__(self) -> None:
        if self.family not in FAMILIES:
            raise MapGenerationError(
                "family", f"family = {self.family!r} is unknown; allowed: {', '.join(FAMILIES)}"
            )
        _whole("count", self.count, 1, MAX_COUNT)
        _whole("seed", self.seed, 0)
        name = f"{self.family}-s{self.seed}" if self.name is None else self.name
        if not isinstance(name, str) or not NAME.fullmatch(name):
            raise MapGenerationError(
                "name", f"name = {name!r} is not allowed; allowed: ASCII letters, digits, '_', "
                "'-' and '.', starting with a letter or digit, at most 64 characters",
            )  # fmt: skip
        width, height = _pair("size", self.size)
        if not (3 <= width <= MAX_SIDE and 3 <= height <= MAX_SIDE):
            raise MapGenerationError(
                "size", f"size = [{width}, {height}] is out of range; allowed: width and height "
                f"3..{MAX_SIDE}",
            )  # fmt: skip
        start, goal = (
            _cell("start", self.start, width, height),
            _cell("goal", self.goal, width, height),
        )
        if start == goal:
            raise MapGenerationError(
                "goal", f"goal = {list(goal)} is the start; allowed: another cell"
            )
        density = DEFAULT_DENSITY[self.family] if self.density is None else self.density
        _number("density", density)
        if not 0 <= density < 1:
            raise MapGenerationError(
                "density", f"density = {density} is out of range; allowed: 0 <= density < 1"
            )
        if self.family == "pockets" and density == 0:
            raise MapGenerationError(
                "density", "density = 0 leaves no room for a pocket; allowed: 0 < density < 1"
            )
        for field, value in (("name", name), ("size", (width, height)), ("start", start),
                             ("goal", goal), ("density", float(density))):  # fmt: skip
            object.__setattr__(self, field, value)
        object.__setattr__(self, "shortest_path", self._shortest_path_range())
        _number("walk_success", self.walk_success)
        if not 0 < self.walk_success <= 1:
            raise MapGenerationError(
                "walk_success",
                f"walk_success = {self.walk_success} is out of range; "
                "allowed: 0 < walk_success <= 1",
            )
        object.__setattr__(self, "walk_success", float(self.walk_success))
        _whole("walks", self.walks, 1, MAX_WALKS)
        _whole("walk_cap_factor", self.walk_cap_factor, 1, MAX_CAP_FACTOR)
        if self.walk_median is not None:
            object.__setattr__(self, "walk_median", self._walk_median_range())
        _whole("max_attempts", self.max_attempts, 1, MAX_ATTEMPTS)

    def _walk_median_range(self) -> tuple[float, float]:
        if not isinstance(self.walk_median, tuple | list) or len(self.walk_median) != 2:
            raise MapGenerationError(
                "walk_median", f"walk_median = {self.walk_median!r} is not a pair of numbers"
            )
        for value in self.walk_median:
            _number("walk_median", value)
        lo, hi = (float(v) for v in self.walk_median)
        if not 1 <= lo <= hi <= self.walk_cap_factor:
            raise MapGenerationError(
                "walk_median",
                f"walk_median = [{lo:g}, {hi:g}] is impossible; allowed: 1 <= lo <= hi <= "
                f"walk_cap_factor ({self.walk_cap_factor}), in multiples of L*",
            )
        return lo, hi

    def _shortest_path_range(self) -> tuple[int, int]:
        manhattan = abs(self.goal[0] - self.start[0]) + abs(self.goal[1] - self.start[1])
        longest = self.size[0] * self.size[1] - self.obstacle_target - 1
        if self.shortest_path is None:
            return manhattan, longest
        lo, hi = _pair("shortest_path", self.shortest_path)
        problem, allowed = None, f"{manhattan} <= lo <= hi <= {longest}"
        if lo > hi:
            problem = "lo > hi"
        elif lo < manhattan:
            problem = f"lo is below the Manhattan distance {manhattan} from start to goal"
        elif hi > longest:
            problem = (
                f"hi is above {longest}, one less than the most free cells a map of density "
                f"{self.density:g} has"
            )
        elif lo == hi and (lo - manhattan) % 2:
            problem = (
                f"every path from start to goal has the parity of their Manhattan distance "
                f"{manhattan} ({'odd' if manhattan % 2 else 'even'})"
            )
        elif self.family == "blocks" and lo > manhattan and self._border_route() == manhattan:
            problem = (
                f"blocks leave the border free, and along it start and goal are {manhattan} "
                f"steps apart, so L* is always {manhattan}"
            )
            allowed = f"lo = {manhattan}"
        if problem is not None:
            raise MapGenerationError(
                "shortest_path",
                f"shortest_path = [{lo}, {hi}] is impossible: {problem}; allowed: {allowed}",
            )
        return lo, hi

    def _border_route(self) -> int | None:
        """Steps from start to goal along the border, where no block goes; None if off it."""
        width, height = self.size
        interior = np.zeros((height, width), dtype=bool)
        interior[1:-1, 1:-1] = True
        if interior[self.start[1], self.start[0]] or interior[self.goal[1], self.goal[0]]:
            return None
        return Grid("border", interior, self.start, self.goal, text="").shortest_path

    @property
    def obstacle_target(self) -> int:
        """Obstacle cells each map has at least: ``ceil(density · width · height)``."""
        return math.ceil(self.density * self.size[0] * self.size[1])

    def map_name(self, index: int) -> str:
        """The name (and file stem) of map `index`, e.g. ``blocks-s1-007``."""
        digits = max(3, len(str(self.count - 1)))
        return f"{self.family}-s{self.seed}-{index:0{digits}d}"

    def to_mapping(self) -> dict[str, Any]:
        """The parameters as a TOML- and JSON-ready table (None left out), for `from_mapping`."""
        return {
            f.name: list(value) if isinstance(value, tuple) else value
            for f in fields(self)
            if (value := getattr(self, f.name)) is not None
        }

    @classmethod
    def from_mapping(cls, table: Mapping[str, Any], source: str) -> MapFamily:
        """A family from a table (e.g. ``[[map_family]]`` in TOML); errors name `source`."""
        where = f"{source}: map_family"
        if not isinstance(table, Mapping):
            raise MapGenerationError("map_family", f"{where} is not a table")
        if isinstance(table.get("name"), str):
            where = f"{where} {table['name']!r}"
        allowed = [f.name for f in fields(cls)]
        for key in table:
            if key not in allowed:
                raise MapGenerationError(
                    str(key), f"{where}: unknown key {key!r}; allowed: {', '.join(allowed)}"
                )
        for key in REQUIRED_KEYS:
            if key not in table:
                raise MapGenerationError(
                    key, f"{where}: missing key {key!r}; required: {', '.join(REQUIRED_KEYS)}"
                )
        given = {k: tuple(v) if isinstance(v, list) else v for k, v in table.items()}
        try:
            return cls(**given)
        except MapGenerationError as error:
            raise MapGenerationError(error.field, f"{where}: {error}") from None


def _whole(field: str, value: Any, minimum: int, maximum: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise MapGenerationError(field, f"{field} = {value!r} is not a whole number")
    if value < minimum or (maximum is not None and value > maximum):
        allowed = (
            f"{field} >= {minimum}" if maximum is None else f"{minimum} <= {field} <= {maximum}"
        )
        raise MapGenerationError(field, f"{field} = {value} is out of range; allowed: {allowed}")
    return value


def _number(field: str, value: Any) -> None:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise MapGenerationError(field, f"{field} = {value!r} is not a finite number")


def _pair(field: str, value: Any) -> tuple[int, int]:
    if not isinstance(value, tuple | list) or len(value) != 2:
        raise MapGenerationError(field, f"{field} = {value!r} is not a pair of whole numbers")
    for item in value:
        _whole(field, item, -(2**63))
    return int(value[0]), int(value[1])


def _cell(field: str, value: Any, width: int, height: int) -> Cell:
    x, y = _pair(field, value)
    if not (0 <= x < width and 0 <= y < height):
        raise MapGenerationError(
            field, f"{field} = [{x}, {y}] is outside the grid; allowed: x 0..{width - 1}, "
            f"y 0..{height - 1}",
        )  # fmt: skip
    return x, y


@dataclass(frozen=True, eq=False)
class GeneratedMap:
    """One map of a family, with the attempt that produced it and its rule-walk statistics."""

    grid: Grid
    index: int
    attempt: int
    walks: int
    walk_cap: int
    walk_success: float
    walk_median: float

    def describe(self) -> str:
        """One line: name, L* and how the rules alone fare."""
        l_star = self.grid.shortest_path
        return (
            f"{self.grid.name}: L* {l_star}; rules alone over {self.walks} walks: "
            f"{self.walk_success:.1%} within {self.walk_cap // l_star}·L*, median "
            f"{self.walk_median:g} steps ({self.walk_median / l_star:.2f}·L*)"
        )


def generate(spec: MapFamily) -> list[Grid]:
    """The family's maps, in index order; the same spec always gives the same maps."""
    return [generated.grid for generated in generate_maps(spec)]


def generate_maps(spec: MapFamily) -> list[GeneratedMap]:
    """The family's maps with their statistics; `MapGenerationError` when one cannot be made."""
    return [_generate_map(spec, index) for index in range(spec.count)]


def _stream(spec: MapFamily, index: int, attempt: int, purpose: int) -> np.random.Generator:
    return np.random.default_rng(
        np.random.SeedSequence(spec.seed, spawn_key=(index, attempt, purpose))
    )


def _generate_map(spec: MapFamily, index: int) -> GeneratedMap:
    rejected: Counter[str] = Counter()
    lo, hi = spec.shortest_path
    for attempt in range(spec.max_attempts):
        obstacles = LAYOUTS[spec.family](spec, _stream(spec, index, attempt, LAYOUT_STREAM))
        if obstacles is None:
            rejected["density not reached"] += 1
            continue
        if not free_cells_connected(obstacles, spec.start):
            rejected["free cells not connected"] += 1
            continue
        if spec.family == "pockets" and all(
            is_filled_rectangle(c) for c in obstacle_components(obstacles)
        ):
            rejected["no concave obstacle"] += 1
            continue
        name = spec.map_name(index)
        grid = parse_map(map_text(obstacles, spec.start, spec.goal), source=name, name=name)
        if not lo <= grid.shortest_path <= hi:
            rejected["L* out of range"] += 1
            continue
        cap = spec.walk_cap_factor * grid.shortest_path
        lengths = _walk_lengths(spec, grid, _stream(spec, index, attempt, WALK_STREAM), cap)
        if lengths is None:
            rejected["rule walks too rarely reach the goal"] += 1
            continue
        success, median = float(np.mean(lengths <= cap)), float(np.median(lengths))
        if spec.walk_median is not None and not (
            spec.walk_median[0] <= median / grid.shortest_path <= spec.walk_median[1]
        ):
            rejected["median rule walk out of range"] += 1
            continue
        return GeneratedMap(grid, index, attempt, spec.walks, cap, success, median)
    reasons = ", ".join(f"{n} {reason}" for reason, n in rejected.most_common())
    raise MapGenerationError(
        "max_attempts",
        f"map_family {spec.name!r}: map {index} met the constraints in none of "
        f"{spec.max_attempts} attempts ({reasons}); widen shortest_path, lower density or "
        "walk_success, or raise max_attempts",
    )


def _walk_lengths(
    spec: MapFamily, grid: Grid, rng: np.random.Generator, cap: int
) -> np.ndarray | None:
    """Steps of the map's rule-only walks, or None once too many have missed the cap.

    Batches continue one generator, so the lengths are those of a single call for all walks;
    stopping early only saves the walks of a map that is rejected anyway.
    """
    from rsrl.model.engine import rule_walk_lengths  # numba, once maps are generated

    batches, failures = [], 0
    for first in range(0, spec.walks, WALK_BATCH):
        batch = rule_walk_lengths(grid, rng, min(WALK_BATCH, spec.walks - first), max_steps=cap)
        failures += int(np.count_nonzero(batch > cap))
        if (spec.walks - failures) / spec.walks < spec.walk_success:
            return None
        batches.append(batch)
    return np.concatenate(batches)


def _blocks_layout(spec: MapFamily, rng: np.random.Generator) -> np.ndarray | None:
    """Rectangles placed at random until the density is reached, none touching another."""
    width, height = spec.size
    obstacles = np.zeros((height, width), dtype=bool)
    reserved = np.zeros_like(obstacles)  # cells a new block may not cover
    for x, y in (spec.start, spec.goal):
        reserved[y, x] = True
    lo, hi = BLOCK_SIDES
    placed, failures = 0, 0
    while placed < spec.obstacle_target:
        w = int(rng.integers(min(lo, width - 2), min(hi, width - 2) + 1))
        h = int(rng.integers(min(lo, height - 2), min(hi, height - 2) + 1))
        x0 = int(rng.integers(1, width - w))
        y0 = int(rng.integers(1, height - h))
        if reserved[y0 : y0 + h, x0 : x0 + w].any():
            failures += 1
            if failures >= PLACEMENT_TRIES:
                return None
            continue
        obstacles[y0 : y0 + h, x0 : x0 + w] = True
        reserved[y0 - 1 : y0 + h + 1, x0 - 1 : x0 + w + 1] = True
        placed, failures = placed + w * h, 0
    return obstacles


def _u_shape(rng: np.random.Generator) -> np.ndarray:
    width, depth = int(rng.integers(4, 9)), int(rng.integers(3, 8))
    shape = np.zeros((depth, width), dtype=bool)
    shape[0, :] = shape[:, 0] = shape[:, -1] = True
    return shape


def _l_shape(rng: np.random.Generator) -> np.ndarray:
    across, up = int(rng.integers(4, 10)), int(rng.integers(4, 10))
    shape = np.zeros((up, across), dtype=bool)
    shape[0, :] = shape[:, 0] = True
    return shape


def _wall_with_gap(rng: np.random.Generator) -> np.ndarray:
    length, gap = int(rng.integers(8, 17)), int(rng.integers(1, 3))
    shape = np.ones((1, length), dtype=bool)
    at = int(rng.integers(2, length - gap - 1))
    shape[0, at : at + gap] = False
    return shape


def _corridor(rng: np.random.Generator) -> np.ndarray:
    length, gap = int(rng.integers(6, 13)), int(rng.integers(1, 3))
    shape = np.zeros((gap + 2, length), dtype=bool)
    shape[0, :] = shape[-1, :] = True
    return shape


POCKET_SHAPES: tuple[Callable[[np.random.Generator], np.ndarray], ...] = (
    _u_shape, _l_shape, _wall_with_gap, _corridor,
)  # fmt: skip
POCKET_WEIGHTS = (0.4, 0.3, 0.15, 0.15)
"""How often each shape is drawn: mostly the concave ones, U and L."""


def _pockets_layout(spec: MapFamily, rng: np.random.Generator) -> np.ndarray | None:
    """Shapes of `POCKET_SHAPES`, each turned a random quarter, until the density is reached."""
    width, height = spec.size
    obstacles = np.zeros((height, width), dtype=bool)
    protected = np.zeros_like(obstacles)
    for x, y in (spec.start, spec.goal):
        protected[y, x] = True
    failures = 0
    while int(obstacles.sum()) < spec.obstacle_target:
        shape = POCKET_SHAPES[int(rng.choice(len(POCKET_SHAPES), p=POCKET_WEIGHTS))](rng)
        shape = np.rot90(shape, int(rng.integers(4)))
        h, w = shape.shape
        if h > height or w > width:
            failures += 1
        else:
            x0, y0 = int(rng.integers(0, width - w + 1)), int(rng.integers(0, height - h + 1))
            window = (slice(y0, y0 + h), slice(x0, x0 + w))
            adds = shape & ~obstacles[window]
            if adds.any() and not (shape & protected[window]).any():
                obstacles[window] |= shape
                failures = 0
                continue
            failures += 1
        if failures >= PLACEMENT_TRIES:
            return None
    return obstacles


LAYOUTS: dict[str, Callable[[MapFamily, np.random.Generator], np.ndarray | None]] = {
    "blocks": _blocks_layout,
    "pockets": _pockets_layout,
}


def obstacle_components(obstacles: np.ndarray, diagonal: bool = False) -> list[list[Cell]]:
    """Connected groups of obstacle cells (x, y), through edges, or also corners if `diagonal`."""
    height, width = obstacles.shape
    steps = [(0, 1), (0, -1), (-1, 0), (1, 0)]
    if diagonal:
        steps += [(-1, -1), (-1, 1), (1, -1), (1, 1)]
    seen = np.zeros_like(obstacles, dtype=bool)
    components = []
    for y, x in zip(*np.nonzero(obstacles), strict=True):
        if seen[y, x]:
            continue
        seen[y, x] = True
        component, queue = [], deque([(int(x), int(y))])
        while queue:
            cx, cy = queue.popleft()
            component.append((cx, cy))
            for dx, dy in steps:
                nx, ny = cx + dx, cy + dy
                if 0 <= nx < width and 0 <= ny < height and obstacles[ny, nx] and not seen[ny, nx]:
                    seen[ny, nx] = True
                    queue.append((nx, ny))
        components.append(component)
    return components


def is_filled_rectangle(cells: Sequence[Cell]) -> bool:
    """True when distinct `cells` fill their bounding box exactly (a convex grid obstacle)."""
    xs, ys = [x for x, _ in cells], [y for _, y in cells]
    return len(cells) == (max(xs) - min(xs) + 1) * (max(ys) - min(ys) + 1)


def free_cells_connected(obstacles: np.ndarray, start: Cell) -> bool:
    """True when every free cell can be reached from `start` (no sealed-off free space)."""
    height, width = obstacles.shape
    seen = obstacles.copy()
    seen[start[1], start[0]] = True
    queue, reached = deque([start]), 1
    while queue:
        x, y = queue.popleft()
        for nx, ny in ((x, y + 1), (x, y - 1), (x - 1, y), (x + 1, y)):
            if 0 <= nx < width and 0 <= ny < height and not seen[ny, nx]:
                seen[ny, nx] = True
                reached += 1
                queue.append((nx, ny))
    return reached == obstacles.size - int(obstacles.sum())


def map_text(obstacles: np.ndarray, start: Cell, goal: Cell) -> str:
    """Map-file text of a layout: top row first, ``.`` ``#`` ``S`` ``G``."""
    height, width = obstacles.shape
    rows = [[OBSTACLE if obstacles[y, x] else "." for x in range(width)] for y in range(height)]
    rows[start[1]][start[0]] = START
    rows[goal[1]][goal[0]] = GOAL
    return "".join("".join(row) + "\n" for row in reversed(rows))


def write_maps(grids: Sequence[Grid], out: Path) -> list[Path]:
    """Each grid as ``out/<name>.txt``, an ordinary map file that `load_map` reads back."""
    for grid in grids:
        if not NAME.fullmatch(grid.name) or grid.name in BUNDLED_MAPS:
            raise MapGenerationError(
                "name", f"map name {grid.name!r} cannot be a map file name; allowed: a plain "
                f"name other than {', '.join(BUNDLED_MAPS)}",
            )  # fmt: skip
    return [
        atomic_write(Path(out) / f"{grid.name}.txt", lambda t, g=grid: t.write_text(g.text))
        for grid in grids
    ]


def map_digest(text: str) -> str:
    """The content hash of a map's text: SHA-256 of its UTF-8 bytes, line ends read as ``\n``
    (a checkout that turned them into ``\r\n`` holds the same map)."""
    return hashlib.sha256(text.replace("\r\n", "\n").encode("utf-8")).hexdigest()


def write_family(spec: MapFamily, maps: Sequence[GeneratedMap], out: Path) -> list[Path]:
    """The maps' files, then ``out/MANIFEST.json``: the spec, the streams and each map's
    figures and content hash."""
    paths = write_maps([m.grid for m in maps], out)
    manifest = {
        "spec": spec.to_mapping(),
        "streams": {
            "layout": f"SeedSequence({spec.seed}, spawn_key=(index, attempt, {LAYOUT_STREAM}))",
            "walks": f"SeedSequence({spec.seed}, spawn_key=(index, attempt, {WALK_STREAM})), "
            "one generator for all walks of a map",
        },
        "provenance": provenance(),
        "maps": [
            {
                "index": m.index, "name": m.grid.name, "file": path.name,
                "sha256": map_digest(m.grid.text), "attempt": m.attempt,
                "shortest_path": m.grid.shortest_path,
                "obstacle_share": float(m.grid.obstacles.mean()), "walks": m.walks,
                "walk_cap": m.walk_cap, "walk_success": m.walk_success,
                "walk_median": m.walk_median,
            }
            for m, path in zip(maps, paths, strict=True)
        ],
    }  # fmt: skip
    text = json.dumps(manifest, indent=2) + "\n"
    manifest_path = atomic_write(Path(out) / MANIFEST, lambda t: t.write_text(text))
    return [*paths, manifest_path]


def load_family(folder: Path) -> tuple[MapFamily, list[Grid]]:
    """Reopen a family written by `write_family`: its spec and its maps, each verified.

    The manifest must list the `count` maps its spec declares, map k as entry k with the
    name and file of `MapFamily.map_name`; each file must hold the text of its recorded hash
    and the L* recorded for it. Anything else is a `MapGenerationError` naming the file.
    """
    path = Path(folder) / MANIFEST
    try:
        manifest = json.loads(path.read_text(encoding="utf-8"))
        entries = manifest["maps"]
        spec = MapFamily.from_mapping(manifest["spec"], str(path))
        if not isinstance(entries, list) or not all(isinstance(e, dict) for e in entries):
            raise TypeError("'maps' is not a list of tables")
    except OSError as error:
        raise MapGenerationError("manifest", f"{path}: cannot read ({error.strerror})") from None
    except (ValueError, KeyError, TypeError) as error:
        if isinstance(error, MapGenerationError):
            raise
        raise MapGenerationError(
            "manifest", f"{path}: not a map-family manifest ({error})"
        ) from None
    if len(entries) != spec.count:
        raise MapGenerationError(
            "manifest", f"{path}: lists {len(entries)} maps where the family declares count = "
            f"{spec.count}; remove the folder to generate the family again",
        )  # fmt: skip
    return spec, [_verified_map(path, spec, index, entry) for index, entry in enumerate(entries)]


def _verified_map(manifest: Path, spec: MapFamily, index: int, entry: dict[str, Any]) -> Grid:
    """Map `index` of a family's folder, once proven to be the map its manifest entry records."""
    name = spec.map_name(index)
    expected = {"index": index, "name": name, "file": f"{name}.txt"}
    held = {key: entry.get(key) for key in expected}
    if held != expected:
        raise MapGenerationError(
            "manifest", f"{manifest}: entry {index} is {held}, not {expected}: the manifest was "
            "changed; remove the folder to generate the family again",
        )  # fmt: skip
    file = manifest.parent / expected["file"]
    try:
        grid = load_map(file)
    except MapError as error:
        raise MapGenerationError("manifest", f"{manifest}: {error}") from None
    if "sha256" not in entry:
        raise MapGenerationError(
            "manifest", f"{manifest}: entry {index} records no sha256 (written by an older "
            "rsrl); remove the folder to generate the family again",
        )  # fmt: skip
    if map_digest(grid.text) != entry["sha256"]:
        raise MapGenerationError(
            "manifest", f"{file}: its text is not that of map {name} (sha256 "
            f"{str(entry['sha256'])[:16]}... in {manifest.name}): the file was changed, swapped "
            "or replaced; remove the folder to generate the family again",
        )  # fmt: skip
    if grid.shortest_path != entry.get("shortest_path"):
        raise MapGenerationError(
            "manifest", f"{manifest}: {file.name} has L* {grid.shortest_path}, the manifest "
            f"{entry.get('shortest_path')}; the file was changed",
        )  # fmt: skip
    return grid
