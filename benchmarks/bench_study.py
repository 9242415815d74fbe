"""The whole protocol, paper and beyond study, from empty caches; then its reports, cold and warm.

Prints wall times for `rsrl run all` in an empty folder (every experiment of the built-in
registries: Figs. 2–5 and the beyond study's common Ep_rule grid, baselines, rules, α × Ep_rule
heatmap and 80 random maps), for `rsrl report beyond` right after (cold), and for the same
report rendered again with everything cached (`--force`) and found fresh. Also the number of
environment steps and the peak memory of the run.

Run from the checkout: `.venv/bin/python benchmarks/bench_study.py [--jobs N]`.
"""

from __future__ import annotations

import argparse
import resource
import subprocess
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RSRL = ROOT / ".venv" / "bin" / "rsrl"


def timed(command: list[str], cwd: Path) -> tuple[float, str]:
    started = time.perf_counter()
    done = subprocess.run(command, cwd=cwd, check=True, capture_output=True, text=True)
    return time.perf_counter() - started, done.stdout


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        work = Path(folder)
        seconds, out = timed([str(RSRL), "run", "all", "--jobs", str(args.jobs)], work)
        steps = next(line for line in out.splitlines() if "environment steps" in line)
        peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
        print(f"rsrl run all from empty caches: {seconds:.1f} s ({steps}; peak {peak:.0f} MB)")
        cold, _ = timed([str(RSRL), "report", "beyond", "--jobs", "1"], work)
        again, _ = timed([str(RSRL), "report", "beyond", "--jobs", "1", "--force"], work)
        fresh, _ = timed([str(RSRL), "report", "beyond", "--jobs", "1"], work)
        print(f"rsrl report beyond: {cold:.1f} s cold, {again:.1f} s rendered again with "
              f"everything cached, {fresh:.1f} s found fresh")  # fmt: skip
        print(f"whole study, run and report: {seconds + cold:.1f} s")


if __name__ == "__main__":
    main()
