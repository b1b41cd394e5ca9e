"""The nonlinear rig driven open loop by a sine on one valve, and the sine
fit of its response: what the linear model's frequency response is checked
against (tests only)."""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Adder, ConstantVectorSource, Sine, VectorLogSink

from hpm.analysis.design.plant_model import check_pose, check_supported, holding_command
from hpm.diagrams.rig import add_rig
from hpm.plant.kinematics import inverse_kinematics
from hpm.plant.multibody import set_platform_state, static_equilibrium_forces
from hpm.plant.parameters import Scenario
from hpm.systems.hydraulics import rig_actuator_constants


def open_loop_sine_run(scenario: Scenario, pose, cylinder: int, frequency_hz: float,
                       amplitude_V: float, duration: float):
    """The nonlinear rig (:func:`hpm.diagrams.rig.add_rig`: plant, actuator,
    sensors, as the closed loops use them) at ``pose``, driven open loop by
    its holding command plus a sine of ``amplitude_V`` at ``frequency_hz`` on
    valve ``cylinder`` (0 to N - 1).

    Returns ``(t [s], lengths [m] (n, N))`` at every plant step.
    """
    check_supported(scenario)
    pose = check_pose(pose, scenario)
    rig = scenario.rig
    dt = scenario.simulation.time_step_s
    constants = rig_actuator_constants(rig)
    builder = DiagramBuilder()
    blocks = add_rig(builder, scenario)
    model, actuator = blocks.model, blocks.actuator
    held = holding_command(constants, static_equilibrium_forces(model, pose))
    hold = builder.AddSystem(ConstantVectorSource(held))
    legs = rig.legs
    amplitudes = np.zeros(legs)
    amplitudes[cylinder] = amplitude_V
    sine = builder.AddSystem(Sine(amplitudes, np.full(legs, 2.0 * math.pi * frequency_hz),
                                  np.zeros(legs), legs))
    command = builder.AddSystem(Adder(2, legs))
    builder.Connect(hold.get_output_port(), command.get_input_port(0))
    builder.Connect(sine.get_output_port(0), command.get_input_port(1))
    builder.Connect(command.get_output_port(), blocks.valve_command_input())
    log = builder.AddSystem(VectorLogSink(model.plant.num_multibody_states(), dt))
    builder.Connect(model.plant.get_state_output_port(), log.get_input_port())
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    set_platform_state(model, model.plant.GetMyMutableContextFromRoot(context), pose)
    actuator.set_steady_state(actuator.GetMyMutableContextFromRoot(context), held,
                              np.concatenate([inverse_kinematics(pose, rig), np.zeros(legs)]))
    simulator = Simulator(diagram, context)
    simulator.AdvanceTo(duration)
    data = log.FindLog(context)
    lengths = data.data().T @ model.stroke_selector()[:legs].T
    return data.sample_times(), lengths


def sine_fit(t, y, frequency_hz: float, start: float, extra_rates=()):
    """Complex amplitude ``a + j b`` of ``y ~ a sin(w t) + b cos(w t)`` [y units]
    by least squares over ``t >= start``, beside a constant, a ramp and
    ``exp(r t)`` for each real rate ``r`` [1/s] in ``extra_rates``."""
    keep = np.asarray(t) >= start
    t, y = np.asarray(t)[keep], np.asarray(y)[keep]
    w = 2.0 * math.pi * frequency_hz
    columns = [np.sin(w * t), np.cos(w * t), np.ones_like(t), t - t[0]]
    columns += [np.exp(r * (t - t[0])) for r in extra_rates]
    coefficients, *_ = np.linalg.lstsq(np.column_stack(columns), y, rcond=None)
    # sin(wt + phi) = sin wt cos phi + cos wt sin phi: amplitude e^{j phi}.
    return complex(coefficients[0], coefficients[1])
