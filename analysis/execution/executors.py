"""Where a study's runs execute: local processes or a Dask cluster, behind one
:class:`concurrent.futures.Executor` interface.

Drake 1.51 never frees a diagram holding Python systems (about 5 MiB a run,
drake#23930), so every engine runs a batch of at most ``runs_per_task`` runs
in a process that ends with the batch:

- :class:`ProcessExecutor` forks a fresh worker from this process for each
  batch (the imported Drake is inherited, nothing is imported per batch);
- :class:`DaskExecutor` runs each batch in a fresh Python process started by
  the Dask worker (:func:`run_isolated`), since a Dask worker is never
  replaced by itself. The task carries only plain data and references to
  ``hpm`` functions: every worker's Python must have the same ``hpm``
  installed (``pip install`` of the same checkout or wheel, as on this machine).
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import multiprocessing
import os
import pickle
import subprocess
import sys
import threading

from .allocator import environment
from .workers import default_jobs, prepare_workers

__all__ = ["ProcessExecutor", "WorkerDied", "DaskExecutor", "run_isolated", "local_cluster", "open_executor",
           "RUNS_PER_TASK", "DASK_RUNS_PER_TASK"]

# The process pool (hpm.analysis.execution.pool) replaces its workers after as many.
RUNS_PER_TASK = 20
# A Dask task starts a fresh interpreter (about 1.1 s to import Drake and the
# project, where a forked worker inherits them): over 50 runs that is 3 % of
# the task's time, over 20 it was 7 %. Drake keeps about 5 MiB per run, so a
# task's process stays near 450 MiB.
DASK_RUNS_PER_TASK = 50

# Idle, the two workers of a LocalCluster take 6.6 % of one core with Dask's
# defaults and 4.2 % with these (scheduler and client 3.8 % either way; see
# benchmarks/README.md): a worker whose tasks each run in a process of their
# own needs neither the 100 ms memory checks nor the 10 ms thread profile.
QUIET_CLUSTER = {
    "distributed.worker.memory.monitor-interval": "2s",
    "distributed.admin.system-monitor.interval": "2s",
    "distributed.worker.profile.enabled": False,
}


class ProcessExecutor(cf.Executor):
    """``jobs`` worker processes; each task runs in a process forked for it
    alone, so a task of at most ``runs_per_task`` runs bounds a worker's
    memory as the reproduction's pool does, and a worker that dies (killed,
    out of memory, a crash in Drake) fails its own task only: its future
    raises :class:`WorkerDied` and the other tasks go on."""

    def __init__(self, jobs: int | None = None, *, runs_per_task: int = RUNS_PER_TASK):
        prepare_workers()  # once, inherited by every fork

        self.workers = default_jobs() if jobs is None else int(jobs)
        self.runs_per_task = runs_per_task
        self._context = multiprocessing.get_context("fork")
        self._threads = cf.ThreadPoolExecutor(self.workers, thread_name_prefix="hpm-worker")
        self._lock = threading.Lock()
        self._children: set = set()
        self._closed = False

    def submit(self, fn, /, *args, **kwargs):
        with self._lock:
            if self._closed:
                raise RuntimeError("cannot submit after shutdown")
            return self._threads.submit(self._run_forked, fn, args, kwargs)

    def _run_forked(self, fn, args, kwargs):
        receiver, sender = self._context.Pipe(duplex=False)
        child = self._context.Process(target=_serve_forked, args=(sender, fn, args, kwargs),
                                      daemon=True)
        with self._lock:
            if self._closed:
                raise cf.CancelledError()
            child.start()
            self._children.add(child)
        sender.close()
        try:
            try:
                ok, value = receiver.recv()
            except EOFError:  # the child ended without an answer
                child.join()
                raise WorkerDied(child.exitcode) from None
            child.join()
        finally:
            receiver.close()
            with self._lock:
                self._children.discard(child)
        if not ok:
            raise value
        return value

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False):
        with self._lock:
            if self._closed:
                return
            self._closed = True
            if not wait or cancel_futures:
                for child in self._children:
                    child.kill()
        self._threads.shutdown(wait=wait or cancel_futures,
                               cancel_futures=cancel_futures or not wait)


class WorkerDied(RuntimeError):
    """A worker process ended before it returned its task's result."""

    def __init__(self, exitcode):
        how = (f"killed by signal {-exitcode}" if exitcode is not None and exitcode < 0
               else f"exited with status {exitcode}")
        super().__init__(f"worker process {how} before returning its result")
        self.exitcode = exitcode


def _serve_forked(sender, fn, args, kwargs):
    try:
        result = (True, fn(*args, **kwargs))
    except Exception as err:  # handed back to the caller, which raises it
        result = (False, err)
    try:
        sender.send(result)
    except Exception as err:  # an exception whose class cannot be rebuilt from its args
        sender.send((False, RuntimeError(f"{type(result[1]).__name__}: {result[1]} ({err})")))
    sender.close()


class DaskExecutor(cf.Executor):
    """Tasks on a Dask cluster through ``client``, each run by
    :func:`run_isolated` in a fresh process on its worker."""

    def __init__(self, client, *, runs_per_task: int = DASK_RUNS_PER_TASK):
        self.client = client
        self.runs_per_task = runs_per_task
        self.workers = max(1, sum(w.get("nthreads", 1) for w in
                                  client.scheduler_info()["workers"].values()))
        self._executor = client.get_executor(pure=False)

    def submit(self, fn, /, *args, **kwargs):
        return self._executor.submit(run_isolated, fn, *args, **kwargs)

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False):
        self._executor.shutdown(wait=wait and not cancel_futures)


