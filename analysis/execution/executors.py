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

import asyncio
import concurrent.futures as cf
import contextlib
import io
import multiprocessing
import os
import pickle
import signal
import subprocess
import sys
import threading

from ..errors import EngineError
from .allocator import environment
from .workers import (WATCH_INTERVAL_S, default_jobs, default_memory_cap_MiB, partial_sink,
                      prepare_workers, report_partial, resident_MiB, worker_init)

__all__ = ["ProcessExecutor", "WorkerDied", "DaskExecutor", "run_isolated", "run_watched",
           "report_partial", "failure_message", "local_cluster", "open_executor", "RUNS_PER_TASK",
           "DASK_RUNS_PER_TASK", "LOST_WORKER_RETRIES", "SCHEDULER_TIMEOUT_S"]

# Runs per task on local processes: Drake keeps about 5 MiB per run, so a
# worker stays near 500 MiB.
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
# Dask's own answer to a lost worker (its scheduler's allowed-failures): the
# task runs once more on another worker, then fails with KilledWorker and its
# runs are failed rows. A run that crashes its own process is not retried:
# it would crash again.
LOST_WORKER_RETRIES = 1
# How long a Dask scheduler has to answer, and to have a worker [s]: an
# address where nothing listens is an error, not a wait.
SCHEDULER_TIMEOUT_S = 5.0


class ProcessExecutor(cf.Executor):
    """``jobs`` worker processes; each task runs in a process forked for it
    alone, so a task of at most ``runs_per_task`` runs bounds a worker's
    memory, and a worker that dies (killed,
    a crash in Drake, or stopped here when its resident memory passes
    ``max_memory_MiB``, default :func:`default_memory_cap_MiB`) fails its own
    task only: its future raises :class:`WorkerDied` and the other tasks go on."""

    def __init__(self, jobs: int | None = None, *, runs_per_task: int = RUNS_PER_TASK,
                 max_memory_MiB: float | None = None):
        prepare_workers()  # once, inherited by every fork

        self.workers = default_jobs() if jobs is None else int(jobs)
        self.runs_per_task = runs_per_task
        self.max_memory_MiB = (default_memory_cap_MiB(self.workers) if max_memory_MiB is None
                               else float(max_memory_MiB))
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
        with self._lock:
            if self._closed:
                raise cf.CancelledError()
            # Under the lock: no other child is forked while this one's end of
            # the pipe is open here, or it would keep the pipe open past this
            # child's death and the wait below would not end.
            receiver, sender = self._context.Pipe(duplex=False)
            child = self._context.Process(target=_serve_forked, args=(sender, fn, args, kwargs),
                                          daemon=True)
            child.start()
            sender.close()
            self._children.add(child)
        try:
            ok, value = self._answer(child, receiver)
        finally:
            receiver.close()
            with self._lock:
                self._children.discard(child)
        if not ok:
            raise value
        return value

    def _answer(self, child, receiver):
        """The child's answer ``(ok, value)``, its resident memory watched
        meanwhile; raises :class:`WorkerDied`, with the parts it handed back
        (:func:`report_partial`), when it ends without one or passes the cap."""
        partial = []
        while True:
            if not receiver.poll(WATCH_INTERVAL_S):  # True at a message or at its end
                resident = resident_MiB(child.pid)
                if resident is not None and resident > self.max_memory_MiB:
                    child.kill()
                    child.join()
                    raise WorkerDied(-signal.SIGKILL, memory=(resident, self.max_memory_MiB),
                                     partial=partial)
                continue
            try:
                kind, *message = receiver.recv()
            except EOFError:  # the child ended without an answer
                child.join()
                raise WorkerDied(child.exitcode, partial=partial) from None
            if kind == "done":
                child.join()
                return message
            partial.append(message[0])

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
    """A worker process ended before it returned its task's result: killed
    (``exitcode`` the negative signal number), crashed, or stopped because
    its resident memory passed the cap (``memory``: resident and cap [MiB]).
    ``partial`` holds what the task handed back before
    (:func:`report_partial`), in order."""

    def __init__(self, exitcode, memory: tuple | None = None, detail: str = "",
                 partial=()):
        if memory is not None:
            how = (f"stopped at {memory[0]:.0f} MiB resident, above the memory cap of "
                   f"{memory[1]:.0f} MiB per run")
        elif exitcode is not None and exitcode < 0:
            try:
                name = f" ({signal.Signals(-exitcode).name})"
            except ValueError:
                name = ""
            how = f"killed by signal {-exitcode}{name} before returning its result"
        else:
            how = f"exited with status {exitcode} before returning its result"
        super().__init__(f"worker process {how}" + (f": {detail}" if detail else ""))
        self.exitcode, self.memory, self.detail = exitcode, memory, detail
        self.partial = list(partial)

    def __reduce__(self):  # a Dask worker sends it back pickled
        return type(self), (self.exitcode, self.memory, self.detail, self.partial)


