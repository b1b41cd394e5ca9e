"""A pool of forked worker processes for a list of cases (the
reproduction's runs): each case's result as it ends, the workers stopped
whatever happens, a worker's death an error rather than a wait."""

from __future__ import annotations

import concurrent.futures as cf

from .signals import signals_ignored
from .workers import default_jobs

__all__ = ["run_cases", "simulate_case"]


def run_cases(cases, worker, *, jobs: int | None = None, progress: bool | None = False,
              on_result=None):
    """Run ``worker(case)`` for each of ``cases`` over ``jobs`` processes
    (:func:`simulate_case` simulates ``(scenario, controller, trajectory,
    duration)``); ``on_result(case, result)`` as each ends. ``progress``: a
    bar on stderr (None: when it is a terminal). Each case runs in a worker
    forked for it (:class:`~hpm.analysis.execution.executors.ProcessExecutor`:
    the imported Drake inherited, its memory gone with it); one that dies
    raises :class:`~hpm.analysis.execution.executors.WorkerDied` (a pool of
    long-lived workers would wait for its result for ever)."""
    jobs = default_jobs() if jobs is None else jobs
    bar = None
    if progress is not False:
        from ..output.progress import progress_bar

        bar = progress_bar(total=len(cases), desc="simulations", unit="run",
                           disable=None if progress is None else False)
    results = {}
    try:
        for i, result in _finished(cases, worker, jobs):
            results[i] = result
            if on_result:
                on_result(cases[i], result)
            if bar:
                bar.update()
    finally:
        if bar:
            bar.close()
    return [results[i] for i in range(len(cases))]


def _finished(cases, worker, jobs: int):
    """``(index, result)`` of each case as it ends: here one after another,
    or on ``jobs`` forked workers, which are stopped whatever happens."""
    if jobs <= 1 or len(cases) <= 1:
        yield from (_indexed((i, case, worker)) for i, case in enumerate(cases))
        return
    from .executors import ProcessExecutor

    executor = ProcessExecutor(min(jobs, len(cases)))
    try:
        futures = [executor.submit(_indexed, (i, case, worker)) for i, case in enumerate(cases)]
        for future in cf.as_completed(futures):
            yield future.result()
    finally:
        with signals_ignored():  # a second Ctrl-C cannot leave workers behind
            executor.shutdown(cancel_futures=True)


def _indexed(item):
    i, case, worker = item
    return i, worker(case)


def simulate_case(case):
    """A worker for :func:`run_cases`: ``simulate`` of ``(scenario,
    controller, trajectory, duration)``."""
    from hpm.analysis.run.simulation import simulate

    scenario, controller, trajectory, duration = case
    return simulate(controller, trajectory, scenario, duration)
