"""Map-family generation time: prints figures, asserts nothing.

For each family, 40 maps of 22×22 with 1000 rule-only walks each (the defaults), after one
warm-up map so that compiled code is loaded: wall time, rejected attempts, and the spread of
L* and of the median rule walk (in multiples of L*) over the maps, beside the bundled maps'.
"""

from __future__ import annotations

import time

import numpy as np

from rsrl.model.families import MapFamily, generate_maps
from rsrl.model.grid import load_map
from rsrl.model.mapstats import walk_statistics

FAMILIES = {
    "blocks, L* 38..50": {"family": "blocks", "shortest_path": (38, 50)},
    "pockets, L* 38..50": {"family": "pockets", "shortest_path": (38, 50)},
    "pockets, median walk >= 3·L*": {"family": "pockets", "walk_median": (3, 100)},
}
COUNT, SEED = 40, 1


def main() -> None:
    generate_maps(MapFamily("pockets", count=1, seed=0))  # warm-up: compiled walks
    for label, parameters in FAMILIES.items():
        spec = MapFamily(count=COUNT, seed=SEED, **parameters)
        start = time.perf_counter()
        maps = generate_maps(spec)
        seconds = time.perf_counter() - start
        l_stars = np.array([m.grid.shortest_path for m in maps])
        medians = np.array([m.walk_median / m.grid.shortest_path for m in maps])
        rejected = sum(m.attempt for m in maps)
        print(
            f"{label}: {COUNT} maps in {seconds:.2f} s ({seconds / COUNT * 1000:.0f} ms a map), "
            f"{rejected} rejected attempts; L* {l_stars.min()}..{l_stars.max()} "
            f"(median {np.median(l_stars):g}); median walk {medians.min():.2f}..{medians.max():.2f}"
            f"·L* (median {np.median(medians):.2f}·L*)"
        )
    for name in ("map_a", "map_b"):
        stats = walk_statistics(load_map(name))
        ratio = stats.median / stats.shortest_path
        print(f"{name}: L* {stats.shortest_path}, median walk {ratio:.2f}·L*")


if __name__ == "__main__":
    main()
