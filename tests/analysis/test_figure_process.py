"""The figure process: what it draws is what the calling process draws, its
errors are raised where the figure was asked for, and whatever it cannot do
is done in the calling process."""

import os
import signal
import threading

import numpy as np
import pytest

from hpm.analysis.output.figure_process import FigureProcess

pytestmark = pytest.mark.skipif(not hasattr(os, "fork"), reason="needs fork")


def _fork_allowed():
    if threading.active_count() != 1:
        pytest.skip("other threads run in this test process: the figure is drawn here")


def test_it_runs_in_another_process_and_returns_the_result():
    _fork_allowed()
    with FigureProcess() as figures:
        assert figures.running
        pid = figures.submit(os.getpid)()
    assert pid != os.getpid() and not figures.running


def test_the_tracking_figure_is_the_one_drawn_here(tmp_path):
    import matplotlib.image

    from hpm.analysis.run.figures import plot_tracking
    from hpm.analysis.run.simulation import simulate
    from hpm.plant.scenario import load_scenario

    _fork_allowed()
    log = simulate("ccpm_force", 1, load_scenario("paper"), 0.2)
    with FigureProcess() as figures:
        assert figures.running
        figures.submit(plot_tracking, log, tmp_path / "there.png", "t")()
    plot_tracking(log, tmp_path / "here.png", "t")
    there, here = (matplotlib.image.imread(tmp_path / f"{n}.png") for n in ("there", "here"))
    assert there.shape == here.shape and np.array_equal(there, here)


def test_its_error_is_raised_where_the_figure_was_asked_for():
    _fork_allowed()
    with FigureProcess() as figures:
        wait = figures.submit(int, "not a number")
        with pytest.raises(ValueError, match="not a number"):
            wait()


def test_what_does_not_pickle_or_a_dead_process_is_drawn_here():
    _fork_allowed()
    with FigureProcess() as figures:
        assert figures.submit(lambda: os.getpid())() == os.getpid()
    with FigureProcess() as figures:
        os.kill(figures._pid, signal.SIGKILL)
        os.waitpid(figures._pid, 0)
        assert figures.submit(os.getpid)() == os.getpid()
