"""The rig as a closed-chain MultibodyPlant (discrete, SAP).

Joint tree: world -z-> support (prismatic z) -beta-> support yoke (revolute
about y) -alpha-> platform (revolute about x), so the platform orientation is
exactly ``R_y(beta) R_x(alpha)`` (eq. 5); the support itself is massless.
Each leg: world -universal-> barrel -prismatic along the barrel axis-> piston,
whose tip is held to the platform joint point by a ball constraint (as in
Drake's strandbeest example). The prismatic coordinate is the cylinder length
``l_i`` measured from the base joint to the tip; one actuator per prismatic
joint applies the cylinder force along the leg. Joint limits on the prismatic
joints are the cylinders' end stops.
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np
from pydrake.geometry import Box, Cylinder as CylinderShape, SceneGraph
from pydrake.math import RigidTransform
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlant, MultibodyPlantConfig
from pydrake.multibody.tree import (
    FixedOffsetFrame,
    PrismaticJoint,
    RevoluteJoint,
    RotationalInertia,
    SpatialInertia,
    UniversalJoint,
)
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import AffineSystem

from .inertia import BodyMass, cylinder_mass, piston_mass, platform_mass
from .kinematics import base_points, jacobian, platform_points
from .legs import leg_motion
from .parameters import GRAVITY, Rig

__all__ = [
    "RigModel",
    "add_rig_plant",
    "set_platform_state",
    "set_default_pose",
    "platform_state",
    "stroke_state",
    "velocity_map",
    "static_equilibrium_forces",
    "constraint_gaps",
]

_BLUE = np.array([0.25, 0.45, 0.75, 1.0])
_GREY = np.array([0.6, 0.6, 0.62, 1.0])
_STEEL = np.array([0.82, 0.82, 0.85, 1.0])
_ORANGE = np.array([0.9, 0.55, 0.2, 1.0])


@dc.dataclass
class RigModel:
    """Handles into the plant built by :func:`add_rig_plant`."""

    rig: Rig
    plant: MultibodyPlant
    scene_graph: SceneGraph
    z_joint: PrismaticJoint
    beta_joint: RevoluteJoint
    alpha_joint: RevoluteJoint
    universal_joints: list
    stroke_joints: list
    platform: object
    cylinders: list
    pistons: list
    # The one system feeding the applied-generalized-force input: the
    # counterbalance and the start-of-step damping (None with neither).
    applied_force: AffineSystem | None = None

    # The selectors, built once (each build is some twenty calls into the plant).
    _selectors: dict = dc.field(default_factory=dict, init=False, repr=False, compare=False)

    def stroke_selector(self) -> np.ndarray:
        """``(6, nx)`` matrix taking the plant state to ``[l (3), l_dot (3)]`` (read-only)."""
        return self._selector("stroke", self.stroke_joints)

    def platform_selector(self) -> np.ndarray:
        """``(6, nx)`` matrix taking the plant state to ``[q (3), q_dot (3)]`` (read-only)."""
        return self._selector("platform", (self.z_joint, self.alpha_joint, self.beta_joint))

    def _selector(self, key: str, joints) -> np.ndarray:
        sel = self._selectors.get(key)
        if sel is None:
            nq = self.plant.num_positions()
            sel = np.zeros((6, nq + self.plant.num_velocities()))
            for i, joint in enumerate(joints):
                sel[i, joint.position_start()] = 1.0
                sel[3 + i, nq + joint.velocity_start()] = 1.0
            sel.setflags(write=False)
            self._selectors[key] = sel
        return sel

    def counterbalance_generalized_force(self) -> np.ndarray:
        tau = np.zeros(self.plant.num_velocities())
        tau[self.z_joint.velocity_start()] = self.rig.support.counterbalance_force_N
        return tau


def _spatial_inertia(body: BodyMass) -> SpatialInertia:
    return SpatialInertia.MakeFromCentralInertia(
        body.mass, body.com, RotationalInertia(*np.diag(body.inertia), body.inertia[0, 1],
                                               body.inertia[0, 2], body.inertia[1, 2]))


def add_rig_plant(builder: DiagramBuilder, rig: Rig, time_step: float, *,
                  counterbalance: bool = True, stroke_damping=None,
                  start_of_step_damping=None) -> RigModel:
    """Add the rig's plant and scene graph to ``builder`` and finalize the plant.

    ``stroke_damping`` (3) [N s/m], when given, is each stroke joint's own
    damping ``-d * l_dot``, which SAP integrates implicitly, on the
    end-of-step speed. One system, ``applied_forces``, feeds the plant's
    applied-generalized-force input with the support's constant upward force
    (with ``counterbalance``, ``rig.support``) and ``-e * l_dot`` of the state
    the step starts from, ``e = start_of_step_damping`` (3) [N s/m]: an
    affine function of the plant's own state.
    """
    # Unsampled outputs: the state port shows the state at the current time,
    # not at the start of the last step, so the sensors, the actuator and the
    # log see x(t) rather than x(t - h), a lag that changed with the step.
    config = MultibodyPlantConfig(time_step=time_step, discrete_contact_approximation="sap",
                                  use_sampled_output_ports=False)
    plant, scene_graph = AddMultibodyPlant(config, builder)
    plant.set_name("plant")
    plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, -GRAVITY])
    geometry = rig.geometry
    world = plant.world_body()

    support = plant.AddRigidBody("support", SpatialInertia.Zero())
    yoke = plant.AddRigidBody("support_yoke", SpatialInertia.Zero())
    platform = plant.AddRigidBody("platform", _spatial_inertia(platform_mass(rig)))
    z_joint = plant.AddJoint(PrismaticJoint("z", world.body_frame(), support.body_frame(),
                                            [0.0, 0.0, 1.0]))
    beta_joint = plant.AddJoint(RevoluteJoint("beta", support.body_frame(), yoke.body_frame(),
                                              [0.0, 1.0, 0.0]))
    alpha_joint = plant.AddJoint(RevoluteJoint("alpha", yoke.body_frame(),
                                               platform.body_frame(), [1.0, 0.0, 0.0]))
    home = 0.5 * (geometry.min_length_m + geometry.max_length_m)
    z_joint.set_default_translation(home)

    cyl_inertia = _spatial_inertia(cylinder_mass(rig))
    pis_inertia = _spatial_inertia(piston_mass(rig))
    universals, strokes, cylinders, pistons = [], [], [], []
    p_platform = platform_points(geometry)
    for i, base in enumerate(base_points(geometry)):
        k = i + 1
        cylinder = plant.AddRigidBody(f"cylinder_{k}", cyl_inertia)
        piston = plant.AddRigidBody(f"piston_{k}", pis_inertia)
        base_frame = plant.AddFrame(_fixed_frame(f"base_joint_{k}", world, base))
        universal = plant.AddJoint(UniversalJoint(f"universal_{k}", base_frame,
                                                  cylinder.body_frame()))
        damping = 0.0 if stroke_damping is None else float(stroke_damping[i])
        stroke = plant.AddJoint(PrismaticJoint(
            f"stroke_{k}", cylinder.body_frame(), piston.body_frame(), [0.0, 0.0, 1.0],
            geometry.min_length_m, geometry.max_length_m, damping))
        stroke.set_default_translation(home)
        plant.AddJointActuator(f"cylinder_force_{k}", stroke)
        plant.AddBallConstraint(piston, np.zeros(3), platform, p_platform[i])
        universals.append(universal)
        strokes.append(stroke)
        cylinders.append(cylinder)
        pistons.append(piston)

    _add_visuals(plant, rig, platform, cylinders, pistons)
    plant.Finalize()
    model = RigModel(rig, plant, scene_graph, z_joint, beta_joint, alpha_joint, universals,
                     strokes, platform, cylinders, pistons)
    if counterbalance or start_of_step_damping is not None:
        model.applied_force = _add_applied_forces(builder, model, counterbalance,
                                                  start_of_step_damping)
    return model


def _add_applied_forces(builder, model: RigModel, counterbalance: bool, start_of_step_damping):
    """The one system feeding the plant's applied-generalized-force input:
    the counterbalance and ``-e * l_dot`` of the state the step starts from."""
    plant = model.plant
    nx, nv = plant.num_multibody_states(), plant.num_velocities()
    tau = model.counterbalance_generalized_force() if counterbalance else np.zeros(nv)
    gain = np.zeros((nv, nx))
    if start_of_step_damping is not None:
        selector = model.stroke_selector()
        for i, joint in enumerate(model.stroke_joints):
            gain[joint.velocity_start()] = -start_of_step_damping[i] * selector[3 + i]
    forces = builder.AddNamedSystem("applied_forces", AffineSystem(
        np.zeros((0, 0)), np.zeros((0, nx)), np.zeros(0), np.zeros((nv, 0)), gain, tau))
    builder.Connect(plant.get_state_output_port(), forces.get_input_port())
    builder.Connect(forces.get_output_port(), plant.get_applied_generalized_force_input_port())
    return forces


def _fixed_frame(name, body, position):
    return FixedOffsetFrame(name, body.body_frame(), RigidTransform(np.asarray(position, float)))


def _add_visuals(plant, rig, platform, cylinders, pistons):
    world = plant.world_body()
    g, leg = rig.geometry, rig.leg
    plant.RegisterVisualGeometry(world, RigidTransform([0.0, 0.0, -0.03]),
                                 CylinderShape(g.radius_m + 0.08, 0.04), "base", _GREY)
    plant.RegisterVisualGeometry(world, RigidTransform([0.0, 0.0, 0.5 * g.min_length_m - 0.05]),
                                 CylinderShape(0.03, g.min_length_m - 0.1), "support_column", _GREY)
    plant.RegisterVisualGeometry(platform, RigidTransform([0.0, 0.0, 0.0]),
                                 CylinderShape(g.radius_m + 0.03, rig.platform.thickness_m),
                                 "platform", _BLUE)
    if rig.payload.mass_kg > 0:
        sx, sy, sz = rig.payload.size_m
        plant.RegisterVisualGeometry(platform, RigidTransform([0.0, 0.0, rig.payload.com_height_m]),
                                     Box(sx, sy, sz), "payload", _ORANGE)
    for k, (cylinder, piston) in enumerate(zip(cylinders, pistons), start=1):
        plant.RegisterVisualGeometry(
            cylinder, RigidTransform([0.0, 0.0, 0.5 * leg.cylinder_length_m]),
            CylinderShape(leg.cylinder_radius_m, leg.cylinder_length_m), f"barrel_{k}", _GREY)
        plant.RegisterVisualGeometry(
            piston, RigidTransform([0.0, 0.0, -0.5 * leg.piston_length_m]),
            CylinderShape(leg.piston_radius_m, leg.piston_length_m), f"rod_{k}", _STEEL)


def set_default_pose(model: RigModel, q) -> None:
    """Make platform pose ``q`` at rest the plant's default state: every joint
    set consistently (legs from exact kinematics), so that a default context
    starts with the ball constraints closed."""
    q = np.asarray(q, float).reshape(3)
    motion = leg_motion(q, None, None, model.rig.geometry)
    model.z_joint.set_default_translation(q[0])
    model.alpha_joint.set_default_angle(q[1])
    model.beta_joint.set_default_angle(q[2])
    for i in range(3):
        model.universal_joints[i].set_default_angles(motion.angles[i])
        model.stroke_joints[i].set_default_translation(motion.lengths[i])


def set_platform_state(model: RigModel, context, q, q_dot=None) -> None:
    """Set every joint of the plant consistently with platform ``(q, q_dot)``.

    ``context`` is the plant's context. Legs follow from exact kinematics, so
    the ball constraints start closed and at rest relative to each other.
    """
    q = np.asarray(q, float).reshape(3)
    q_dot = np.zeros(3) if q_dot is None else np.asarray(q_dot, float).reshape(3)
    motion = leg_motion(q, q_dot, None, model.rig.geometry)
    model.z_joint.set_translation(context, q[0])
    model.z_joint.set_translation_rate(context, q_dot[0])
    model.alpha_joint.set_angle(context, q[1])
    model.alpha_joint.set_angular_rate(context, q_dot[1])
    model.beta_joint.set_angle(context, q[2])
    model.beta_joint.set_angular_rate(context, q_dot[2])
    for i in range(3):
        model.universal_joints[i].set_angles(context, motion.angles[i])
        model.universal_joints[i].set_angular_rates(context, motion.rates[i])
        model.stroke_joints[i].set_translation(context, motion.lengths[i])
        model.stroke_joints[i].set_translation_rate(context, motion.length_rates[i])


def platform_state(model: RigModel, context) -> tuple[np.ndarray, np.ndarray]:
    """Platform ``(q, q_dot)`` read from the support joints."""
    x = model.platform_selector() @ model.plant.GetPositionsAndVelocities(context)
    return x[:3], x[3:]


def stroke_state(model: RigModel, context) -> tuple[np.ndarray, np.ndarray]:
    """Cylinder lengths and rates read from the prismatic joints."""
    x = model.stroke_selector() @ model.plant.GetPositionsAndVelocities(context)
    return x[:3], x[3:]


def velocity_map(model: RigModel, context, q) -> np.ndarray:
    """``Phi (nv, 3)``: the plant's generalized velocities are ``Phi q_dot``.

    Leaves ``context`` at ``(q, 0)``.
    """
    columns = []
    for unit in np.eye(3):
        set_platform_state(model, context, q, unit)
        columns.append(model.plant.GetVelocities(context).copy())
    set_platform_state(model, context, q)
    return np.stack(columns, axis=-1)


def static_equilibrium_forces(model: RigModel, q, context=None) -> np.ndarray:
    """Cylinder forces [N] that hold the platform still at pose ``q``.

    Virtual work on the closed chain with the plant's own gravity:
    ``Phi^T (tau_g + tau_cb) + J^T F = 0``, since the stroke rows of
    ``Phi`` are ``J`` and the actuators act on the stroke coordinates.
    """
    plant = model.plant
    context = plant.CreateDefaultContext() if context is None else context
    phi = velocity_map(model, context, q)
    tau = plant.CalcGravityGeneralizedForces(context) + model.counterbalance_generalized_force()
    return -np.linalg.solve(jacobian(q, model.rig.geometry).T, phi.T @ tau)


def constraint_gaps(model: RigModel, context) -> np.ndarray:
    """Distance [m] between each piston tip and its platform joint point."""
    plant = model.plant
    x_platform = plant.EvalBodyPoseInWorld(context, model.platform).GetAsMatrix34()
    joints = platform_points(model.rig.geometry) @ x_platform[:, :3].T + x_platform[:, 3]
    tips = np.array([plant.EvalBodyPoseInWorld(context, piston).translation()
                     for piston in model.pistons])
    return np.linalg.norm(tips - joints, axis=1)