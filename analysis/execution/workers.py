"""What every worker process starts from: how many there are by default,
what a forked worker inherits instead of redoing, and how it answers
signals and its parent's death."""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import sys

__all__ = ["default_jobs", "prepare_workers", "worker_init"]

_PR_SET_PDEATHSIG = 1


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
