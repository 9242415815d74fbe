"""Soak: many random kills and corruptions over `rsrl run all`, then every table against a clean
run. Prints figures, asserts nothing (run on demand; minutes to hours).

1. A clean `rsrl run all --seeds S` into its own folder: the reference tables.
2. `--faults N` rounds in one folder: start `rsrl run all --seeds S --jobs J`, wait until it
   has workers and then a random time (or, one round in six, at a random moment of its first
   two seconds, while it imports and compiles), then kill the main process (SIGKILL, SIGTERM or
   SIGINT), send Ctrl-C to its whole process group as a terminal does, or kill one worker
   (SIGKILL, as the OOM killer would); check that every process of the run is gone within 5 s
   and that what it printed is rsrl's one line, not a traceback; then damage the folder (flip
   a bit of a cache unit or a table, truncate a unit, copy one unit over another, move a unit
   away, delete a table's content record).
3. A last, undisturbed run; every table compared with the clean one, and the folder searched
   for temporaries.

    .venv/bin/python benchmarks/soak.py                       # 300 faults, 200 seeds
    .venv/bin/python benchmarks/soak.py --faults 20 --seeds 50  # a short look

All random choices come from `--seed` (default 0); the timings of a shared machine do not.
"""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from faults import descendants, flip_bit, running

GONE_WITHIN = 5.0
MAX_WAIT = 5.0
"""Longest wait (s) between a run's workers appearing and its fault."""
MAIN_SIGNALS = {"SIGKILL main": signal.SIGKILL, "SIGTERM main": signal.SIGTERM,
                "SIGINT main": signal.SIGINT}  # fmt: skip
EARLY = 1 / 6
"""Share of rounds whose fault lands in the run's first seconds (imports, compiling)."""
EARLY_WITHIN = 2.0


def command(out: Path, seeds: int, episodes: int, jobs: int) -> list[str]:
    return [sys.executable, "-m", "rsrl", "run", "all", "--seeds", str(seeds),
            "--episodes", str(episodes), "--jobs", str(jobs), "--out", str(out)]  # fmt: skip


def start(argv: list[str], log: Path) -> subprocess.Popen:
    """The run in a process group of its own, as a shell starts a command."""
    with log.open("a") as handle:
        return subprocess.Popen(
            argv, stdout=subprocess.DEVNULL, stderr=handle, start_new_session=True
        )


def kill(rng: np.random.Generator, process: subprocess.Popen, max_wait: float) -> tuple[str, list]:
    """Once the run has workers (or early on), wait a random time, then kill the main process,
    its process group or a worker; (what was done, every process of the run seen)."""
    seen: set[int] = set()
    started = time.monotonic()
    early = rng.random() < EARLY
    while not early and process.poll() is None and time.monotonic() - started < 60:
        seen.update(descendants(process.pid))
        if any(_is_worker(p) for p in seen):
            break
        time.sleep(0.02)
    deadline = time.monotonic() + rng.random() * (EARLY_WITHIN if early else max_wait)
    while time.monotonic() < deadline and process.poll() is None:
        seen.update(descendants(process.pid))
        time.sleep(0.02)
    if process.poll() is not None:
        return "finished first", sorted(seen)
    seen.update(descendants(process.pid))
    workers = [p for p in running(sorted(seen)) if _is_worker(p)]
    kinds = [*MAIN_SIGNALS, "SIGINT group", *(["SIGKILL worker"] if workers else [])]
    kind = kinds[rng.integers(len(kinds))]
    if kind == "SIGKILL worker":
        os.kill(workers[rng.integers(len(workers))], signal.SIGKILL)
    elif kind == "SIGINT group":
        os.killpg(process.pid, signal.SIGINT)
    else:
        process.send_signal(MAIN_SIGNALS[kind])
    return f"{kind}{' (early)' if early else ''}", sorted(seen)


