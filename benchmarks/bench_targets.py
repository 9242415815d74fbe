"""The figures the project is held to, each beside its target, in one table (the last of
`make bench`).

Measured here, in this run, on this machine:

- the plain C loop (`benchmarks/limit.c`, compiled with ``cc -O2``; skipped with a note where
  there is no C compiler): Q-learning on map_a at Table I's parameters, 100 runs x 600
  episodes, its CPU seconds and steps per second;
- the engine's marginal rate on one job (100 runs against 10, so per-run costs cancel), as a
  ratio to C's rate;
- `rsrl run --map map_a --method qlearning --seeds 100 --episodes 600` (compiled code cached,
  results not): wall seconds against C's compute time for the same number of steps;
- `rsrl run fig2 fig3 fig4 fig5` at 100 runs, on one job and on two: wall seconds, peak memory,
  the speed-up, and the time against C's rate on two cores; then the same command fully cached;
- with ``--all``, `rsrl run all` (every experiment of the study) against C on two cores;
- with ``--pages`` (after `make report`, reading the checkout's ``data/``): `rsrl report
  fig2_learning_rate --force` and `rsrl report beyond --force`, and `rsrl report` of every
  page and table, wall seconds and the peak memory of the process and its kernels, written to
  a temporary folder (the checkout's ``reports/`` is not touched).

Beside each command's wall time stand its CPU seconds (its own and those of every process it
waited for: workers, kernels, figure writers) and that CPU divided by the machine's cores: no
schedule of the same work finishes sooner here, so a target below it needs less work, not
better overlap. For one job → two jobs, one job's wall time over that bound is the most two
jobs could gain with the work they did.

Usage: ``.venv/bin/python benchmarks/bench_targets.py [--all] [--pages]`` (``make bench`` runs
it with both). Prints figures, asserts nothing.
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from datetime import date
from pathlib import Path

import numpy as np

from rsrl.execution.runs import run_chunk
from rsrl.model.engine import run_fast
from rsrl.model.grid import load_map
from rsrl.paper import STUDY

ROOT = Path(__file__).resolve().parents[1]
RSRL = [sys.executable, "-m", "rsrl"]
PAPER = ["fig2", "fig3", "fig4", "fig5"]
CORES = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
"""The cores this process may run on (a container or `taskset` may allow fewer than exist)."""


@dataclass(frozen=True)
class Row:
    what: str
    measured: str
    target: str
    met: bool | None = None  # None: no target, or not measured

    def line(self) -> str:
        mark = {True: "yes", False: "NO", None: "–"}[self.met]
        return f"| {self.what} | {self.measured} | {self.target} | {mark} |"


def c_rate(seeds: int = 100, episodes: int = 600) -> tuple[int, float] | None:
    """(steps, CPU seconds) of the C loop on map_a at Table I's Q-learning parameters, or None
    without a C compiler."""
    compiler = shutil.which("cc") or shutil.which("gcc")
    if compiler is None:
        return None
    config = STUDY.base_config("map_a", "qlearning")
    with tempfile.TemporaryDirectory() as folder:
        binary = Path(folder) / "limit"
        subprocess.run([compiler, "-O2", "-o", str(binary), str(ROOT / "benchmarks" / "limit.c")],
                       check=True)  # fmt: skip
        parameters = (config.alpha, config.epsilon, config.gamma, config.r_goal,
                      config.r_learn_step)  # fmt: skip
        arguments = [str(ROOT / "rsrl" / "model" / "maps" / "map_a.txt"), str(seeds),
                     str(episodes), *map(repr, parameters), str(config.max_steps)]  # fmt: skip
        best = None
        for _ in range(3):
            out = subprocess.run([str(binary), *arguments], check=True, capture_output=True,
                                 text=True).stdout.split()  # fmt: skip
            steps, seconds = int(out[0]), float(out[1])
            best = (steps, seconds) if best is None or seconds < best[1] else best
        return best


def engine_rate() -> float:
    """Marginal steps per CPU second of the engine, one job, map_a Q-learning (best of 3)."""
    grid = load_map("map_a")
    config = STUDY.base_config("map_a", "qlearning")
    run_fast(grid, config, 1, np.random.default_rng(0))  # compile
    rates = []
    for _ in range(3):
        timings = []
        for runs in (10, 100):
            start = time.process_time()
            steps = int(run_chunk(grid, config, range(runs), 600).steps.sum())
            timings.append((steps, time.process_time() - start))
        (s0, t0), (s1, t1) = timings
        rates.append((s1 - s0) / (t1 - t0))
    return max(rates)


@dataclass(frozen=True)
class Timed:
    """What one command took: wall seconds, CPU seconds of it and every process it waited for
    (workers, kernels, helpers), and the peak resident memory of its largest process (GB)."""

    wall: float
    cpu: float
    peak: float

    def floor(self) -> float:
        """The least wall time this much CPU can take on this machine's cores."""
        return self.cpu / CORES

    def text(self) -> str:
        return (
            f"{self.wall:.2f} s ({self.cpu:.1f} s of CPU: ≥ {self.floor():.2f} s on {CORES} cores)"
        )


def command(arguments: list[str], cwd: Path) -> Timed:
    """Run ``rsrl ARGUMENTS``, which must succeed, and time it."""
    wrapped = ["/usr/bin/time", "-f", "%M"] if Path("/usr/bin/time").exists() else []
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    done = subprocess.run([*wrapped, *RSRL, *arguments], cwd=cwd, capture_output=True, text=True)
    wall = time.perf_counter() - start
    if done.returncode != 0:
        raise SystemExit(f"rsrl {' '.join(arguments)} failed: {done.stderr.strip()[-400:]}")
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    children = after.ru_maxrss / 2**20
    peak = float(done.stderr.strip().splitlines()[-1]) / 2**20 if wrapped else children
    return Timed(wall, cpu, peak)


