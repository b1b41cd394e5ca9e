"""Figures drawn beside the run: a process forked as a command starts imports
matplotlib while the command builds and runs its simulation, then draws the
one figure it is sent.

matplotlib's import and a run's tracking figure are about as long as a short
run itself; on a machine with a second core they need not wait for it. The
process is an optimisation only: without ``fork``, with other threads running
(a fork would copy their locks), or when the job does not pickle, the figure
is drawn in the calling process, and a process that dies draws nothing and
the figure is drawn here instead.
"""

from __future__ import annotations

import os
import pickle
import signal
import threading

__all__ = ["FigureProcess"]


def _read_all(fd: int) -> bytes:
    chunks = []
    while chunk := os.read(fd, 1 << 16):
        chunks.append(chunk)
    return b"".join(chunks)


def _serve(jobs: int, done: int) -> None:
    """The forked process: import matplotlib, run the one job, reply, exit
    without the parent's exit handlers or buffers."""
    status = 1
    try:
        # The command's own process answers Ctrl-C; this one ends with its pipe.
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        from .plots import pyplot

        pyplot()
        payload = _read_all(jobs)
        if payload:
            function, args, kwargs = pickle.loads(payload)
            try:
                reply = ("ok", function(*args, **kwargs))
            except Exception as err:  # noqa: BLE001 - handed to the parent to raise
                reply = ("error", err)
            try:
                data = pickle.dumps(reply)
            except Exception:  # noqa: BLE001 - an unpicklable error or result
                data = pickle.dumps(("error", RuntimeError(repr(reply[1]))))
            _write_all(done, data)
        status = 0
    finally:
        os._exit(status)


def _write_all(fd: int, data: bytes) -> None:
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view):]


class FigureProcess:
    """A process that has matplotlib imported by the time a figure is asked
    for. ``submit(function, *args)`` runs ``function`` there (a module-level
    function, its arguments picklable); one figure per process. ``close()`` (or leaving the ``with``
    block) ends the process at once."""

    def __init__(self, start: bool = True):
        self._pid = self._jobs = self._done = None
        if not (start and hasattr(os, "fork") and threading.active_count() == 1):
            return
        jobs_r = jobs_w = done_r = done_w = None
        try:
            jobs_r, jobs_w = os.pipe()
            done_r, done_w = os.pipe()
            pid = os.fork()
        except OSError:
            for fd in (jobs_r, jobs_w, done_r, done_w):
                if fd is not None:
                    os.close(fd)
            return
        if pid == 0:
            os.close(jobs_w)
            os.close(done_r)
            _serve(jobs_r, done_w)
        os.close(jobs_r)
        os.close(done_w)
        self._pid, self._jobs, self._done = pid, jobs_w, done_r

    @property
    def running(self) -> bool:
        return self._pid is not None

    def submit(self, function, *args, **kwargs):
        """Start ``function(*args, **kwargs)`` there; returns a call that waits
        for it and returns its result or raises its error."""
        if self._pid is not None:
            try:
                payload = pickle.dumps((function, args, kwargs))
            except Exception:  # noqa: BLE001 - e.g. a trajectory made of a lambda
                payload = None
            if payload is not None:
                try:
                    _write_all(self._jobs, payload)
                    os.close(self._jobs)
                    self._jobs = None
                    return lambda: self._result(function, args, kwargs)
                except OSError:  # the process is gone
                    pass
            self.close()
        result = function(*args, **kwargs)
        return lambda: result

    def _result(self, function, args, kwargs):
        try:
            reply = _read_all(self._done)
        except OSError:
            reply = b""
        self.close()
        if not reply:  # the process died: draw here
            return function(*args, **kwargs)
        status, value = pickle.loads(reply)
        if status == "error":
            raise value
        return value

    def close(self) -> None:
        pid, fds = self._pid, (self._jobs, self._done)
        if pid is None:
            return
        self._pid = self._jobs = self._done = None
        for fd in fds:
            if fd is not None:
                os.close(fd)
        try:
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
        except (ProcessLookupError, ChildProcessError):  # reaped already
            pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    def __del__(self):
        if getattr(self, "_pid", None) is not None:
            self.close()