def failure_message(err: BaseException) -> str:
    """One line for a result row whose task failed for its worker, not its
    runs: a :class:`WorkerDied`, Dask's ``KilledWorker`` (its worker lost
    once more than :data:`LOST_WORKER_RETRIES` allows), anything else."""
    if isinstance(err, WorkerDied):
        return str(err)
    if type(err).__name__ == "KilledWorker":  # its own text is five sentences and a link
        tries = getattr(err, "allowed_failures", LOST_WORKER_RETRIES) + 1
        return (f"worker failed: the Dask worker running it was lost, {tries} times "
                "(KilledWorker)")
    return "worker failed: " + " ".join(f"{type(err).__name__}: {err}".split())


def _serve(fn, args, kwargs, send) -> None:
    """Run ``fn(*args, **kwargs)`` here, each part it reports
    (:func:`~hpm.analysis.execution.workers.report_partial`) and then its
    answer handed to ``send`` as ``("partial", item)`` and ``("done", ok,
    value)``."""
    partial_sink(lambda item: send(("partial", item)))
    try:
        result = (True, fn(*args, **kwargs))
    except Exception as err:  # handed back to the caller, which raises it
        result = (False, err)
    try:
        send(("done", *result))
    except Exception as err:  # an exception whose class cannot be rebuilt from its args
        send(("done", False, RuntimeError(f"{type(result[1]).__name__}: {result[1]} ({err})")))


def _serve_forked(sender, fn, args, kwargs):
    worker_init()  # Ctrl-C is the parent's to handle; end with the parent
    _serve(fn, args, kwargs, sender.send)
    sender.close()


class DaskExecutor(cf.Executor):
    """Tasks on a Dask cluster through ``client``, each run by
    :func:`run_watched` in a fresh process on its worker, whose resident
    memory may reach ``max_memory_MiB`` (default: each Dask worker's own
    memory limit, or its machine's share)."""

    def __init__(self, client, *, runs_per_task: int = DASK_RUNS_PER_TASK,
                 max_memory_MiB: float | None = None):
        self.client = client
        self.runs_per_task = runs_per_task
        self.max_memory_MiB = max_memory_MiB
        self._executor = client.get_executor(pure=False)

    @property
    def workers(self) -> int:
        """The cluster's worker threads now (it may grow, or lose one)."""
        return max(1, sum(self.client.nthreads().values()))

    def submit(self, fn, /, *args, **kwargs):
        return self._executor.submit(run_watched, self.max_memory_MiB, fn, *args, **kwargs)

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False):
        self._executor.shutdown(wait=wait and not cancel_futures)


def run_isolated(fn, *args, **kwargs):
    """``fn(*args, **kwargs)`` in a fresh ``python -m hpm.analysis.execution.executors``
    process of this interpreter, started on the allocator ``hpm`` starts on
    (:mod:`hpm.analysis.execution.allocator`: a Dask worker may itself run on
    any); its memory goes with it. Its memory cap is the default
    (:func:`run_watched`)."""
    return run_watched(None, fn, *args, **kwargs)


def _task_memory_cap() -> float:
    """The cap of a task on this machine: the Dask worker's memory limit
    when it runs on one that has one, or the machine's share for one worker."""
    try:
        from distributed import get_worker

        limit = get_worker().memory_manager.memory_limit
    except (ImportError, ValueError, AttributeError):  # not on a Dask worker
        limit = None
    return limit / 2**20 if limit else default_memory_cap_MiB(1)


def run_watched(max_memory_MiB: float | None, fn, *args, **kwargs):
    """:func:`run_isolated` with the fresh process's resident memory watched:
    past ``max_memory_MiB`` (None: :func:`_task_memory_cap`) it is stopped.
    Raises :class:`WorkerDied` when the process is stopped, killed or crashes
    before it answers."""
    cap = _task_memory_cap() if max_memory_MiB is None else float(max_memory_MiB)
    payload = pickle.dumps((fn, args, kwargs), protocol=pickle.HIGHEST_PROTOCOL)
    proc = subprocess.Popen([sys.executable, "-m", "hpm.analysis.execution.executors"],
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, env=environment()[0])
    try:
        out, err, memory = _watch(proc, payload, cap)
    finally:
        if proc.poll() is None:  # interrupted here: the process goes too
            proc.kill()
            proc.communicate()
    partial, answer = _frames(out)
    if answer is None or memory is not None:
        tail = " | ".join(err.decode(errors="replace").strip().splitlines()[-3:])
        raise WorkerDied(proc.returncode, memory=memory, detail="" if memory else tail,
                         partial=partial)
    ok, value = answer
    if not ok:
        raise value
    return value


def _watch(proc, payload: bytes, cap: float):
    """``proc``'s output and error once it ends, reading its resident memory
    meanwhile: ``(out, err, None)``, or with ``(resident, cap)`` [MiB] when it
    was stopped for passing ``cap``."""
    given = payload
    while True:
        try:
            return (*proc.communicate(given, timeout=WATCH_INTERVAL_S), None)
        except subprocess.TimeoutExpired:
            given = None  # written already, or being written
            resident = resident_MiB(proc.pid)
            if resident is not None and resident > cap:
                proc.kill()
                return (*proc.communicate(), (resident, cap))


