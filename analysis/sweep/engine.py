"""Sweeps and Monte Carlo: many runs of one sweep file, one results row each.

``sweep(spec, executor=...)`` runs every :class:`~hpm.analysis.sweep.spec.Run`
of a sweep on any :class:`concurrent.futures.Executor` (local processes or a
Dask cluster, :mod:`hpm.analysis.execution.executors`) and returns a
``pyarrow.Table`` with one row per run: the run's identity, the sampled
parameters (columns named by their dotted keys), ``status`` and ``message``,
every metric of metrics.json (lists as ``name_1``, ``name_2``, ...), and the
timing columns. A run that fails is a row with its status (``invalid``: the
sample or its path was refused before it ran; ``guard``: a runtime guard
stopped it; ``error``: anything else) and the message, and no metrics. A
run whose worker process dies (a signal, a crash, its memory cap) is an
``error`` row naming the cause; the runs of its batch that had ended are kept
and the rest run on a fresh worker, so a sweep never waits on a dead worker,
with or without ``timeout_s``.

With ``out``, ``results.partial.parquet`` is rewritten atomically as each
batch of runs ends; when every run has ended it becomes ``results.parquet``,
beside ``summary.html`` and its figures. ``resume=True`` keeps the rows
already there, so an interrupted sweep, resumed, gives the table an
uninterrupted one gives.
"""

from __future__ import annotations

import collections
import concurrent.futures as cf
import math
import resource
import time
from pathlib import Path

from ..errors import SimulationError
from .results import (PARTIAL, RESULTS, results_table,
                      resumed_rows, write_results)

__all__ = ["sweep", "run_batch"]

_IDENTITY = ("controller", "trajectory", "scenario", "duration_s")  # in metrics.json, not metrics


def _flatten(name: str, value, out: dict) -> None:
    if isinstance(value, (list, tuple)):
        for j, item in enumerate(value, start=1):
            _flatten(f"{name}_{j}", item, out)
    elif isinstance(value, dict):
        for key, item in value.items():
            _flatten(f"{name}.{key}", item, out)
    else:
        out[name] = value.item() if hasattr(value, "item") else value


def _job(spec, runs) -> dict:
    """What a worker needs for ``runs``: plain data only, so a Dask worker
    unpickles it without importing Drake."""
    labels = {run.trajectory for run in runs}
    return {
        "name": spec.name,
        "document": spec.scenario_document,
        "scenario_name": spec.scenario_name,
        "duration_s": spec.duration_s,
        "trajectories": {label: data for label, data in spec.trajectories if label in labels},
        "runs": [(r.index, r.sample, r.grid, r.controller, r.trajectory, r.values) for r in runs],
    }


