"""The paper's experiments: every controller on both trajectories, in parallel."""

from __future__ import annotations

import contextlib
import ctypes
import multiprocessing
import os
import signal
import sys
import threading

from hpm.diagrams.registry import controllers
from hpm.plant.parameters import Scenario

from .simulate import RunLog, simulate

__all__ = ["TRAJECTORIES", "grid_cases", "run_cases", "run_grid", "default_jobs", "Terminated",
           "SignalRecord", "stop_on_signals"]

TRAJECTORIES = ("1", "2")


def grid_cases(scenario: Scenario, duration: float | None = None):
    """(scenario, controller, trajectory, duration) of every registered
    controller on both trajectories (the paper's eight runs and any more)."""
    return [(scenario, controller, trajectory, duration)
            for trajectory in TRAJECTORIES for controller in controllers()]


def _run_case(case) -> RunLog:
    scenario, controller, trajectory, duration = case
    return simulate(controller, trajectory, scenario, duration)


WORKER_RUNS = 20
_PR_SET_PDEATHSIG = 1


class Terminated(BaseException):
    """SIGTERM arrived; like KeyboardInterrupt, it is no ``Exception``, so
    nothing on the way up swallows it."""

    def __init__(self, signum: int = signal.SIGTERM):
        super().__init__(signum)
        self.signum = signum


class SignalRecord:
    """The first stopping signal that arrived (``signum``, or None)."""

    signum: int | None = None

    def exception(self) -> BaseException:
        return KeyboardInterrupt() if self.signum == signal.SIGINT else Terminated(self.signum)


@contextlib.contextmanager
def stop_on_signals():
    """While the block runs, SIGTERM raises :class:`Terminated` and SIGINT
    KeyboardInterrupt, so ``finally`` blocks stop workers and remove partial
    files; the :class:`SignalRecord` it yields keeps the signal, because a
    C++ binding that is converting arguments when the exception is raised
    reports a TypeError instead. A signal ignored before (``nohup``) stays
    ignored. Only the main thread can install handlers."""
    record = SignalRecord()
    if threading.current_thread() is not threading.main_thread():
        yield record
        return

    def handler(signum, frame):
        if record.signum is None:
            record.signum = signum
        raise record.exception()

    previous = {}
    for signum in (signal.SIGINT, signal.SIGTERM):
        if signal.getsignal(signum) is not signal.SIG_IGN:
            previous[signum] = signal.signal(signum, handler)
    try:
        yield record
    finally:
        for signum, old in previous.items():
            signal.signal(signum, old)


def _worker_init():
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


@contextlib.contextmanager
def _signals_ignored():
    """Hold SIGINT and SIGTERM off while the pool is being stopped, so a
    second Ctrl-C cannot leave workers behind."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = {s: signal.signal(s, signal.SIG_IGN) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, handler in old.items():
            signal.signal(s, handler)


def prepare_workers() -> None:
    """What every forked worker should inherit rather than redo: the
    simulation's imports and the contour search's compiled kernels."""
    import hpm.analysis.simulate  # noqa: F401
    from hpm.systems import path_search

    path_search.warm()


def default_jobs() -> int:
    return max(1, min(len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
                      else os.cpu_count() or 1, 8))


def run_cases(cases, *, jobs: int | None = None, progress: bool = False, on_result=None,
              worker=None):
    """Run ``cases`` over ``jobs`` processes with ``worker(case)`` (default:
    simulate ``(scenario, controller, trajectory, duration)``); ``on_result(case,
    log)`` as each ends."""
    worker = _run_case if worker is None else worker
    jobs = default_jobs() if jobs is None else jobs
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(cases), desc="simulations", unit="run", file=sys.stderr,
                   disable=None)  # None: no bar unless stderr is a terminal
    results = {}
    pool = None
    try:
        if jobs <= 1 or len(cases) <= 1:
            finished = (_indexed((i, case, worker)) for i, case in enumerate(cases))
        else:
            # fork: the workers inherit the imported Drake, no re-import per run.
            # Drake 1.51 never frees a diagram holding Python systems (about
            # 5 MiB a run, drake#23930), so a worker is replaced after
            # WORKER_RUNS runs: a sweep's memory stays bounded.
            prepare_workers()
            pool = multiprocessing.get_context("fork").Pool(processes=min(jobs, len(cases)),
                                                            maxtasksperchild=WORKER_RUNS,
                                                            initializer=_worker_init)
            finished = pool.imap_unordered(_indexed, [(i, c, worker) for i, c in enumerate(cases)])
        for i, log in finished:
            results[i] = log
            if on_result:
                on_result(cases[i], log)
            if bar:
                bar.update()
    finally:
        if pool is not None:
            with _signals_ignored():
                pool.terminate()
                pool.join()
        if bar:
            bar.close()
    return [results[i] for i in range(len(cases))]


def _indexed(item):
    i, case, worker = item
    return i, worker(case)


def run_grid(scenario: Scenario, *, duration: float | None = None, jobs: int | None = None,
             progress: bool = False) -> dict:
    """The eight runs of ``scenario``: ``{(controller, trajectory): RunLog}``."""
    cases = grid_cases(scenario, duration)
    logs = run_cases(cases, jobs=jobs, progress=progress)
    return {(case[1], case[2]): log for case, log in zip(cases, logs)}
