"""A pool of forked worker processes for a list of cases (the
reproduction's runs): each case's result as it ends, the workers stopped
whatever happens."""

from __future__ import annotations

import multiprocessing

from .signals import signals_ignored
from .workers import default_jobs, prepare_workers, worker_init

__all__ = ["run_cases", "simulate_case", "WORKER_RUNS"]

# Runs per worker before it is replaced (Drake keeps about 5 MiB per run).
WORKER_RUNS = 20


def run_cases(cases, worker, *, jobs: int | None = None, progress: bool | None = False,
              on_result=None):
    """Run ``worker(case)`` for each of ``cases`` over ``jobs`` processes
    (:func:`simulate_case` simulates ``(scenario, controller, trajectory,
    duration)``); ``on_result(case, result)`` as each ends. ``progress``: a
    bar on stderr (None: when it is a terminal)."""
    jobs = default_jobs() if jobs is None else jobs
    bar = None
    if progress is not False:
        from ..output.progress import progress_bar

        bar = progress_bar(total=len(cases), desc="simulations", unit="run",
                           disable=None if progress is None else False)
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
                                                            initializer=worker_init)
            finished = pool.imap_unordered(_indexed, [(i, c, worker) for i, c in enumerate(cases)])
        for i, log in finished:
            results[i] = log
            if on_result:
                on_result(cases[i], log)
            if bar:
                bar.update()
    finally:
        if pool is not None:
            with signals_ignored():
                pool.terminate()
                pool.join()
        if bar:
            bar.close()
    return [results[i] for i in range(len(cases))]


def _indexed(item):
    i, case, worker = item
    return i, worker(case)


def simulate_case(case):
    """A worker for :func:`run_cases`: ``simulate`` of ``(scenario,
    controller, trajectory, duration)``."""
    from hpm.analysis.run.simulation import simulate

    scenario, controller, trajectory, duration = case
    return simulate(controller, trajectory, scenario, duration)
