"""The physical part of every diagram: plant, hydraulic actuators, sensors."""

from __future__ import annotations

import dataclasses as dc

import numpy as np

from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import MatrixGain

from hpm.plant.dynamics import RigDynamicsModel, inverse_dynamics
from hpm.plant.kinematics import inverse_kinematics
from hpm.plant.multibody import (RigModel, add_rig_geometry, add_rig_plant, set_default_pose,
                                 set_platform_state, static_equilibrium_forces)
from hpm.plant.parameters import ReducedPlant, Scenario
from hpm.systems.hydraulics import (
    HydraulicActuator,
    SteadyValveActuator,
    add_actuator,
    damping_coefficient,
    plant_damping,
    rig_actuator_constants,
)
from hpm.systems.reduced_plant import ReducedRigModel, ReducedRigPlant, add_reduced_plant
from hpm.systems.sensors import IdealStrokeSensors, StrokeSensors, make_stroke_sensors

__all__ = ["RigBlocks", "add_rig", "implicit_damping"]


@dc.dataclass
class RigBlocks:
    """The rig's blocks in a diagram. With the reduced plant
    (``simulation.plant: !ReducedPlant``) one block is both the actuator and
    the plant (:class:`~hpm.systems.reduced_plant.ReducedRigPlant`)."""

    model: RigModel | ReducedRigModel
    actuator: HydraulicActuator | SteadyValveActuator | ReducedRigPlant
    sensors: StrokeSensors | IdealStrokeSensors
    # Lengths and rates of the pistons, (2 legs); None when no block needs them.
    piston_state: MatrixGain | None
    _scene: object = dc.field(default=None, init=False, repr=False)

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

    @property
    def reduced(self) -> bool:
        """Whether the plant is the reduced one."""
        return isinstance(self.model, ReducedRigModel)

    def set_platform_state(self, context, q, q_dot=None) -> None:
        """The platform at ``(q, q_dot)`` in ``context`` (the diagram's), every
        leg following it."""
        plant_context = self.plant.GetMyMutableContextFromRoot(context)
        if self.reduced:
            self.plant.set_platform_state(plant_context, q, q_dot)
        else:
            set_platform_state(self.model, plant_context, q, q_dot)

    def static_equilibrium_forces(self, q) -> np.ndarray:
        """Cylinder forces [N] that hold the platform still at ``q``: from the
        MultibodyPlant's own gravity, or for the reduced plant from the
        dynamics it steps (the same to 1e-9, tests/plant/test_dynamics.py)."""
        if self.reduced:
            return inverse_dynamics(RigDynamicsModel.from_rig(self.model.rig), q)
        return static_equilibrium_forces(self.model, q)

    def scene_graph(self, builder: DiagramBuilder):
        """The scene a visualizer draws: the MultibodyPlant's own, or for the
        reduced plant one posed by its state (added to ``builder`` once)."""
        if not self.reduced:
            return self.model.scene_graph
        if self._scene is None:
            self._scene = add_rig_geometry(builder, self.model.rig,
                                           self.plant.get_state_output_port()).scene_graph
        return self._scene


def implicit_damping(scenario: Scenario):
    """``(share, stroke_damping)``: the share of the actuator's damping the
    plant applies implicitly and that damping [N s/m] per stroke joint
    (None when none), from :func:`hpm.systems.hydraulics.plant_damping`."""
    rig = scenario.rig
    constants = rig_actuator_constants(rig)
    damping = plant_damping(rig.actuator, constants)["stroke_damping"]
    if damping is None:
        return 0.0, None
    return float(np.mean(damping / damping_coefficient(constants))), damping


def add_rig(builder: DiagramBuilder, scenario: Scenario, *, time_step: float | None = None,
            initial_pose=None) -> RigBlocks:
    """Add the rig (plant with counterbalance, ``hydraulic_actuator``,
    ``stroke_sensors``) to ``builder``. The actuator's ``valve_command`` input
    is left for the controller. With ``initial_pose`` (the platform's
    coordinates), the default state is the rig at rest there: every joint
    and the sensors' reading.

    The actuator model (``rig.actuator``) decides the damping the plant
    applies and its block (:func:`hpm.systems.hydraulics.plant_damping`,
    :func:`hpm.systems.hydraulics.add_actuator`).
    """
    rig = scenario.rig
    dt = scenario.simulation.time_step_s if time_step is None else time_step
    constants = rig_actuator_constants(rig)
    reduced = isinstance(scenario.simulation.plant, ReducedPlant)
    if reduced:
        model = add_reduced_plant(builder, scenario, constants, dt, initial_pose)
    else:
        model = add_rig_plant(builder, rig, dt, **plant_damping(rig.actuator, constants))
    initial_lengths = None
    if initial_pose is not None:
        if not reduced:
            set_default_pose(model, initial_pose)
        initial_lengths = inverse_kinematics(initial_pose, rig)
    plant = model.plant
    pistons = []

    def piston_state():
        # One block gives the lengths and rates to whichever needs them.
        if not pistons:
            pistons.append(builder.AddNamedSystem("piston_state",
                                                  MatrixGain(model.stroke_selector())))
            builder.Connect(plant.get_state_output_port(), pistons[0].get_input_port())
        return pistons[0].get_output_port()

    actuator = plant if reduced else add_actuator(builder, rig.actuator, constants, dt, plant,
                                                  piston_state)
    # When the actuator needs no piston speeds, ideal sensors select the
    # lengths (and the rates, for a filter) from the plant's state
    # themselves: one block fewer at every step.
    sensors = builder.AddNamedSystem("stroke_sensors", make_stroke_sensors(
        rig.sensors, legs=rig.legs, state_selector=(model.stroke_selector()
                                     if actuator.get_input_port_piston_state() is None else None),
        time_step=dt, initial_lengths=initial_lengths))
    if sensors.get_input_port_piston_state() is None:
        builder.Connect(plant.get_state_output_port(), sensors.get_input_port())
    else:
        builder.Connect(piston_state(), sensors.get_input_port_piston_state())
    return RigBlocks(model, actuator, sensors, pistons[0] if pistons else None)
