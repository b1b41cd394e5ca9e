"""The fit's progress lines: what they say, and that they keep coming."""

import io
import time

from hpm.analysis.fit.progress import FitProgress


class Clock:
    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now


def test_a_line_says_the_phase_count_best_and_time_left():
    clock, stream = Clock(), io.StringIO()
    progress = FitProgress(stream=stream, every_s=10.0, heartbeat_s=20.0, clock=clock)
    progress.update(planned=40, phase="resuming", done=10)  # 10 from the checkpoint
    clock.now += 90.0
    progress.update(phase="CMA-ES generation 3", done=16, best=0.01234567)
    # 6 evaluations in 90 s this session: 15 s each, 24 left
    assert stream.getvalue().splitlines()[-1] == (
        "fit: CMA-ES generation 3, 16/40 evaluations, best 0.01235, 1 min 30 s elapsed, "
        "about 6 min 00 s left")
    lines = len(stream.getvalue().splitlines())
    clock.now += 5.0
    progress.update(done=17)  # within every_s of the last line, same phase: no line
    assert len(stream.getvalue().splitlines()) == lines
    progress.update(phase="done", done=40)
    assert stream.getvalue().splitlines()[-1] == ("fit: done, 40/40 evaluations, best 0.01235, "
                                                  "1 min 35 s elapsed")


def test_the_heartbeat_writes_while_nothing_ends():
    stream = io.StringIO()
    with FitProgress(10, stream=stream, every_s=0.1, heartbeat_s=0.3) as progress:
        progress.update(phase="CMA-ES generation 1", done=0)
        time.sleep(1.6)
    lines = stream.getvalue().splitlines()
    assert 4 <= len(lines) <= 7, lines  # the phase's line, then one per 0.3 s
    assert all(line.startswith("fit: CMA-ES generation 1, 0/10 evaluations") for line in lines)
    time.sleep(0.5)
    assert stream.getvalue().splitlines() == lines  # the heartbeat stops with the context
