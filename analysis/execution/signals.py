"""Stopping signals: SIGTERM and SIGINT raise in the main thread, so that
``finally`` blocks stop workers and remove partial files, and are held off
while workers are being stopped."""

from __future__ import annotations

import contextlib
import signal
import threading

__all__ = ["Terminated", "SignalRecord", "stop_on_signals", "signals_ignored"]


class Terminated(BaseException):
    """SIGTERM arrived; like KeyboardInterrupt, it is no ``Exception``, so
    nothing on the way up swallows it."""

    def __init__(self, signum: int = signal.SIGTERM):
        super().__init__(signum)
        self.signum = signum


class SignalRecord:
    """The first stopping signal that arrived (``signum``, or None)."""

    signum: int | None = None
    holding: bool = False

    def exception(self) -> BaseException:
        return KeyboardInterrupt() if self.signum == signal.SIGINT else Terminated(self.signum)

    @contextlib.contextmanager
    def held(self):
        """A signal that arrives in the block is raised when it ends: an
        import it would cut short reports the cut as its own failure
        (pydrake logs "Could not initialize pydrake" beside the command's
        one line)."""
        self.holding = True
        try:
            yield
        finally:
            self.holding = False
        if self.signum is not None:
            raise self.exception()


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
        if not record.holding:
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


@contextlib.contextmanager
def signals_ignored():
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
