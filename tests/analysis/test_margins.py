"""The loops' frequency response: python-control's own values, to the bit."""

import math

import control
import numpy as np
import pytest

from hpm.analysis.design.margins import frequency_response, loop_at_input, loop_margins
from hpm.analysis.design.plant_model import controller_model, path_tangent, rig_linear_model
from hpm.plant.scenario import load_scenario
from hpm.systems.trajectories import PaperTrajectory


def _control(loop, frequencies_hz):
    z = np.exp(2j * math.pi * np.asarray(frequencies_hz, float) * loop.dt)
    return np.asarray(loop(z)).reshape(-1)


@pytest.fixture(scope="module")
def loops():
    paper = load_scenario("paper")
    model = rig_linear_model(paper, np.array([0.70, 0.05, -0.04]))
    tangent = path_tangent(PaperTrajectory(1), paper.rig, 1.0)
    return [control.series(model.sampled, controller_model(paper, ccpm=ccpm, tangent=tangent))
            for ccpm in (False, True)]


def test_the_response_is_python_controls_to_the_bit(loops):
    nyquist = 0.5 / loops[0].dt
    grid = np.concatenate([np.logspace(-4, math.log10(nyquist), 400), [0.37, nyquist]])
    for loop in loops:
        np.testing.assert_array_equal(frequency_response(loop, grid), _control(loop, grid))
        for i in range(3):
            siso = loop_at_input(loop, i)
            assert siso.nstates >= 2
            np.testing.assert_array_equal(frequency_response(siso, grid), _control(siso, grid))
            np.testing.assert_array_equal(frequency_response(siso, [12.3]), _control(siso, [12.3]))


def test_at_a_pole_the_response_is_python_controls():
    integrator = control.ss([[1.0, 0.0], [0.0, 0.5]], [[1.0], [1.0]], [[1.0, 1.0]], [[0.0]],
                            dt=0.01)
    with pytest.warns(RuntimeWarning, match="singular matrix"):
        expected = _control(integrator, [0.0, 5.0])
    with pytest.warns(RuntimeWarning, match="singular matrix"):
        np.testing.assert_array_equal(frequency_response(integrator, [0.0, 5.0]), expected)
    assert np.isinf(expected[0].real) and np.isfinite(expected[1])


def test_the_margins_are_those_of_python_controls_response(loops, monkeypatch):
    siso = loop_at_input(loops[1], 0)
    fast = loop_margins(siso)
    import hpm.analysis.design.margins as margins

    monkeypatch.setattr(margins, "frequency_response", _control)
    assert loop_margins(siso) == fast
