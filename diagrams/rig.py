"""The physical part of every diagram: plant, hydraulic actuators, sensors."""

from __future__ import annotations

import dataclasses as dc

from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import MatrixGain

from plant.multibody import RigModel, add_rig_plant
from plant.parameters import Scenario
from systems.hydraulics import HydraulicActuator, actuator_constants
from systems.sensors import StrokeSensors

__all__ = ["RigBlocks", "add_rig"]


@dc.dataclass
class RigBlocks:
    model: RigModel
    actuator: HydraulicActuator
    sensors: StrokeSensors
    piston_state: MatrixGain
    platform_state: MatrixGain

    @property
    def plant(self):
        return self.model.plant


def add_rig(builder: DiagramBuilder, scenario: Scenario, *, time_step: float | None = None,
            sensor_lead: float | None = None) -> RigBlocks:
    """Add the rig (plant with counterbalance, ``hydraulic_actuator``,
    ``stroke_sensors``) to ``builder``. The actuator's ``valve_command`` input
    is left for the controller.

    ``sensor_lead`` [s]: how long before each controller tick the sensors
    sample (default one plant step).
    """
    rig = scenario.rig
    dt = scenario.simulation.time_step_s if time_step is None else time_step
    model = add_rig_plant(builder, rig, dt)
    plant = model.plant
    piston = builder.AddNamedSystem("piston_state", MatrixGain(model.stroke_selector()))
    platform = builder.AddNamedSystem("platform_state", MatrixGain(model.platform_selector()))
    builder.Connect(plant.get_state_output_port(), piston.get_input_port())
    builder.Connect(plant.get_state_output_port(), platform.get_input_port())
    actuator = builder.AddNamedSystem(
        "hydraulic_actuator",
        HydraulicActuator(actuator_constants(rig.valve, rig.cylinder, rig.friction, rig.geometry), dt))
    builder.Connect(piston.get_output_port(), actuator.get_input_port_piston_state())
    builder.Connect(actuator.get_output_port_actuator_force(), plant.get_actuation_input_port())
    sensors = builder.AddNamedSystem(
        "stroke_sensors", StrokeSensors(rig.sensors, lead=dt if sensor_lead is None else sensor_lead))
    builder.Connect(piston.get_output_port(), sensors.get_input_port_piston_state())
    return RigBlocks(model, actuator, sensors, piston, platform)
