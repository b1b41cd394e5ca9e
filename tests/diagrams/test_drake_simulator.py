"""A controller variant is a Diagram that runs right in Drake's own Simulator:
its default context is the consistent initial state, and a plain
``Simulator(loop.diagram).AdvanceTo(T)`` gives the log ``simulate()`` gives,
to the bit."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from hpm.analysis.run import run_log, simulate
from hpm.diagrams import CONTROLLERS, build_controller
from hpm.plant import load_scenario
from hpm.plant.kinematics import inverse_kinematics
from hpm.plant.multibody import constraint_gaps, platform_state
from hpm.systems import PaperTrajectory

PAPER = load_scenario("paper")


@pytest.mark.parametrize("trajectory", [1, 2])
@pytest.mark.parametrize("controller", CONTROLLERS)
def test_drakes_simulator_on_the_diagram_gives_simulates_log(controller, trajectory):
    loop = build_controller(controller, PaperTrajectory(trajectory), PAPER, duration=2.0)
    simulator = Simulator(loop.diagram)  # its own default context, nothing set by hand
    simulator.AdvanceTo(2.0)
    ours = run_log(loop, simulator.get_context())
    reference = simulate(controller, trajectory, PAPER, 2.0)
    assert ours.data.shape == reference.data.shape == (201, len(reference.data[0]))
    assert ours.data.tobytes() == reference.data.tobytes()


def test_the_default_context_is_the_rig_at_rest_at_the_first_pose():
    """Before any step: the platform at the trajectory's first pose, the ball
    constraints closed to rounding, the sensors holding those lengths; after
    initialization the valve law holds the command its inputs give and the
    actuator's spool sits at it."""
    trajectory = PaperTrajectory(2)
    scenario = load_scenario("realistic")
    loop = build_controller("ccpm_force", trajectory, scenario, duration=1.0)
    context = loop.diagram.CreateDefaultContext()
    model = loop.rig.model
    plant_context = model.plant.GetMyContextFromRoot(context)
    q, q_dot = platform_state(model, plant_context)
    q0 = trajectory.evaluate(0.0)[0]
    np.testing.assert_array_equal(q, q0)
    np.testing.assert_array_equal(q_dot, np.zeros(3))
    assert np.max(constraint_gaps(model, plant_context)) < 1e-12
    sensors = loop.rig.sensors
    reading = sensors.get_output_port_measured_lengths().Eval(
        sensors.GetMyContextFromRoot(context))
    # realistic: 0.1 mm quantisation and seeded noise on the reading.
    np.testing.assert_allclose(reading, inverse_kinematics(q0, scenario.rig),
                               atol=0.05e-3 + 4 * 0.05e-3)
    simulator = loop.make_simulator()
    context = simulator.get_context()
    law = loop.valve_law
    held = law.get_output_port_valve_command().Eval(law.GetMyContextFromRoot(context))
    np.testing.assert_array_equal(held, law.compute(law.GetMyContextFromRoot(context)))
    spool, pressure = loop.rig.actuator.spool_and_pressure(
        loop.rig.actuator.GetMyContextFromRoot(context))
    np.testing.assert_array_equal(spool, np.clip(held, -10.0, 10.0))
    assert pressure is not None and np.all(np.abs(pressure) <= 1.0e6)
