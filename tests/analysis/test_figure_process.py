"""The figure process: what it draws is what the calling process draws, its
errors are raised where the figure was asked for, and whatever it cannot do
is done in the calling process.

Each check runs in a fresh interpreter, as the ``hpm`` command does: a test
worker runs threads of its own, and with other threads running the figure
process is, rightly, not forked."""

import os
import subprocess
import sys
import textwrap

import pytest

pytestmark = [pytest.mark.skipif(not hasattr(os, "fork"), reason="needs fork"),
              pytest.mark.xdist_group(name="both_cores")]  # starts interpreters


def _run(code: str, tmp_path) -> None:
    script = tmp_path / "check.py"
    script.write_text("import os, signal\n"
                      "from hpm.analysis.output.figure_process import FigureProcess\n"
                      + textwrap.dedent(code))
    for attempt in range(2):  # one more try on a machine too busy to start Python in time
        try:
            done = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                                  timeout=240, cwd=tmp_path)
            break
        except subprocess.TimeoutExpired:
            if attempt:
                raise
    assert done.returncode == 0, done.stderr[-3000:]
    assert done.stdout.strip().endswith("checked"), done.stdout


def test_it_runs_in_another_process_and_returns_the_result(tmp_path):
    _run("""
        with FigureProcess() as figures:
            assert figures.running
            pid = figures.submit(os.getpid)()
        assert pid != os.getpid() and not figures.running
        print("checked")
        """, tmp_path)


def test_the_tracking_figure_is_the_one_drawn_here(tmp_path):
    _run("""
        import matplotlib.image
        import numpy as np
        with FigureProcess() as figures:
            assert figures.running
            from hpm.analysis.run.figures import plot_tracking
            from hpm.analysis.run.simulation import simulate
            from hpm.plant.scenario import load_scenario

            log = simulate("ccpm_force", 1, load_scenario("paper"), 0.2)
            figures.submit(plot_tracking, log, "there.png", "t")()
        plot_tracking(log, "here.png", "t")
        there, here = matplotlib.image.imread("there.png"), matplotlib.image.imread("here.png")
        assert there.shape == here.shape and np.array_equal(there, here)
        print("checked")
        """, tmp_path)


def test_its_error_is_raised_where_the_figure_was_asked_for(tmp_path):
    _run("""
        with FigureProcess() as figures:
            assert figures.running
            wait = figures.submit(int, "not a number")
            try:
                wait()
            except ValueError as err:
                assert "not a number" in str(err)
            else:
                raise AssertionError("no error")
        print("checked")
        """, tmp_path)


def test_what_does_not_pickle_or_a_dead_process_is_drawn_here(tmp_path):
    _run("""
        with FigureProcess() as figures:
            assert figures.running
            assert figures.submit(lambda: os.getpid())() == os.getpid()
        with FigureProcess() as figures:
            os.kill(figures._pid, signal.SIGKILL)
            os.waitpid(figures._pid, 0)
            assert figures.submit(os.getpid)() == os.getpid()
        import threading
        threading.Thread(target=threading.Event().wait, args=(5,), daemon=True).start()
        assert not FigureProcess().running  # a fork would copy the other thread's locks
        print("checked")
        """, tmp_path)
