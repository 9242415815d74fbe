"""Engine speed and memory: prints figures, asserts nothing (run with `make bench`).

1. Marginal rate of the fast engine, one job: (steps of a large workload - steps of a small
   one) / (time of the large - time of the small), Q-learning on map_a at Table I's parameters.
2. The plain-Python reference on the same kind of workload, and the ratio.
3. Wall time and peak resident memory of a whole `rsrl run` process: 100 seeds x 600
   episodes of Q-learning on map_a, after one warm-up run so that compiled code is cached.
"""

from __future__ import annotations

import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from rsrl.engine import run_fast
from rsrl.experiments.registry import base_config
from rsrl.grid import load_map
from rsrl.reference import run_reference
from rsrl.runs import run_chunk


def timed_steps(engine, grid, config, seeds: int, episodes: int) -> tuple[int, float]:
    start = time.perf_counter()
    chunk = run_chunk(grid, config, range(seeds), episodes, engine=engine)
    return int(chunk.steps.sum()), time.perf_counter() - start


def marginal_rate(engine, grid, config, small: int, large: int, episodes: int) -> float:
    steps_small, time_small = timed_steps(engine, grid, config, small, episodes)
    steps_large, time_large = timed_steps(engine, grid, config, large, episodes)
    return (steps_large - steps_small) / (time_large - time_small)


def whole_process(seeds: int, episodes: int) -> tuple[float, float]:
    """Wall seconds and peak RSS (MB) of one `rsrl run` process."""
    with tempfile.TemporaryDirectory() as out:
        command = [sys.executable, "-m", "rsrl.cli", "run", "--map", "map_a", "--method",
                   "qlearning", "--seeds", str(seeds), "--episodes", str(episodes),
                   "--out", out]  # fmt: skip
        subprocess.run(command, check=True, capture_output=True)  # warm-up: compile cache
        start = time.perf_counter()
        subprocess.run(command, check=True, capture_output=True)
        wall = time.perf_counter() - start
        table = Path(out) / "map_a_qlearning.parquet"
        assert table.exists()
    peak_mb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    return wall, peak_mb


def main() -> None:
    grid = load_map("map_a")
    config = base_config("map_a", "qlearning")
    run_fast(grid, config, 1, np.random.default_rng(0))  # compile
    fast = marginal_rate(run_fast, grid, config, small=10, large=100, episodes=600)
    plain = marginal_rate(run_reference, grid, config, small=1, large=4, episodes=600)
    steps, _ = timed_steps(run_fast, grid, config, 100, 600)
    print(f"map_a Q-learning, Table I parameters, one job (L* = {grid.shortest_path})")
    print(f"  fast engine, marginal rate    {fast / 1e6:8.1f} M steps/s")
    print(f"  plain-Python reference        {plain / 1e6:8.2f} M steps/s")
    print(f"  ratio fast / reference        {fast / plain:8.0f} x")
    wall, peak_mb = whole_process(100, 600)
    print(f"whole `rsrl run` process, 100 seeds x 600 episodes ({steps / 1e6:.1f} M steps)")
    print(f"  wall time (compiled code cached) {wall:6.2f} s")
    print(f"  peak resident memory             {peak_mb:6.0f} MB")


if __name__ == "__main__":
    main()
