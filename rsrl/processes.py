"""Worker processes that die with the run that started them, and a run that stops cleanly.

A worker (loky or a local Dask cluster's) binds itself to the main process on its first unit:
on Linux the kernel sends it SIGKILL when its parent dies (``PR_SET_PDEATHSIG``); elsewhere,
or when the main process is not its direct parent, a daemon thread polls the main process and
ends the worker once it is gone. So a killed run (SIGKILL, SIGTERM, Ctrl-C, the OOM killer)
leaves no computation behind; the units already finished are in the cache.

In the main process, SIGTERM is turned into an exception like Ctrl-C, so that the backends'
own clean-up (terminating their workers, closing a local cluster) runs before exit.
"""

from __future__ import annotations

import contextlib
import ctypes
import multiprocessing
import os
import re
import signal
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from types import FrameType

PR_SET_PDEATHSIG = 1
"""prctl(2) option: the signal this process gets when its parent thread exits."""
SIG_IGN = 1
"""The C library's "ignore this signal" disposition."""
WATCH_INTERVAL = 0.2
"""Seconds between two looks at the main process when the kernel cannot watch it."""
ORPHAN_EXIT = 70
"""Exit status of a worker that ends because its main process is gone."""
_bound: set[int] = set()


class Terminated(KeyboardInterrupt):
    """SIGTERM received by the main process; handled like Ctrl-C, with its own exit status."""


def bind_to_parent(parent: int) -> None:
    """Make this process end when process `parent` (the main process of a run) does.

    Does nothing in `parent` itself (a serial run) and after the first call.
    """
    if os.getpid() == parent or parent in _bound:
        return
    _bound.add(parent)
    _leave_interrupts_to_the_main_process()
    if os.getppid() == parent and _kill_me_with_parent():
        if os.getppid() != parent:  # the parent died before the signal was armed
            os._exit(ORPHAN_EXIT)
        return
    threading.Thread(target=_watch, args=(parent,), name="rsrl-parent-watch", daemon=True).start()


def _leave_interrupts_to_the_main_process() -> None:
    """Ignore SIGINT here: Ctrl-C in a terminal reaches every process of the run, and the main
    process alone reports it and stops the workers (else each worker prints a traceback)."""
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    elif sys.platform.startswith("linux"):  # Python sets handlers from the main thread only
        libc = ctypes.CDLL(None)
        libc.signal.argtypes = [ctypes.c_int, ctypes.c_void_p]
        libc.signal.restype = ctypes.c_void_p
        libc.signal(int(signal.SIGINT), SIG_IGN)


def _kill_me_with_parent() -> bool:
    """Ask Linux to SIGKILL this process when its parent dies; False where that is not offered."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def _watch(parent: int) -> None:
    while alive(parent):
        time.sleep(WATCH_INTERVAL)
    os._exit(ORPHAN_EXIT)


def alive(pid: int) -> bool:
    """Whether process `pid` exists and has not finished (one owned by another user counts as
    alive; a zombie, dead but not yet reaped by its parent, does not: it writes nothing more)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return _state(pid) != "Z"


def _state(pid: int) -> str | None:
    """The state letter of process `pid` from /proc (R, S, D, Z, ...); None where unknown."""
    fields = _stat_fields(pid)
    return fields[0] if fields else None


def _stat_fields(pid: int) -> list[str]:
    """The fields of /proc/PID/stat after the command name (field 3 on); empty where unknown."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return []


START_SLACK = 1.0
"""Seconds by which a start time read from /proc may be late (the boot time is whole seconds)."""


def alive_since(pid: int, moment: float) -> bool:
    """Whether a process `pid` runs that was running at `moment` (seconds since the epoch), not
    a later one that was given the number of a process gone since (process numbers are reused,
    within minutes on a busy machine). Where the start of a process is not known (no /proc),
    any process `pid` counts."""
    if not alive(pid):
        return False
    started = _start_time(pid)
    return started is None or started <= moment + START_SLACK


def _start_time(pid: int) -> float | None:
    """When process `pid` started, in seconds since the epoch, from /proc; None where unknown."""
    fields = _stat_fields(pid)
    try:
        boot = next(
            int(line.split()[1])
            for line in Path("/proc/stat").read_text().splitlines()
            if line.startswith("btime ")
        )
        return boot + int(fields[19]) / os.sysconf("SC_CLK_TCK")  # field 22: start, in ticks
    except (OSError, IndexError, ValueError, StopIteration):
        return None


@contextlib.contextmanager
def stopping_signals() -> Iterator[set[int]]:
    """Within the block, SIGTERM raises `Terminated` and SIGINT `KeyboardInterrupt` in the main
    thread (then the previous handlers return); the set yielded collects the signals received.

    Ctrl-C reaches the workers too; one that dies of it before it could ignore it makes the run
    fail as a dead worker would, and the set tells that this was an interruption.
    """
    received: set[int] = set()
    if threading.current_thread() is not threading.main_thread():
        yield received
        return

    def handler(signum: int, frame: FrameType | None) -> None:
        received.add(signum)
        raise Terminated if signum == signal.SIGTERM else KeyboardInterrupt

    previous = {
        signum: signal.signal(signum, handler) for signum in (signal.SIGTERM, signal.SIGINT)
    }
    try:
        yield received
    finally:
        for signum, handler_before in previous.items():
            signal.signal(signum, handler_before)


@contextlib.contextmanager
def signals_deferred() -> Iterator[None]:
    """Hold SIGINT and SIGTERM until the block ends, then hand them to the handlers they would
    have met; for work that an exception raised halfway would leave broken.

    numba compiles on a function's first call, and calls back into Python from C while it does;
    an exception a signal handler raises there is reported as "ignored" and the compiler goes on
    from a half-built state (a traceback later, or a crash). Only signals that raise in Python
    are held: one ignored or left to the system (as in a worker) keeps its disposition.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    held: list[int] = []

    def hold(signum: int, frame: FrameType | None) -> None:
        held.append(signum)

    previous = {
        signum: signal.signal(signum, hold)
        for signum in (signal.SIGINT, signal.SIGTERM)
        if callable(signal.getsignal(signum))
    }
    try:
        yield
    finally:
        for signum, handler_before in previous.items():
            signal.signal(signum, handler_before)
        for signum in dict.fromkeys(held):
            signal.raise_signal(signum)


def stop_workers() -> None:
    """SIGKILL this process's worker processes that are still running.

    After a worker died, the survivors of a broken pool can wait forever on a queue lock the
    dead one held, and the pool's clean-up at exit would wait for them in turn; a stopped run
    ends them itself. Finished units are already in the cache.
    """
    for child in multiprocessing.active_children():
        with contextlib.suppress(OSError):  # loky's processes have no kill(): signal the pid
            os.kill(child.pid, signal.SIGKILL)
        child.join(timeout=WATCH_INTERVAL)


def worker_death(error: BaseException) -> str | None:
    """A one-line account of `error` if it says a worker process died, else None."""
    name, text = type(error).__name__, str(error)
    if name == "TerminatedWorkerError":  # loky: a worker killed (signal, OOM killer) or crashed
        codes = re.search(r"exit codes of the workers are \{([^}]*)\}", text)
        how = f" with exit {codes[1]}" if codes else ""
        return f"a worker process died{how} (killed, out of memory or crashed)"
    if name == "KilledWorker":  # dask: the scheduler lost workers while running a unit
        return "a Dask worker died while running a unit (killed, out of memory or crashed)"
    if name == "RuntimeError" and "Nanny failed to start" in text:
        return "a Dask worker died while the local cluster was starting"
    return None
