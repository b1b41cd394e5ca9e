"""Stopping signals: SIGTERM and SIGINT raise in the main thread, so that
``finally`` blocks stop workers and remove partial files, and are held off
while workers are being stopped."""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
import time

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

    def exception(self) -> BaseException:
        return KeyboardInterrupt() if self.signum == signal.SIGINT else Terminated(self.signum)


@contextlib.contextmanager
def stop_on_signals():
    """While the block runs, SIGTERM raises :class:`Terminated` and SIGINT
    KeyboardInterrupt, so ``finally`` blocks stop workers and remove partial
    files; the :class:`SignalRecord` it yields keeps the signal, because a
    C++ binding that is converting arguments when the exception is raised
    reports a TypeError instead. A signal that arrives while a module is
    being imported is raised once the import is done: an extension module
    cut off while it loads cannot be loaded again, and pydrake logs its own
    interrupted start. A signal ignored before (``nohup``) stays ignored.
    Only the main thread can install handlers."""
    record = SignalRecord()
    if threading.current_thread() is not threading.main_thread():
        yield record
        return
    done, held = threading.Event(), []

    def handler(signum, frame):
        if record.signum is None:
            record.signum = signum
        if _importing(frame) and (not held or time.monotonic() - held[0] < _HOLD_S):
            if not held:
                held.append(time.monotonic())
                _again_later(signum, done)
            return
        done.set()
        raise record.exception()

    def unraisable(info):
        # Raised where Python cannot raise (a finaliser, a callback), the stop
        # is lost there and printed; the record raises it again after.
        if not isinstance(info.exc_value, (KeyboardInterrupt, Terminated)):
            default_hook(info)

    previous = {}
    for signum in (signal.SIGINT, signal.SIGTERM):
        if signal.getsignal(signum) is not signal.SIG_IGN:
            previous[signum] = signal.signal(signum, handler)
    default_hook, sys.unraisablehook = sys.unraisablehook, unraisable
    try:
        yield record
    finally:
        done.set()
        sys.unraisablehook = default_hook
        for signum, old in previous.items():
            signal.signal(signum, old)


def _importing(frame) -> bool:
    """Whether ``frame`` runs inside an import (importlib's frames are on its stack)."""
    while frame is not None:
        if frame.f_code.co_filename.startswith("<frozen importlib._bootstrap"):
            return True
        frame = frame.f_back
    return False


# How often a signal held off during an import is sent again, and for how
# long it is held off at most (an import that never ends) [s].
_AGAIN_S = 0.02
_HOLD_S = 10.0


def _again_later(signum: int, done: threading.Event) -> None:
    """Send ``signum`` to this process again every :data:`_AGAIN_S` until its
    handler has raised (``done``): it lands outside the import."""
    def resend():
        while not done.wait(_AGAIN_S):
            os.kill(os.getpid(), signum)

    threading.Thread(target=resend, name="hpm-signal-again", daemon=True).start()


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
