"""What every worker process starts from: how many there are by default,
what a forked worker inherits instead of redoing, and how it answers
signals and its parent's death."""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import sys

__all__ = ["default_jobs", "prepare_workers", "worker_init", "resident_MiB",
           "default_memory_cap_MiB", "machine_memory_MiB", "report_partial", "partial_sink", "MEMORY_SHARE",
           "WATCH_INTERVAL_S"]

_PR_SET_PDEATHSIG = 1
# The share of the machine's memory the workers may hold together before a
# run is stopped: the rest is this process's (about 0.5 GiB) and the system's.
MEMORY_SHARE = 0.8
# How often a worker's resident memory is read [s]: a run that allocates a
# GiB a second overshoots its cap by about 0.1 GiB.
WATCH_INTERVAL_S = 0.1


def worker_init():
    """In each pool worker: the parent handles Ctrl-C (the terminal sends it
    to the whole group) and stops the workers with SIGTERM, which ends them
    at once and quietly; on Linux a worker also ends when its parent dies,
    even by SIGKILL."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):
            ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
    if os.getppid() == 1:  # the parent died before prctl took effect
        os._exit(1)


def prepare_workers() -> None:
    """What every forked worker should inherit rather than redo: the
    simulation's imports and the compiled kernels (the contour search's and
    the reduced plant's)."""
    import hpm.analysis.run.simulation  # noqa: F401
    from hpm.systems import path_search, reduced_plant

    path_search.warm()
    reduced_plant.warm()


def default_jobs() -> int:
    return max(1, min(len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
                      else os.cpu_count() or 1, 8))


def resident_MiB(pid: int) -> float | None:
    """The resident memory of process ``pid`` [MiB], or None once it is gone.
    Resident, not address space: mimalloc and numba reserve far more address
    space than they use, so an address-space limit would stop sound runs."""
    try:
        with open(f"/proc/{pid}/statm") as f:
            pages = int(f.read().split()[1])
    except (OSError, ValueError, IndexError):
        return None
    return pages * os.sysconf("SC_PAGE_SIZE") / 2**20


# Where a container's memory limit is read (cgroup v2, v1) [bytes]: in one,
# the machine's memory is the host's, and the limit is what this process has.
CGROUP_LIMITS = ("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory/memory.limit_in_bytes")


def machine_memory_MiB() -> float:
    """The memory this process's workers may take together [MiB]: the
    machine's, or its container's limit when that is less."""
    total = os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE") / 2**20
    for path in CGROUP_LIMITS:
        try:
            with open(path) as f:
                text = f.read().strip()
        except OSError:
            continue
        if text.isdigit():  # "max": no limit
            total = min(total, int(text) / 2**20)
    return total


def default_memory_cap_MiB(workers: int) -> int:
    """A run's memory cap when none is given: the share :data:`MEMORY_SHARE`
    of :func:`machine_memory_MiB`, split between ``workers``."""
    return int(machine_memory_MiB() * MEMORY_SHARE / max(1, workers))


# In a worker process running a task: where report_partial hands a part.
_sink = None


def partial_sink(send) -> None:
    """In a worker process: ``send(item)`` takes what :func:`report_partial` is given."""
    global _sink
    _sink = send


def report_partial(item) -> None:
    """In a task run by an executor (:mod:`hpm.analysis.execution.executors`):
    hand ``item``, a part of the task's result, back to the caller now, so
    that if the worker dies later only what came after is lost
    (``WorkerDied.partial``). In a task run in this process, nothing."""
    if _sink is not None:
        _sink(item)