def _command(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_text().replace("\0", " ")[-90:]
    except OSError:
        return "?"


def _is_worker(pid: int) -> bool:
    try:
        return "LokyProcess" in Path(f"/proc/{pid}/cmdline").read_text()
    except OSError:
        return False


def corrupt(rng: np.random.Generator, out: Path) -> str:
    """Damage the folder in one way chosen by `rng`; the kind of damage (or why none)."""
    units = sorted((out / ".cache").rglob("*.npz"))
    tables = sorted(out.glob("*.parquet"))
    records = sorted(out.glob(".*.sha256"))
    kinds = []
    if units:
        kinds += ["flip unit bit", "truncate unit", "move unit away"]
    if len(units) > 1:
        kinds.append("copy unit over another")
    if tables:
        kinds.append("flip table bit")
    if records:
        kinds.append("delete table record")
    if not kinds:
        return "nothing to damage"
    kind = kinds[rng.integers(len(kinds))]
    if kind == "flip unit bit":
        victim = units[rng.integers(len(units))]
        flip_bit(victim, int(rng.integers(8 * victim.stat().st_size)))
    elif kind == "truncate unit":
        victim = units[rng.integers(len(units))]
        victim.write_bytes(victim.read_bytes()[: int(rng.integers(victim.stat().st_size))])
    elif kind == "move unit away":
        victim = units[rng.integers(len(units))]
        victim.rename(victim.with_name(f"moved-{rng.integers(1 << 30)}.npz"))
    elif kind == "copy unit over another":
        source, target = (units[i] for i in rng.choice(len(units), 2, replace=False))
        shutil.copyfile(source, target)
    elif kind == "flip table bit":
        victim = tables[rng.integers(len(tables))]
        flip_bit(victim, int(rng.integers(8 * victim.stat().st_size)))
    else:
        records[rng.integers(len(records))].unlink()
    return kind


def table_difference(path: Path, expected: Path) -> str | None:
    """None if the two tables hold the same columns and rows, else what differs. Read one column
    at a time: the family tables at 200 seeds are tens of GB as pandas frames (a first soak's
    whole-table comparison was ended by the OOM killer at 24 GB)."""
    have, want = pq.ParquetFile(path), pq.ParquetFile(expected)
    if have.schema_arrow.remove_metadata() != want.schema_arrow.remove_metadata():
        return "the columns differ"
    if have.metadata.num_rows != want.metadata.num_rows:
        return f"{have.metadata.num_rows} rows, not {want.metadata.num_rows}"
    for column in want.schema_arrow.names:
        if not pq.read_table(path, columns=[column]).equals(
            pq.read_table(expected, columns=[column])
        ):
            return f"column {column} differs"
    return None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--faults", type=int, default=300, help="kill rounds (300)")
    parser.add_argument("--seeds", type=int, default=200, help="runs per configuration (200)")
    parser.add_argument("--episodes", type=int, default=600, help="learning episodes (600)")
    parser.add_argument("--jobs", type=int, default=2, help="worker processes (2)")
    parser.add_argument("--seed", type=int, default=0, help="root of the random choices (0)")
    parser.add_argument("--keep", type=Path, default=None, help="work here and keep the files")
    parser.add_argument(
        "--reuse-clean", action="store_true", help="take the clean tables already in --keep"
    )
    args = parser.parse_args()
    rng = np.random.default_rng(np.random.SeedSequence(args.seed))
    folder = args.keep or Path(tempfile.mkdtemp(prefix="rsrl-soak-"))
    folder.mkdir(parents=True, exist_ok=True)
    log = folder / "stderr.log"
    clean, soak = folder / "clean", folder / "soak"

    started = time.perf_counter()
    subprocess.run(command(clean, args.seeds, args.episodes, args.jobs), check=True,
                   stdout=subprocess.DEVNULL)  # fmt: skip
    clean_seconds = time.perf_counter() - started
    if args.reuse_clean:  # the run above only verified the kept tables: no timing to learn
        clean_seconds = 2 * MAX_WAIT
        shutil.rmtree(soak, ignore_errors=True)
    print(f"clean run: {clean_seconds:.1f} s, {len(list(clean.glob('*.parquet')))} tables")

    kills, damage = Counter(), Counter()
    orphans: Counter = Counter()
    noisy: list[str] = []
    argv = command(soak, args.seeds, args.episodes, args.jobs)
    for _ in range(args.faults):
        printed = log.stat().st_size if log.exists() else 0
        process = start(argv, log)
        kind, seen = kill(rng, process, max_wait=min(clean_seconds / 2, MAX_WAIT))
        kills[kind, process.wait()] += 1
        with log.open() as handle:
            handle.seek(printed)
            said = handle.read().splitlines()
        if len(said) > 1 or any(not line.startswith("rsrl: ") for line in said):
            noisy.append(f"{kind}, exit {process.returncode}: {said[-1][:80]} ({len(said)} lines)")
        deadline = time.monotonic() + GONE_WITHIN
        while running(seen) and time.monotonic() < deadline:
            time.sleep(0.05)
        left = running(seen)
        for pid in left:  # do not let one failure spoil the rest of the soak
            orphans[kind, _command(pid)] += 1
            os.kill(pid, signal.SIGKILL)
        damage[corrupt(rng, soak)] += 1

    final = subprocess.run(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    tables = sorted(p.name for p in clean.glob("*.parquet"))
    held = 0
    for name in tables:
        try:
            difference = table_difference(soak / name, clean / name)
        except (OSError, ValueError) as error:  # missing or unreadable
            difference = str(error).splitlines()[0]
        if difference is None:
            held += 1
        else:
            print(f"  {name} differs from the clean run: {difference}")
    temporaries = [p for p in soak.rglob("*") if p.name.endswith(".tmp")]
    lines = [line for line in log.read_text().splitlines() if line.startswith("rsrl:")]

    print(f"faults: {args.faults} rounds over `rsrl run all --seeds {args.seeds}`")
    for (name, status), count in sorted(kills.items()):
        print(f"  {name:<24} exit {status:>4}: {count}")
    print("corruptions:")
    for name, count in sorted(damage.items()):
        print(f"  {name:<24} {count}")
    print(f"final run: exit {final.returncode}")
    print(f"tables equal to the clean run: {held}/{len(tables)}")
    print(f"orphaned processes (alive {GONE_WITHIN:g} s after a kill): {sum(orphans.values())}")
    for (kind, what), count in sorted(orphans.items()):
        print(f"  after {kind}: {count} x {what}")
    print(f"temporaries left: {len(temporaries)}")
    print(f"rounds whose stderr was not one rsrl line: {len(noisy)}")
    for line in noisy:
        print(f"  {line}")
    print(f"rsrl messages on stderr: {len(lines)} (e.g. {sorted(set(lines))[:1]})")
    if args.keep is None:
        shutil.rmtree(folder)


if __name__ == "__main__":
    main()
