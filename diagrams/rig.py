"""The physical part of every diagram: plant, hydraulic actuators, sensors."""

from __future__ import annotations

import dataclasses as dc

import numpy as np

from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import MatrixGain

from hpm.plant.multibody import RigModel, add_rig_plant
from hpm.plant.parameters import Scenario
from hpm.systems.hydraulics import (
    HydraulicActuator,
    SteadyValveActuator,
    actuator_constants,
    damping_coefficient,
    supports_primitives,
)
from hpm.systems.sensors import IdealStrokeSensors, StrokeSensors, make_stroke_sensors

__all__ = ["RigBlocks", "add_rig", "implicit_damping"]


@dc.dataclass
class RigBlocks:
    model: RigModel
    actuator: HydraulicActuator | SteadyValveActuator
    sensors: StrokeSensors | IdealStrokeSensors
    # Lengths and rates of the pistons, (6); None when no block needs them.
    piston_state: MatrixGain | None

    @property
    def plant(self):
        return self.model.plant

    def valve_command_input(self):
        return self.actuator.get_input_port_valve_command()

    def actuator_force_output(self):
        """The actuator's force to the plant [N]; :meth:`cylinder_force` makes
        the cylinder force of it."""
        return self.actuator.get_output_port_actuator_force()

    def cylinder_force(self, actuator_force, velocity) -> np.ndarray:
        """Cylinder forces [N] from logged ``actuator_force`` and piston
        ``velocity`` [m/s]: the damping the plant applies itself included."""
        return self.actuator.cylinder_force(actuator_force, velocity)


def implicit_damping(scenario: Scenario):
    """``(share, stroke_damping)``: the share of the steady valve's damping the
    plant applies implicitly, and that damping [N s/m] per stroke joint for
    :func:`add_rig_plant` (None when the share is 0). Only the steady law
    without Coulomb friction, which is linear in the piston speed, leaves its
    damping to the plant; otherwise (0, None)."""
    rig = scenario.rig
    constants = actuator_constants(rig.valve, rig.cylinder, rig.friction, rig.geometry)
    share = (scenario.simulation.implicit_damping_share if supports_primitives(constants)
             else 0.0)
    return share, (share * damping_coefficient(constants) if share > 0.0 else None)


def add_rig(builder: DiagramBuilder, scenario: Scenario, *,
            time_step: float | None = None) -> RigBlocks:
    """Add the rig (plant with counterbalance, ``hydraulic_actuator``,
    ``stroke_sensors``) to ``builder``. The actuator's ``valve_command`` input
    is left for the controller.

    The steady actuator without Coulomb friction is linear in the piston
    speed and is built from Drake's primitive systems
    (:class:`SteadyValveActuator`); the other models are the
    :class:`HydraulicActuator` LeafSystem. Built from primitives, its damping
    is applied by the plant:
    ``simulation.implicit_damping_share`` of it at the end-of-step speed, the
    rest at the start-of-step speed (the trapezoidal rule at 0.5); see
    :func:`implicit_damping`.
    """
    rig = scenario.rig
    dt = scenario.simulation.time_step_s if time_step is None else time_step
    constants = actuator_constants(rig.valve, rig.cylinder, rig.friction, rig.geometry)
    share, stroke_damping = implicit_damping(scenario)
    # The plant applies all the damping: `share` of it on the end-of-step
    # speed, the rest on the start-of-step speed (the trapezoidal rule at
    # 0.5). Applied there, the actuator needs no speed input.
    start_of_step = (None if stroke_damping is None
                     else (1.0 - share) * damping_coefficient(constants))
    model = add_rig_plant(builder, rig, dt, stroke_damping=stroke_damping,
                          start_of_step_damping=start_of_step)
    plant = model.plant
    if supports_primitives(constants):
        actuator = builder.AddSystem(SteadyValveActuator(
            constants, dt, explicit_share=1.0 if stroke_damping is None else 0.0))
    else:
        actuator = builder.AddNamedSystem("hydraulic_actuator", HydraulicActuator(constants, dt))
    builder.Connect(actuator.get_output_port_actuator_force(), plant.get_actuation_input_port())
    # When the actuator needs no piston speeds, ideal sensors select the
    # lengths from the plant's state themselves: one block fewer at every step.
    sensors = builder.AddNamedSystem("stroke_sensors", make_stroke_sensors(
        rig.sensors, state_selector=(model.stroke_selector()[:3]
                                     if actuator.get_input_port_piston_state() is None else None)))
    piston = None
    if sensors.get_input_port_piston_state() is None:
        builder.Connect(plant.get_state_output_port(), sensors.get_input_port())
    else:
        piston = builder.AddNamedSystem("piston_state", MatrixGain(model.stroke_selector()))
        builder.Connect(plant.get_state_output_port(), piston.get_input_port())
        builder.Connect(piston.get_output_port(), sensors.get_input_port_piston_state())
        if actuator.get_input_port_piston_state() is not None:
            builder.Connect(piston.get_output_port(), actuator.get_input_port_piston_state())
    return RigBlocks(model, actuator, sensors, piston)