def run_batch(job: dict) -> list[dict]:
    """Run each of ``job["runs"]`` (see :func:`_job`) here; one row per run.

    Every failure of a run is caught and kept in its row: a sweep never stops
    for one run."""
    from hpm.plant.errors import KinematicsError, ScenarioError
    from hpm.plant.scenario import apply_overrides, scenario_from_document
    from hpm.systems.trajectories import TrajectoryError, resolve_trajectory

    from ..execution.workers import report_partial
    from ..run.metrics import run_metrics
    from ..run.simulation import simulate

    rows = []
    for index, sample, grid, controller, label, values in job["runs"]:
        row = {"run": index, "sample": sample, "grid": grid, "controller": controller,
               "trajectory": label, **values}
        source = f"{job['name']} run {index}"
        trajectory = resolve_trajectory(job["trajectories"][label])
        start = time.perf_counter()
        metrics = {}
        try:
            document = apply_overrides(job["document"], values.items(), source)
            scenario = scenario_from_document(document, source, job["scenario_name"])
            log = simulate(controller, trajectory, scenario, job["duration_s"])
            metrics = run_metrics(log)
            status, message = "ok", ""
        except (ScenarioError, TrajectoryError, KinematicsError) as err:
            status, message = "invalid", str(err)
        except SimulationError as err:
            status, message = "guard", str(err)
        except Exception as err:  # kept in the row: one bad run must not end the sweep
            status, message = "error", f"{type(err).__name__}: {err}"
        row["status"], row["message"] = status, message
        for key, value in metrics.items():
            if key not in _IDENTITY:
                _flatten(key, value, row)
        row["wall_time_s"] = time.perf_counter() - start
        row["worker_peak_rss_MiB"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        rows.append(row)
        report_partial(row)  # kept if a later run kills this worker
    return rows


def _failed_row(run, message: str) -> dict:
    return {"run": run.index, "sample": run.sample, "grid": run.grid,
            "controller": run.controller, "trajectory": run.trajectory, **run.values,
            "status": "error", "message": message}


def _batches(pending, size: int):
    return [pending[i:i + size] for i in range(0, len(pending), size)]


class _Tasks:
    """The batches of runs on an executor, no more in flight than its
    ``workers`` (when it says): on Dask a task waiting on a worker is counted
    as lost with it when another task kills that worker, so none waits there. When a batch's
    worker dies (killed, crashed, out of memory) the run it was on is a
    failed row naming the cause, the rows it had handed back are kept, and
    the rest of the batch runs on a fresh worker; a batch that failed
    otherwise is run again one run per task."""

    def __init__(self, spec, executor):
        self.spec, self.executor = spec, executor
        self.futures: dict = {}
        self.waiting: collections.deque = collections.deque()

    def add(self, batch, first: bool = False) -> None:
        """``batch`` to run, after those waiting or (``first``) before them."""
        self.waiting.appendleft(batch) if first else self.waiting.append(batch)

    def fill(self) -> None:
        """Submit waiting batches while the executor has a worker free."""
        workers = getattr(self.executor, "workers", None)  # on Dask, those alive now
        slots = len(self.waiting) + len(self.futures) if workers is None else max(1, workers)
        while self.waiting and len(self.futures) < slots:
            batch = self.waiting.popleft()
            self.futures[self.executor.submit(run_batch, _job(self.spec, batch))] = batch

    def __bool__(self) -> bool:
        return bool(self.futures or self.waiting)

    def finished(self, timeout_s) -> list[list[dict]]:
        """The rows of each batch that ends next (waiting at most
        ``timeout_s``, None: for ever)."""
        done, _ = cf.wait(self.futures, timeout=timeout_s, return_when=cf.FIRST_COMPLETED)
        if not done:
            raise TimeoutError(f"sweep '{self.spec.name}': no batch of runs ended in "
                               f"{timeout_s} s")
        out = []
        for future in done:
            batch = self.futures.pop(future)
            try:
                out.append(future.result())
            except Exception as err:  # its worker died
                out.append(self._after(batch, err))
        self.fill()
        return out

    def _after(self, batch, err) -> list[dict]:
        """The rows of ``batch`` known once its task failed with ``err``; what
        is still to run waits to run again."""
        from ..execution.executors import WorkerDied, failure_message

        kept = list(getattr(err, "partial", ()))[:len(batch)]
        if isinstance(err, WorkerDied) and [r["run"] for r in kept] == \
                [run.index for run in batch[:len(kept)]]:
            if len(kept) == len(batch):  # it died after its last run
                return kept
            if batch[len(kept) + 1:]:
                self.add(batch[len(kept) + 1:], first=True)
            return kept + [_failed_row(batch[len(kept)], failure_message(err))]
        if len(batch) > 1:  # which run failed is not known: each again, alone
            for run in reversed(batch):
                self.add([run], first=True)
            return []
        return [_failed_row(batch[0], failure_message(err))]

    def cancel(self) -> None:
        self.waiting.clear()
        for future in self.futures:
            future.cancel()


def sweep(spec, executor: cf.Executor | None = None, *, out=None, resume: bool = False,
          progress: bool = False, runs_per_task: int | None = None,
          timeout_s: float | None = None, summary: bool = True):
    """Run every run of ``spec`` and return the results table.

    Parameters
    ----------
    spec : SweepSpec
        From :func:`hpm.analysis.sweep.spec.load_sweep`.
    executor : concurrent.futures.Executor, optional
        Where batches of runs execute (default: a
        :class:`~hpm.analysis.execution.executors.ProcessExecutor` over the cores).
        Its ``runs_per_task`` and ``workers`` attributes, when present, size
        the batches and bound those in flight.
    out : path, optional
        Folder for ``results.parquet`` (and the partial file while running)
        and, with ``summary``, ``summary.html`` and its figures.
    resume : bool
        Keep the rows of an earlier, interrupted or finished, sweep in ``out``.
    progress : bool
        A progress bar on stderr: runs done, failed, the time left.
    runs_per_task : int, optional
        Runs per task; each task runs in a process of its own.
    timeout_s : float, optional
        Give up (``TimeoutError``) when no batch ends for this long [s].

    Returns
    -------
    pyarrow.Table
        One row per run, ordered by ``run``.
    """
    from ..execution.executors import open_executor

    runs = spec.runs()
    out = Path(out) if out is not None else None
    rows = _prepare_out(out, spec, runs, resume) if out is not None else []
    done = {row["run"] for row in rows}
    pending = [run for run in runs if run.index not in done]
    if executor is None:
        with open_executor() as owned:
            return _execute(spec, owned, runs, rows, pending, out, progress, runs_per_task,
                            timeout_s, summary)
    return _execute(spec, executor, runs, rows, pending, out, progress, runs_per_task,
                    timeout_s, summary)


def _prepare_out(out: Path, spec, runs, resume: bool) -> list[dict]:
    """Make ``out`` ready for ``spec``'s results: the rows kept when resuming
    (as a partial table), no stale temporary file, no ``results.parquet``
    until the sweep is whole."""
    out.mkdir(parents=True, exist_ok=True)
    for stale in out.glob(".results*.tmp.parquet"):  # a write cut short by a kill
        stale.unlink(missing_ok=True)
    rows = []
    if resume:
        rows = resumed_rows(out, spec, runs)
        if rows and (out / RESULTS).exists():
            write_results(results_table(rows, spec, len(runs)), out / PARTIAL)
    else:
        (out / PARTIAL).unlink(missing_ok=True)
    (out / RESULTS).unlink(missing_ok=True)  # only a whole sweep is called results
    return rows


def _execute(spec, executor, runs, rows, pending, out, progress, size, timeout_s, summary):
    from ..execution.executors import RUNS_PER_TASK

    size = size or getattr(executor, "runs_per_task", RUNS_PER_TASK)
    workers = max(1, int(getattr(executor, "workers", 1)))
    # at least about four tasks per worker, so the last ones end together
    size = max(1, min(size, math.ceil(len(pending) / (4 * workers)))) if pending else 1
    failed = sum(row["status"] != "ok" for row in rows)
    bar = None
    if progress:
        from ..output.progress import progress_bar

        bar = progress_bar(total=len(runs), initial=len(rows), desc=spec.name, unit="run")
        bar.set_postfix(failed=failed)
    tasks = _Tasks(spec, executor)
    try:
        for batch in _batches(pending, size):
            tasks.add(batch)
        tasks.fill()
        while tasks:
            for new in tasks.finished(timeout_s):
                rows.extend(new)
                failed += sum(row["status"] != "ok" for row in new)
                if bar:
                    bar.update(len(new))
                    bar.set_postfix(failed=failed)
            if out is not None:
                write_results(results_table(rows, spec, len(runs)), out / PARTIAL)
    except BaseException:
        tasks.cancel()
        raise
    finally:
        if bar:
            bar.close()
    table = results_table(rows, spec, len(runs))
    if out is not None:
        write_results(table, out / RESULTS)
        (out / PARTIAL).unlink(missing_ok=True)
        if summary:
            from .summary import write_summary

            write_summary(table, spec, out)
    return table