def steps_of(data: Path, names: list[str]) -> int:
    """Environment steps (trials included) in the tables `names` under `data`."""
    import pyarrow.parquet as pq

    return sum(
        int(pq.read_table(data / f"{name}.parquet", columns=["steps"])["steps"].to_numpy().sum())
        for name in names
    )


def run_rows(limit: tuple[int, float] | None, everything: bool) -> list[Row]:
    rows = []
    rate_c = limit[0] / limit[1] if limit else None
    engine = engine_rate()
    if rate_c:
        rows.append(Row("C loop, map_a Q-learning 100 × 600, one core",
                        f"{limit[0] / 1e6:.2f} M steps in {limit[1]:.3f} s CPU "
                        f"({rate_c / 1e6:.1f} M steps/s)", "–"))  # fmt: skip
        ratio = engine / rate_c
        rows.append(Row("engine's marginal rate, one job", f"{engine / 1e6:.1f} M steps/s = "
                        f"{ratio:.2f} × C", "≥ 0.8 × C", ratio >= 0.8))  # fmt: skip
    else:
        rows.append(Row("engine's marginal rate, one job", f"{engine / 1e6:.1f} M steps/s",
                        "≥ 0.8 × C (no C compiler here)"))  # fmt: skip
    with tempfile.TemporaryDirectory() as folder:
        work = Path(folder)
        single = ["run", "--map", "map_a", "--method", "qlearning", "--seeds", "100",
                  "--episodes", "600", "--out", str(work / "m")]  # fmt: skip
        command([*single, "--force"], work)  # compile cache warm
        alone = command([*single, "--force"], work)
        steps = steps_of(work / "m", ["map_a_qlearning"])
        if rate_c:
            c_time = steps / rate_c
            rows.append(Row(f"`rsrl run --map map_a` 100 × 600 ({steps / 1e6:.1f} M steps)",
                            f"{alone.wall:.2f} s ({alone.cpu:.2f} s of CPU, in one process); "
                            f"C computes them in {c_time:.2f} s",
                            "≤ C + 1.0 s", alone.wall <= c_time + 1.0))  # fmt: skip
        paper = ["run", *PAPER, "--out", str(work / "p")]
        one = command([*paper, "--jobs", "1"], work)
        two = command([*paper, "--jobs", "2", "--force"], work)
        steps = steps_of(work / "p", PAPER)
        target = f"≤ 2 × C on 2 cores ({steps / rate_c:.2f} s)" if rate_c else "–"
        rows.append(Row(f"`rsrl run fig2 fig3 fig4 fig5` ({steps / 1e6:.0f} M steps), 2 jobs",
                        f"{two.text()}, {two.peak:.2f} GB", target,
                        two.wall <= steps / rate_c if rate_c else None))  # fmt: skip
        speedup = (f"{one.wall:.2f} s → {two.wall:.2f} s = {one.wall / two.wall:.2f} × (at most "
                   f"{one.wall / two.floor():.2f} × with two jobs' CPU)")  # fmt: skip
        rows.append(Row("the same, one job → two jobs", speedup, "≥ 1.8 × (quiet machine)",
                        one.wall / two.wall >= 1.8))  # fmt: skip
        cached = command(paper, work)
        rows.append(Row("the same, fully cached", f"{cached.wall:.2f} s", "–"))
        if everything:
            whole = command(["run", "all", "--out", str(work / "a")], work)
            names = [path.stem for path in (work / "a").glob("*.parquet")]
            steps = steps_of(work / "a", names)
            target = f"≤ 2 × C on 2 cores ({steps / rate_c:.1f} s)" if rate_c else "–"
            rows.append(Row(f"`rsrl run all` ({steps / 1e9:.2f} G steps)",
                            f"{whole.text()}, {whole.peak:.2f} GB", target,
                            whole.wall <= steps / rate_c if rate_c else None))  # fmt: skip
    return rows


def page_rows() -> list[Row]:
    data = ROOT / "data"
    if not (data / "fig2.parquet").exists():
        return [Row("pages", "not measured: run `make report` first", "–")]
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        reports = Path(folder) / "reports"
        common = ["--data", str(data), "--reports", str(reports)]
        every = command(["report", *common], ROOT)
        measured = f"{every.text()}, largest process {every.peak:.2f} GB"
        rows.append(Row("`rsrl report`, every page and table, runs cached", measured, "≤ 1 GB",
                        every.peak <= 1.0))  # fmt: skip
        for page, most in (("fig2_learning_rate", 5.0), ("beyond", 10.0)):
            one = command(["report", page, "--force", *common], ROOT)
            rows.append(Row(f"`rsrl report {page} --force`", f"{one.text()}, {one.peak:.2f} GB",
                            f"≤ {most:g} s", one.wall <= most))  # fmt: skip
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--all", action="store_true", help="time `rsrl run all` too")
    parser.add_argument("--pages", action="store_true", help="time the pages (needs data/)")
    args = parser.parse_args()
    limit = c_rate()
    if limit is None:
        print("no C compiler (cc, gcc): the C loop's rows are skipped")
    rows = run_rows(limit, args.all)
    if args.pages:
        rows += page_rows()
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    print(f"\n{date.today()} · {platform.machine()}, {CORES} cores · "
          f"load average {load} at the end")  # fmt: skip
    print("| what | measured | target | met |\n|---|---|---|---|")
    for row in rows:
        print(row.line())


if __name__ == "__main__":
    main()
