"""Sample timing of the closed loop, and convergence in the plant step."""

import dataclasses as dc

import numpy as np

from hpm.analysis.run.metrics import iae_mm_s
from hpm.analysis.run.simulation import simulate
from hpm.plant.parameters import Scenario

LENGTHS = ("l1_m", "l2_m", "l3_m")
MEASURED = ("l1_meas_m", "l2_meas_m", "l3_meas_m")


def _with_step(scenario, time_step):
    return dc.replace(scenario, simulation=dc.replace(scenario.simulation, time_step_s=time_step))


def _lead_s(log):
    """Least-squares time by which the true lengths lead the logged readings."""
    lengths, readings = log.columns(*LENGTHS)[20:], log.columns(*MEASURED)[20:]
    rates = np.gradient(log.columns(*LENGTHS), log.t, axis=0)[20:]
    return ((lengths - readings) * rates).sum(axis=0) / (rates ** 2).sum(axis=0)


def test_the_sensors_read_the_state_at_the_sample_instant():
    # Row t_k holds the true lengths at t_k and the reading the controller
    # holds then, taken at t_(k-1): one sample period apart, at any plant step.
    # A plant output sampled at the start of the step would make it 10 ms - h.
    for time_step in (1e-3, 5e-4):
        log = simulate("velocity", 1, _with_step(Scenario(name="paper"), time_step), 2.0)
        np.testing.assert_allclose(_lead_s(log), 0.01, atol=5e-5)


def test_halving_the_step_barely_changes_the_computed_force_iae():
    # Computed force leaves well under 1 mm s of error, so this is the most
    # step-sensitive figure. Start-of-step plant outputs changed it by about
    # 30 %, explicit damping and command events a rounding error off the step
    # grid by 1.5 % more; bound 1 %.
    base = Scenario(name="paper")
    full = iae_mm_s(simulate("velocity_force", 1, base, 3.0))
    half = iae_mm_s(simulate("velocity_force", 1, _with_step(base, 5e-4), 3.0))
    assert np.all(full < 1.0)
    np.testing.assert_allclose(half, full, rtol=0.01)


def test_every_event_lands_on_the_plant_step_grid_or_between_steps():
    # Plant steps plus one mid-step stop per sample, the command; the
    # readings and the contour error after them are on the grid. An event
    # meant for a step but a rounding error before it would take the
    # spool's input a step early: every stop must be on the grid or at a
    # command instant, half a step off it.
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import EventStatus

    from hpm.diagrams.variants import build_controller
    from hpm.plant.multibody import set_platform_state
    from hpm.systems.trajectories import PaperTrajectory

    for time_step in (1e-3, 5e-4):
        scenario = _with_step(Scenario(name="paper"), time_step)
        trajectory = PaperTrajectory(2)
        loop = build_controller("ccpm_force", trajectory, scenario, duration=1.0)
        context = loop.diagram.CreateDefaultContext()
        set_platform_state(loop.rig.model, loop.rig.model.plant.GetMyContextFromRoot(context),
                           trajectory.evaluate(0.0)[0])
        simulator = Simulator(loop.diagram, context)
        stops = []
        simulator.set_monitor(lambda c: stops.append(c.get_time()) or EventStatus.Succeeded())
        simulator.AdvanceTo(1.0)
        steps = np.array(stops[1:]) / time_step
        command = (steps - 0.5) % round(scenario.controller.sample_period_s / time_step)
        on_grid = np.abs(steps - np.round(steps)) < 1e-6
        at_command = np.abs(command - round(scenario.controller.computation_delay_s / time_step)
                            + 1.0) < 1e-6
        assert np.all(on_grid | at_command)
        assert np.sum(at_command) == 100
        # Each plant step once; a contour event an ulp off its step only
        # splits that stop in two, harmlessly: what it reads is held.
        assert len(np.unique(np.round(steps[on_grid]))) == round(1.0 / time_step)
