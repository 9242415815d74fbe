"""Tools of the fault-injection tests and the soak: flip bits, find a run's processes."""

from __future__ import annotations

import os
from pathlib import Path


def flip_bit(path: Path, bit: int) -> None:
    """Invert bit `bit` (counted from the start of the file, modulo its size) of `path`."""
    data = bytearray(Path(path).read_bytes())
    bit %= 8 * len(data)
    data[bit // 8] ^= 1 << (bit % 8)
    Path(path).write_bytes(bytes(data))


def descendants(pid: int) -> list[int]:
    """The processes below `pid` (children, their children, ...), read from /proc."""
    children: dict[int, list[int]] = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            parent = int(Path(f"/proc/{entry}/stat").read_text().rsplit(")", 1)[1].split()[1])
        except (OSError, IndexError, ValueError):
            continue
        children.setdefault(parent, []).append(int(entry))
    found, frontier = [], [pid]
    while frontier:
        for child in children.get(frontier.pop(), []):
            found.append(child)
            frontier.append(child)
    return found


def running(pids: list[int]) -> list[int]:
    """Those of `pids` that still exist and are not zombies (a zombie has finished)."""
    alive = []
    for pid in pids:
        try:
            state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except (OSError, IndexError):
            continue
        if state != "Z":
            alive.append(pid)
    return alive