def _frames(out: bytes):
    """The parts a task's process reported and its answer (None when it
    ended before one), read from its output; a frame cut short by its end
    is dropped."""
    stream, partial = io.BytesIO(out), []
    while True:
        try:
            kind, *message = pickle.load(stream)
        except Exception:  # the end, or a frame cut short
            return partial, None
        if kind == "done":
            return partial, message
        partial.append(message[0])


def _serve_one() -> int:
    worker_init()  # ends with its Dask worker
    result_stream = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)  # anything the run prints goes to stderr, not into the result
    fn, args, kwargs = pickle.loads(sys.stdin.buffer.read())

    def send(frame):
        result_stream.write(pickle.dumps(frame, protocol=pickle.HIGHEST_PROTOCOL))
        result_stream.flush()

    _serve(fn, args, kwargs, send)
    return 0


@contextlib.contextmanager
def local_cluster(workers: int, *, timeout_s: float = 120.0,
                  runs_per_task: int = DASK_RUNS_PER_TASK, max_memory_MiB: float | None = None,
                  dashboard: str | None = None):
    """A Dask ``LocalCluster`` of ``workers`` single-threaded worker processes
    on 127.0.0.1, as a :class:`DaskExecutor`; closed on exit. A task whose
    worker is lost runs once more (:data:`LOST_WORKER_RETRIES`). ``dashboard``
    (``HOST:PORT``): serve Dask's dashboard there and say where on stderr."""
    import logging

    import dask
    from distributed import Client, LocalCluster

    cluster = client = None
    cap = default_memory_cap_MiB(workers) if max_memory_MiB is None else max_memory_MiB
    try:
        with dask.config.set({**QUIET_CLUSTER,
                              "distributed.scheduler.allowed-failures": LOST_WORKER_RETRIES}):
            # Its workers' own logs say what the rows say (a worker lost, restarted).
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                   host="127.0.0.1", dashboard_address=dashboard,
                                   silence_logs=logging.CRITICAL, timeout=timeout_s)
        client = Client(cluster, timeout=timeout_s)
        client.wait_for_workers(workers, timeout=timeout_s)
        if dashboard is not None:
            _say_dashboard(client)
        yield DaskExecutor(client, runs_per_task=runs_per_task, max_memory_MiB=cap)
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
               max_memory_MiB: float | None = None, dashboard: str | None = None):
    """The Dask cluster at ``address``: an error within
    :data:`SCHEDULER_TIMEOUT_S` when nothing answers there or it has no worker."""
    from distributed import Client

    def unanswered(err):
        return EngineError(f"--scheduler = {address!r}: no Dask scheduler answered within "
                           f"{SCHEDULER_TIMEOUT_S:g} s ({type(err).__name__})")

    try:
        # Client() waits for ever on a peer that accepts but never answers as
        # a scheduler does (any other server): asked once, with a deadline.
        asyncio.run(asyncio.wait_for(_identity(address), SCHEDULER_TIMEOUT_S))
    except Exception as err:  # a timeout, a refusal, an answer not in Dask's protocol
        raise unanswered(err) from None
    try:
        client = Client(address, timeout=SCHEDULER_TIMEOUT_S)
    except (OSError, TimeoutError) as err:
        raise unanswered(err) from None
    try:
        try:
            client.wait_for_workers(1, timeout=SCHEDULER_TIMEOUT_S)
        except (OSError, TimeoutError):
            raise EngineError(f"--scheduler = {address!r}: the scheduler has no worker "
                              f"(none joined within {SCHEDULER_TIMEOUT_S:g} s)") from None
        if dashboard is not None:
            _say_dashboard(client)
        yield DaskExecutor(client, runs_per_task=runs_per_task, max_memory_MiB=max_memory_MiB)
    finally:
        client.close(timeout=timeout_s)


async def _identity(address: str) -> dict:
    from distributed.core import rpc

    scheduler = rpc(address, timeout=SCHEDULER_TIMEOUT_S)
    try:
        return await scheduler.identity()
    finally:
        await scheduler.close_rpc()


@contextlib.contextmanager
def open_executor(*, jobs: int | None = None, dask_local: int | None = None,
                  scheduler: str | None = None, timeout_s: float = 120.0,
                  runs_per_task: int | None = None, max_memory_MiB: float | None = None,
                  dashboard: str | None = None):
    """The executor a command line asks for: local processes (``jobs``, the
    default), a Dask ``LocalCluster`` of ``dask_local`` workers, or the Dask
    cluster whose scheduler is at ``scheduler`` (``tcp://HOST:PORT``); runs
    per task by default each engine's own (:data:`RUNS_PER_TASK` locally,
    :data:`DASK_RUNS_PER_TASK` on Dask), and a worker's resident memory
    capped at ``max_memory_MiB`` (default from the machine). ``dashboard``:
    Dask's dashboard at that ``HOST:PORT`` (a local cluster), or the
    scheduler's own, its address printed."""
    size = {} if runs_per_task is None else {"runs_per_task": runs_per_task}
    size["max_memory_MiB"] = max_memory_MiB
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
