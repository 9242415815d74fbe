"""Report speed: `make report` when warm, from a fresh clone, and a user sweep's report.

Prints wall times for:
- `make report` after touching one source file (nothing changed in content: every page's
  inputs fingerprint is unchanged, so only the cached run and the checks run);
- `make report` after a real edit of one source file (a comment appended, then removed): every
  page is rendered again, in parallel;
- `rsrl report NAME` for a user sweep of 4 configurations × 100 seeds, with its runs cached:
  rendering it again (`--force`) and finding it fresh;
- optionally (`--fresh-clone`), `make report` in a fresh clone of this checkout, install
  included (pip's cache is used as it is).

Run from the checkout after `make report` has run once:
`.venv/bin/python benchmarks/bench_report.py [--fresh-clone]` (also `make bench`).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RSRL = ROOT / ".venv" / "bin" / "rsrl"
EDITED = ROOT / "rsrl" / "paths.py"
SWEEP = """
[[experiment]]
name = "bench_alpha"
title = "Learning rate on map_a (benchmark)"
panels = [{ map = "map_a", vary = { alpha = [0.3, 0.4, 0.5, 0.6] } }]
"""


def timed(command: list[str], cwd: Path) -> float:
    """Seconds `command` took; it must succeed."""
    started = time.perf_counter()
    subprocess.run(command, cwd=cwd, check=True, capture_output=True)
    return time.perf_counter() - started


def warm_make_report() -> None:
    timed(["make", "report"], ROOT)  # settle: everything fresh
    EDITED.touch()
    print(f"make report after touching {EDITED.name}: {timed(['make', 'report'], ROOT):.1f} s")
    original = EDITED.read_text()
    try:
        EDITED.write_text(original + "# benchmark edit\n")
        seconds = timed(["make", "report"], ROOT)
    finally:
        EDITED.write_text(original)
    print(f"make report after editing {EDITED.name} (every page re-rendered): {seconds:.1f} s")
    timed(["make", "report"], ROOT)  # pages back to the unedited source


def user_sweep_report() -> None:
    with tempfile.TemporaryDirectory() as folder:
        work = Path(folder)
        (work / "sweep.toml").write_text(SWEEP)
        files = ["--experiments", "sweep.toml"]
        run = timed([str(RSRL), "run", "bench_alpha", *files, "--seeds", "100"], work)
        first = timed([str(RSRL), "report", "bench_alpha", *files], work)
        again = timed([str(RSRL), "report", "bench_alpha", *files, "--force"], work)
        fresh = timed([str(RSRL), "report", "bench_alpha", *files], work)
    print(
        f"user sweep, 4 configurations × 100 seeds: run {run:.1f} s; report {first:.1f} s, "
        f"rendered again {again:.1f} s, found fresh {fresh:.1f} s"
    )


def fresh_clone_report() -> None:
    with tempfile.TemporaryDirectory() as folder:
        clone = Path(folder) / "rsrl"
        subprocess.run(["git", "clone", "--quiet", str(ROOT), str(clone)], check=True)
        print(f"make report in a fresh clone, install included: "
              f"{timed(['make', 'report'], clone):.1f} s")  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fresh-clone", action="store_true", help="also time a fresh clone")
    args = parser.parse_args()
    if not RSRL.exists():
        sys.exit("run `make install` first")
    warm_make_report()
    user_sweep_report()
    if args.fresh_clone:
        fresh_clone_report()


if __name__ == "__main__":
    main()