def run_isolated(fn, *args, **kwargs):
    """``fn(*args, **kwargs)`` in a fresh ``python -m hpm.analysis.execution.executors``
    process of this interpreter, started on the allocator ``hpm`` starts on
    (:mod:`hpm.analysis.execution.allocator`: a Dask worker may itself run on
    any); its memory goes with it."""
    payload = pickle.dumps((fn, args, kwargs), protocol=pickle.HIGHEST_PROTOCOL)
    proc = subprocess.run([sys.executable, "-m", "hpm.analysis.execution.executors"], input=payload,
                          capture_output=True, check=False, env=environment()[0])
    if proc.returncode != 0 or not proc.stdout:
        tail = proc.stderr.decode(errors="replace").strip().splitlines()[-5:]
        raise RuntimeError(f"worker process exited with status {proc.returncode}: "
                           + " | ".join(tail))
    ok, value = pickle.loads(proc.stdout)
    if not ok:
        raise value
    return value


def _serve_one() -> int:
    result_stream = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)  # anything the run prints goes to stderr, not into the result
    fn, args, kwargs = pickle.loads(sys.stdin.buffer.read())
    try:
        result = (True, fn(*args, **kwargs))
    except Exception as err:  # handed back to the caller, which raises it
        result = (False, err)
    try:
        data = pickle.dumps(result, protocol=pickle.HIGHEST_PROTOCOL)
    except Exception as err:  # an exception whose class cannot be rebuilt from its args
        data = pickle.dumps((False, RuntimeError(f"{type(result[1]).__name__}: {result[1]} "
                                                 f"({err})")))
    result_stream.write(data)
    result_stream.flush()
    return 0


@contextlib.contextmanager
def local_cluster(workers: int, *, timeout_s: float = 120.0,
                  runs_per_task: int = DASK_RUNS_PER_TASK, dashboard: str | None = None):
    """A Dask ``LocalCluster`` of ``workers`` single-threaded worker processes
    on 127.0.0.1, as a :class:`DaskExecutor`; closed on exit. ``dashboard``
    (``HOST:PORT``): serve Dask's dashboard there and say where on stderr."""
    import logging

    import dask
    from distributed import Client, LocalCluster

    cluster = client = None
    try:
        with dask.config.set(QUIET_CLUSTER):
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                   host="127.0.0.1", dashboard_address=dashboard,
                                   silence_logs=logging.ERROR, timeout=timeout_s)
        client = Client(cluster, timeout=timeout_s)
        client.wait_for_workers(workers, timeout=timeout_s)
        if dashboard is not None:
            _say_dashboard(client)
        yield DaskExecutor(client, runs_per_task=runs_per_task)
    finally:
        if client is not None:
            client.close(timeout=timeout_s)
        if cluster is not None:
            cluster.close(timeout=timeout_s)


def _say_dashboard(client) -> None:
    link = client.dashboard_link if "dashboard" in client.scheduler_info().get(
        "services", {}) else None
    print(f"Dask dashboard: {link}" if link else "Dask dashboard: the scheduler serves none "
          "(install bokeh where it runs)", file=sys.stderr, flush=True)


@contextlib.contextmanager
def _scheduler(address: str, timeout_s: float, runs_per_task: int = DASK_RUNS_PER_TASK,
               dashboard: str | None = None):
    from distributed import Client

    client = Client(address, timeout=timeout_s)
    if dashboard is not None:
        _say_dashboard(client)
    try:
        yield DaskExecutor(client, runs_per_task=runs_per_task)
    finally:
        client.close(timeout=timeout_s)


@contextlib.contextmanager
def open_executor(*, jobs: int | None = None, dask_local: int | None = None,
                  scheduler: str | None = None, timeout_s: float = 120.0,
                  runs_per_task: int | None = None, dashboard: str | None = None):
    """The executor a command line asks for: local processes (``jobs``, the
    default), a Dask ``LocalCluster`` of ``dask_local`` workers, or the Dask
    cluster whose scheduler is at ``scheduler`` (``tcp://HOST:PORT``); runs
    per task by default each engine's own (:data:`RUNS_PER_TASK` locally,
    :data:`DASK_RUNS_PER_TASK` on Dask). ``dashboard``: Dask's dashboard at
    that ``HOST:PORT`` (a local cluster), or the scheduler's own, its address
    printed."""
    size = {} if runs_per_task is None else {"runs_per_task": runs_per_task}
    if dask_local is not None:
        with local_cluster(dask_local, timeout_s=timeout_s, dashboard=dashboard, **size) as ex:
            yield ex
    elif scheduler is not None:
        with _scheduler(scheduler, timeout_s, dashboard=dashboard, **size) as ex:
            yield ex
    else:
        executor = ProcessExecutor(jobs, **size)
        try:
            yield executor
        except BaseException:
            executor.shutdown(cancel_futures=True)
            raise
        executor.shutdown()


if __name__ == "__main__":
    from hpm.analysis.execution.allocator import settle as _settle_allocator

    _settle_allocator(dict(os.environ))  # started by run_isolated on its allocator
    sys.exit(_serve_one())
