"""Start-up time of the `rsrl` command: the median wall time of quick commands against targets.

Each command runs `--runs` times (after one run to warm the file cache) through the installed
console script, in an empty folder, and the table gives the median wall time, the median CPU
time of the process (user + system, less sensitive to other work on the machine) and the
target. `--load N` keeps N busy processes running meanwhile, to see the start on a machine
that is doing other work; the load average is printed either way.

Run from the checkout: `.venv/bin/python benchmarks/bench_start.py [--runs 20] [--load 2]`.
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from multiprocessing.synchronize import Event
from pathlib import Path

RSRL = Path(sys.executable).parent / "rsrl"
COMMANDS: tuple[tuple[tuple[str, ...], float | None], ...] = (
    (("--version",), 0.3),
    (("run", "--help"), 0.5),
    (("--help",), None),
    (("experiments",), None),
)
"""Each command with its target wall time in seconds (None: shown, no target)."""


def timed(command: list[str], cwd: Path) -> tuple[float, float]:
    """Wall and CPU seconds of one run of `command`, which must succeed."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    started = time.perf_counter()
    subprocess.run(command, cwd=cwd, check=True, capture_output=True)
    wall = time.perf_counter() - started
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def _spin(stop: Event) -> None:
    while not stop.is_set():
        sum(range(10_000))


@contextmanager
def busy(processes: int) -> Iterator[None]:
    """`processes` processes that keep a core busy each until the block ends."""
    stop = multiprocessing.Event()
    workers = [multiprocessing.Process(target=_spin, args=(stop,)) for _ in range(processes)]
    for worker in workers:
        worker.start()
    try:
        yield
    finally:
        stop.set()
        for worker in workers:
            worker.join()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=20, help="runs per command (20)")
    parser.add_argument("--load", type=int, default=0, help="busy processes meanwhile (0)")
    args = parser.parse_args()
    if args.runs < 1 or args.load < 0:
        parser.error("--runs must be at least 1 and --load at least 0")
    rows = []
    with tempfile.TemporaryDirectory() as folder, busy(args.load):
        cwd = Path(folder)
        for arguments, target in COMMANDS:
            command = [str(RSRL), *arguments]
            timed(command, cwd)
            times = [timed(command, cwd) for _ in range(args.runs)]
            wall = statistics.median(t[0] for t in times)
            cpu = statistics.median(t[1] for t in times)
            rows.append((" ".join(["rsrl", *arguments]), wall, cpu, target))
        load = os.getloadavg()[0]
    print(f"{os.cpu_count()} cores, {args.load} busy processes, load average {load:.1f}; "
          f"median of {args.runs} runs")  # fmt: skip
    print(f"{'command':<20} {'wall':>8} {'cpu':>8} {'target':>8}")
    for name, wall, cpu, target in rows:
        verdict = "" if target is None else ("ok" if wall <= target else "over")
        shown = "-" if target is None else f"{target:.2f} s"
        print(f"{name:<20} {wall:>6.3f} s {cpu:>6.3f} s {shown:>8} {verdict}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
