"""What a fit says while it runs: the phase, the evaluations done of those
planned, the best objective so far, the time spent and an estimate of the
time left, one line at a time.

A line is written when an evaluation ends (at most every ``every_s``) and, so
that a long calibration or a slow worker never leaves the terminal silent, at
least every ``heartbeat_s`` from a thread of its own. The estimate is the
time per evaluation so far, this session, times the evaluations left of the
plan (the budget, or one generation if that is more, and the analysis at the
optimum): a search that CMA-ES stops early ends sooner.
"""

from __future__ import annotations

import math
import sys
import threading
import time

__all__ = ["FitProgress"]


def _duration(seconds: float) -> str:
    seconds = max(0, round(seconds))
    if seconds < 60:
        return f"{seconds} s"
    if seconds < 3600:
        return f"{seconds // 60} min {seconds % 60:02d} s"
    return f"{seconds // 3600} h {seconds // 60 % 60:02d} min"


class FitProgress:
    """Progress lines of one fit on ``stream`` (default stderr); a context
    manager that runs the heartbeat while it is open.

    ``update(phase=, done=, best=, planned=)`` is called by the search (any
    thread); ``done`` counts evaluations (cached ones included, as the budget
    does), ``planned`` those the fit makes at most."""

    def __init__(self, planned: int = 0, *, stream=None, every_s: float = 10.0,
                 heartbeat_s: float = 20.0, clock=time.monotonic):
        self.planned = int(planned)
        self.stream = sys.stderr if stream is None else stream
        self.every_s, self.heartbeat_s, self.clock = every_s, heartbeat_s, clock
        self.phase, self.done, self.best = "starting", 0, math.inf
        self._first_done = None  # evaluations already done when this session began
        self._start = clock()
        self._last = -math.inf
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = None

    def __enter__(self) -> FitProgress:
        self._thread = threading.Thread(target=self._beat, name="fit-progress", daemon=True)
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)

    def update(self, *, phase: str | None = None, done: int | None = None,
               best: float | None = None, planned: int | None = None) -> None:
        with self._lock:
            if planned is not None:
                self.planned = int(planned)
            changed_phase = phase is not None and phase != self.phase
            if phase is not None:
                self.phase = phase
            if done is not None:
                if self._first_done is None:  # the search's first report: where it starts
                    self._first_done = int(done)
                self.done = int(done)
            if best is not None and best < self.best:
                self.best = float(best)
            if changed_phase or self.clock() - self._last >= self.every_s:
                self._write()

    def line(self) -> str:
        """The progress as one line (no newline)."""
        elapsed = self.clock() - self._start
        parts = [f"fit: {self.phase}", f"{self.done}/{self.planned} evaluations"]
        if math.isfinite(self.best):
            parts.append(f"best {self.best:.4g}")
        parts.append(f"{_duration(elapsed)} elapsed")
        fresh = self.done - (self._first_done or 0)
        if fresh > 0 and self.done < self.planned:
            parts.append(f"about {_duration(elapsed / fresh * (self.planned - self.done))} left")
        return ", ".join(parts)

    def _write(self) -> None:
        self._last = self.clock()
        try:
            print(self.line(), file=self.stream, flush=True)
        except (OSError, ValueError):  # a closed or broken stream stops the lines, not the fit
            self._stop.set()

    def _beat(self) -> None:
        while not self._stop.wait(min(self.heartbeat_s, self.every_s, 5.0)):
            with self._lock:
                if self.clock() - self._last >= self.heartbeat_s:
                    self._write()
