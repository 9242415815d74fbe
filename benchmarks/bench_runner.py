"""The experiment runner at full scale: prints figures, asserts nothing (`make bench`).

1. `rsrl run all` with the paper's protocol (100 seeds x 600 episodes, every configuration of
   Figs. 2-5) into an empty folder, compiled code cached: wall time, peak memory of the whole
   process tree (sampled from /proc), environment steps, rows and bytes on disk.
2. The same command again, everything cached.
3. Scaling: `rsrl run all --seeds N` with one job and with two, each twice, interleaved, into
   empty folders (N = 1000 by default; pass another N as the first argument for a quicker look).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import pandas as pd

REPEATS = 2
"""Timings on a shared machine vary by several seconds: each scaling run is repeated."""


def tree_rss_mb(root: int) -> float:
    """Resident memory of process `root` and all its descendants, in MB."""
    parents, rss = {}, {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            fields = Path(f"/proc/{entry}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        parents[int(entry)] = int(fields[1])
        rss[int(entry)] = int(fields[21]) * os.sysconf("SC_PAGE_SIZE")
    total, frontier = 0, [root]
    while frontier:
        pid = frontier.pop()
        total += rss.get(pid, 0)
        frontier += [child for child, parent in parents.items() if parent == pid]
    return total / 1e6


def timed(command: list[str]) -> tuple[float, float]:
    """Wall seconds and peak tree memory (MB) of `command`."""
    start = time.perf_counter()
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL)
    peak = 0.0

    def sample() -> None:
        nonlocal peak
        while process.poll() is None:
            peak = max(peak, tree_rss_mb(process.pid))
            time.sleep(0.05)

    sampler = threading.Thread(target=sample)
    sampler.start()
    code = process.wait()
    sampler.join()
    if code != 0:
        raise SystemExit(f"{' '.join(command)} failed with {code}")
    return time.perf_counter() - start, peak


def rsrl(*args: str) -> list[str]:
    return [sys.executable, "-m", "rsrl", "run", "all", *args]


def main() -> None:
    seeds_for_scaling = sys.argv[1] if len(sys.argv) > 1 else "1000"
    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder) / "data"
        subprocess.run(rsrl("--seeds", "2", "--episodes", "2", "--out", str(Path(folder) / "w")),
                       check=True, stdout=subprocess.DEVNULL)  # fmt: skip
        wall, peak = timed(rsrl("--out", str(out)))
        tables = sorted(out.glob("*.parquet"))
        steps = sum(int(pd.read_parquet(t, columns=["steps"])["steps"].sum()) for t in tables)
        rows = sum(len(pd.read_parquet(t, columns=["seed"])) for t in tables)
        table_bytes = sum(t.stat().st_size for t in tables)
        cache_bytes = sum(p.stat().st_size for p in (out / ".cache").rglob("*.npz"))
        print("rsrl run all (100 seeds x 600 episodes, all cores, compiled code cached)")
        print(f"  wall time                  {wall:8.2f} s")
        print(f"  peak memory, process tree  {peak:8.0f} MB")
        print(f"  environment steps          {steps:,}")
        print(f"  rows                       {rows:,}")
        print(f"  on disk: tables {table_bytes / 1e6:.1f} MB, cache {cache_bytes / 1e6:.1f} MB")
        wall, _ = timed(rsrl("--out", str(out)))
        print(f"  again, everything cached   {wall:8.2f} s")
        walls: dict[str, list[float]] = {"1": [], "2": []}
        for repeat in range(REPEATS):
            for jobs in ("1", "2"):
                target = Path(folder) / f"scale{jobs}-{repeat}"
                wall, _ = timed(rsrl("--seeds", seeds_for_scaling, "--jobs", jobs,
                                     "--out", str(target)))  # fmt: skip
                walls[jobs].append(wall)
        best = {jobs: min(times) for jobs, times in walls.items()}
        print(f"rsrl run all --seeds {seeds_for_scaling} (best of {REPEATS}, interleaved)")
        for jobs, times in walls.items():
            print(f"  {jobs} job(s): " + ", ".join(f"{t:.1f} s" for t in times))
        print(f"  speed-up of two jobs over one: {best['1'] / best['2']:.2f}x")


if __name__ == "__main__":
    main()
