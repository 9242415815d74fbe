"""The figures behind rsrl's limits: prints them, asserts nothing (`make bench`).

1. Peak memory per episode row while `rsrl run` writes a table from cached units (loading and
   joining the units, building the Arrow columns, encoding parquet, hashing the file): each size
   runs in a fresh process whose units were cached beforehand, and the peak resident memory
   (`ru_maxrss`) above the same process after its imports is divided by the rows. The slope
   between the two largest sizes is the figure behind `rsrl.limits.PEAK_BYTES_PER_ROW`.
2. Building a sweep of N configurations from an experiments file (N = 10 000 and 40 000):
   time per configuration should not grow with N.

Pass `--quick` for smaller sizes.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from pathlib import Path

from rsrl.limits import PEAK_BYTES_PER_ROW

MEASURE = """
import resource, sys
from pathlib import Path
import numpy as np
from rsrl.execution.registry import select
from rsrl.paper import STUDY
from rsrl.execution.runner import Settings, run_experiments, plan, CACHE_FOLDER
from rsrl.execution.cache import Cache
from rsrl.execution.runs import Chunk

out, seeds, episodes, phase = Path(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
experiments = select(STUDY.registry([out / "one.toml"]), ["one"])
settings = Settings(seeds=seeds, episodes=episodes, root_seed=0, jobs=1, out=out, progress=False)
if phase == "fill":  # cache every unit with synthetic outcomes of the right shape
    cache = Cache(out / CACHE_FOLDER)
    rng = np.random.default_rng(np.random.SeedSequence(0))
    for unit in plan(experiments[0].configurations, settings):
        shape = (len(unit.seeds), unit.learner.ep_rule + episodes)
        chunk = Chunk(unit.seeds, rng.integers(1, 500, shape), rng.random(shape) * 1000,
                      rng.random(shape) < 0.9, rng.random(shape) < 0.1)
        cache.save(unit.key, chunk, unit.learner)
    sys.exit()
before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
run_experiments(experiments, settings)
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
print(before, peak)
"""
ONE = '[[experiment]]\nname = "one"\npanels = [{ map = "map_a", set = { ep_rule = 0 } }]\n'


def peak_bytes(rows: int) -> tuple[int, int]:
    """(rows, peak bytes above the baseline) of writing one table of about `rows` rows."""
    episodes = 1000
    seeds = max(rows // episodes, 1)
    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder)
        (out / "one.toml").write_text(ONE)
        for phase in ("fill", "write"):
            done = subprocess.run(
                [sys.executable, "-c", MEASURE, str(out), str(seeds), str(episodes), phase],
                capture_output=True, text=True, check=True,
            )  # fmt: skip
        before, peak = (int(v) for v in done.stdout.split())
    return seeds * episodes, peak - before


def sweep_seconds(n: int) -> float:
    """Seconds to read an experiments file of `n` configurations."""
    from rsrl.paper import STUDY

    alphas = [round(0.0001 * (i + 1), 6) for i in range(n // 4)]
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "sweep.toml"
        path.write_text(
            '[[experiment]]\nname = "big"\npanels = [{ map = "map_a", vary = { alpha = '
            f"{alphas}, epsilon = [0.0, 0.1, 0.2, 0.3] }} }}]\n"
        )
        start = time.perf_counter()
        STUDY.registry([path])
        return time.perf_counter() - start


def main() -> None:
    quick = "--quick" in sys.argv
    sizes = (250_000, 1_000_000) if quick else (1_000_000, 4_000_000, 16_000_000)
    print("peak memory while writing one table from cached units:")
    measured = [peak_bytes(rows) for rows in sizes]
    for rows, extra in measured:
        print(
            f"  {rows:>12,} rows: {extra / 1e6:8.1f} MB above baseline, {extra / rows:6.1f} B/row"
        )
    (r1, b1), (r2, b2) = measured[-2:]
    print(f"  slope {(b2 - b1) / (r2 - r1):.1f} bytes per row (limit uses {PEAK_BYTES_PER_ROW})")
    print("building a sweep from an experiments file:")
    for n in (10_000, 40_000) if not quick else (2_500, 10_000):
        seconds = sweep_seconds(n)
        print(f"  {n:>6,} configurations: {seconds:6.2f} s ({seconds / n * 1e6:5.1f} µs each)")


if __name__ == "__main__":
    main()
