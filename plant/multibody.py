"""The rig as a closed-chain MultibodyPlant (discrete, SAP), for any rig of
N legs with or without the paper's support.

The platform hangs from the world by one joint per coordinate, with massless
bodies between (as Drake suggests for a floating body in roll-pitch-yaw):
the paper's support is world -z-> support (prismatic z) -beta-> support yoke
(revolute about y) -alpha-> platform (revolute about x), so the platform
orientation is exactly ``R_y(beta) R_x(alpha)`` (eq. 5); a free platform is
world -x-> -y-> -z-> (prismatic) -yaw-> -pitch-> -roll-> platform (revolute
about z, y, x): ``R = R_z(yaw) R_y(pitch) R_x(roll)``, and the plant's
positions and velocities are the rig's coordinates and their rates. Each leg:
world -universal-> barrel -prismatic along the barrel axis-> piston, whose
tip is held to the platform joint point by a ball constraint (as in Drake's
strandbeest example); the universal joint's frame at the base is the
mechanism's (:attr:`~hpm.plant.kinematics.Mechanism.joint_frames`). The
prismatic coordinate is the leg length ``l_i`` from the base joint to the
tip; one actuator per prismatic joint applies the leg force along it. Joint
limits on the prismatic joints are the cylinders' end stops.
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np
from pydrake.geometry import Box, Cylinder as CylinderShape, SceneGraph
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import (AddMultibodyPlant, DiscreteContactApproximation,
                                     MultibodyPlant, MultibodyPlantConfig)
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
from pydrake.systems.rendering import MultibodyPositionToGeometryPose

from .inertia import BodyMass, cylinder_masses, piston_masses, platform_mass
from .kinematics import Mechanism, jacobian, mechanism
from .legs import leg_motion
from .parameters import GRAVITY, Rig, Support

__all__ = [
    "RigModel",
    "add_rig_plant",
    "add_rig_geometry",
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

# The joints from the world to the platform, one per coordinate: (name, kind, axis).
_SUPPORT_JOINTS = (("z", "prismatic", (0.0, 0.0, 1.0)), ("beta", "revolute", (0.0, 1.0, 0.0)),
                   ("alpha", "revolute", (1.0, 0.0, 0.0)))
_FREE_JOINTS = (("x", "prismatic", (1.0, 0.0, 0.0)), ("y", "prismatic", (0.0, 1.0, 0.0)),
                ("z", "prismatic", (0.0, 0.0, 1.0)), ("yaw", "revolute", (0.0, 0.0, 1.0)),
                ("pitch", "revolute", (0.0, 1.0, 0.0)), ("roll", "revolute", (1.0, 0.0, 0.0)))
# The massless bodies between the support's joints (the paper's names).
_SUPPORT_BODIES = ("support", "support_yoke")


@dc.dataclass
class RigModel:
    """Handles into the plant built by :func:`add_rig_plant`."""

    rig: Rig
    plant: MultibodyPlant
    scene_graph: SceneGraph
    # One joint per coordinate, in the rig's coordinate order (z, alpha, beta
    # on the paper's support).
    coordinate_joints: list
    universal_joints: list
    stroke_joints: list
    platform: object
    cylinders: list
    pistons: list
    mechanism: Mechanism = None
    # The one system feeding the applied-generalized-force input: the
    # counterbalance and the start-of-step damping (None with neither).
    applied_force: AffineSystem | None = None

    # The selectors, built once (each build is some twenty calls into the plant).
    _selectors: dict = dc.field(default_factory=dict, init=False, repr=False, compare=False)

    @property
    def legs(self) -> int:
        return len(self.stroke_joints)

    @property
    def z_joint(self):
        return self.coordinate_joints[self.mechanism.coordinates.index("z")]

    def stroke_selector(self) -> np.ndarray:
        """``(2N, nx)`` matrix taking the plant state to ``[l (N), l_dot (N)]`` (read-only)."""
        return self._selector("stroke", self.stroke_joints)

    def platform_selector(self) -> np.ndarray:
        """``(2k, nx)`` matrix taking the plant state to ``[q (k), q_dot (k)]`` (read-only)."""
        return self._selector("platform", self.coordinate_joints)

    def _selector(self, key: str, joints) -> np.ndarray:
        sel = self._selectors.get(key)
        if sel is None:
            nq, size = self.plant.num_positions(), len(joints)
            sel = np.zeros((2 * size, nq + self.plant.num_velocities()))
            for i, joint in enumerate(joints):
                sel[i, joint.position_start()] = 1.0
                sel[size + i, nq + joint.velocity_start()] = 1.0
            sel.setflags(write=False)
            self._selectors[key] = sel
        return sel

    def counterbalance_generalized_force(self) -> np.ndarray:
        tau = np.zeros(self.plant.num_velocities())
        if isinstance(self.rig.support, Support):
            tau[self.z_joint.velocity_start()] = self.rig.support.counterbalance_force_N
        return tau


def _spatial_inertia(body: BodyMass) -> SpatialInertia:
    return SpatialInertia.MakeFromCentralInertia(
        body.mass, body.com, RotationalInertia(*np.diag(body.inertia), body.inertia[0, 1],
                                               body.inertia[0, 2], body.inertia[1, 2]))


def _coordinate_joints(plant, m: Mechanism, platform_inertia, home):
    """The platform and the joints from the world to it, with massless bodies
    between (added first, as the paper's plant always was); returns the
    platform and the joints in the rig's coordinate order."""
    chain = _FREE_JOINTS if m.free else _SUPPORT_JOINTS
    names = [f"support_{name}" for name, _, _ in chain[:-1]] if m.free else _SUPPORT_BODIES
    bodies = [plant.AddRigidBody(name, SpatialInertia.Zero()) for name in names]
    platform = plant.AddRigidBody("platform", platform_inertia)
    parent, joints = plant.world_body(), {}
    for (name, kind, axis), child in zip(chain, [*bodies, platform]):
        make = PrismaticJoint if kind == "prismatic" else RevoluteJoint
        joints[name] = plant.AddJoint(make(name, parent.body_frame(), child.body_frame(),
                                           list(axis)))
        parent = child
    for name, value in zip(m.coordinates, home):
        joint = joints[name]
        if isinstance(joint, PrismaticJoint):
            joint.set_default_translation(value)
        else:
            joint.set_default_angle(value)
    return platform, [joints[name] for name in m.coordinates]


def add_rig_plant(builder: DiagramBuilder, rig: Rig, time_step: float, *,
                  counterbalance: bool = True, stroke_damping=None,
                  start_of_step_damping=None) -> RigModel:
    """Add the rig's plant and scene graph to ``builder`` and finalize the plant.

    ``stroke_damping`` (N) [N s/m], when given, is each stroke joint's own
    damping ``-d * l_dot``, which SAP integrates implicitly, on the
    end-of-step speed. One system, ``applied_forces``, feeds the plant's
    applied-generalized-force input with the support's constant upward force
    (with ``counterbalance``, on the paper's support) and ``-e * l_dot`` of the
    state the step starts from, ``e = start_of_step_damping`` (N) [N s/m]: an
    affine function of the plant's own state.
    """
    # Unsampled outputs: the state port shows the state at the current time,
    # not at the start of the last step, so the sensors, the actuator and the
    # log see x(t) rather than x(t - h), a lag that changed with the step.
    config = MultibodyPlantConfig(time_step=time_step, discrete_contact_approximation="sap",
                                  use_sampled_output_ports=False)
    plant, scene_graph = AddMultibodyPlant(config, builder)
    model = _build_rig(plant, scene_graph, rig, stroke_damping)
    if counterbalance or start_of_step_damping is not None:
        model.applied_force = _add_applied_forces(builder, model, counterbalance,
                                                  start_of_step_damping)
    return model


def add_rig_geometry(builder: DiagramBuilder, rig: Rig, state_output) -> RigModel:
    """The rig's bodies as a scene to draw, posed by ``state_output`` (a
    port giving a MultibodyPlant state of the rig, as :func:`add_rig_plant`'s
    plant has it): a SceneGraph in ``builder`` fed through
    ``MultibodyPositionToGeometryPose`` from a MultibodyPlant that is not in
    the diagram and never steps. Returns its handles (``scene_graph`` for a
    visualizer)."""
    scene_graph = builder.AddNamedSystem("scene_graph", SceneGraph())
    plant = MultibodyPlant(1e-3)  # discrete, as the ball constraints need
    plant.set_discrete_contact_approximation(DiscreteContactApproximation.kSap)
    plant.RegisterAsSourceForSceneGraph(scene_graph)
    model = _build_rig(plant, scene_graph, rig, None)
    poses = builder.AddNamedSystem("geometry_poses", MultibodyPositionToGeometryPose(
        plant, input_multibody_state=True))
    builder.Connect(state_output, poses.get_input_port())
    builder.Connect(poses.get_output_port(), scene_graph.get_source_pose_port(plant.get_source_id()))
    return model


def _build_rig(plant, scene_graph, rig: Rig, stroke_damping) -> RigModel:
    """The rig's bodies, joints, actuators, constraints and visuals in
    ``plant``, finalized."""
    plant.set_name("plant")
    plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, -GRAVITY])
    m = mechanism(rig)
    world = plant.world_body()
    # At rest at mid-stroke on the paper's support (a level platform), at home otherwise.
    home = ([0.5 * (m.min_lengths[0] + m.max_lengths[0]), 0.0, 0.0]
            if not m.free else m.home)
    platform, coordinates = _coordinate_joints(plant, m, _spatial_inertia(platform_mass(rig)),
                                               home)

    universals, strokes, cylinders, pistons = [], [], [], []
    frames = m.joint_frames
    for i, (base, cyl, pis) in enumerate(zip(m.base, cylinder_masses(rig), piston_masses(rig))):
        k = i + 1
        cylinder = plant.AddRigidBody(f"cylinder_{k}", _spatial_inertia(cyl))
        piston = plant.AddRigidBody(f"piston_{k}", _spatial_inertia(pis))
        base_frame = plant.AddFrame(_fixed_frame(f"base_joint_{k}", world, base,
                                                 None if frames is None else frames[i]))
        universal = plant.AddJoint(UniversalJoint(f"universal_{k}", base_frame,
                                                  cylinder.body_frame()))
        damping = 0.0 if stroke_damping is None else float(stroke_damping[i])
        stroke = plant.AddJoint(PrismaticJoint(
            f"stroke_{k}", cylinder.body_frame(), piston.body_frame(), [0.0, 0.0, 1.0],
            m.min_lengths[i], m.max_lengths[i], damping))
        stroke.set_default_translation(0.5 * (m.min_lengths[i] + m.max_lengths[i]))
        plant.AddJointActuator(f"cylinder_force_{k}", stroke)
        plant.AddBallConstraint(piston, np.zeros(3), platform, m.platform[i])
        universals.append(universal)
        strokes.append(stroke)
        cylinders.append(cylinder)
        pistons.append(piston)

    _add_visuals(plant, rig, m, platform, cylinders, pistons)
    plant.Finalize()
    model = RigModel(rig, plant, scene_graph, coordinates, universals, strokes, platform,
                     cylinders, pistons, m)
    if m.free:
        set_default_pose(model, m.home)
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


def _fixed_frame(name, body, position, rotation=None):
    pose = (RigidTransform(np.asarray(position, float)) if rotation is None else
            RigidTransform(RotationMatrix(np.asarray(rotation, float)), np.asarray(position, float)))
    return FixedOffsetFrame(name, body.body_frame(), pose)


def _add_visuals(plant, rig, m: Mechanism, platform, cylinders, pistons):
    world = plant.world_body()
    leg = rig.leg
    base_radius = float(np.max(np.linalg.norm(m.base[:, :2], axis=-1)))
    platform_radius = float(np.max(np.linalg.norm(m.platform[:, :2], axis=-1)))
    plant.RegisterVisualGeometry(world, RigidTransform([0.0, 0.0, -0.03]),
                                 CylinderShape(base_radius + 0.08, 0.04), "base", _GREY)
    if not m.free:
        low = float(m.min_lengths.min())
        plant.RegisterVisualGeometry(world, RigidTransform([0.0, 0.0, 0.5 * low - 0.05]),
                                     CylinderShape(0.03, low - 0.1), "support_column", _GREY)
    plant.RegisterVisualGeometry(platform, RigidTransform([0.0, 0.0, 0.0]),
                                 CylinderShape(platform_radius + 0.03, rig.platform.thickness_m),
                                 "platform", _BLUE)
    if rig.payload.mass_kg > 0:
        sx, sy, sz = rig.payload.size_m
        plant.RegisterVisualGeometry(platform, RigidTransform([0.0, 0.0, rig.payload.com_height_m]),
                                     Box(sx, sy, sz), "payload", _ORANGE)
    for k, (cylinder, piston) in enumerate(zip(cylinders, pistons), start=1):
        barrel, rod = (_leg_value(leg.cylinder_length_m, k - 1),
                       _leg_value(leg.piston_length_m, k - 1))
        plant.RegisterVisualGeometry(
            cylinder, RigidTransform([0.0, 0.0, 0.5 * barrel]),
            CylinderShape(_leg_value(leg.cylinder_radius_m, k - 1), barrel), f"barrel_{k}", _GREY)
        plant.RegisterVisualGeometry(
            piston, RigidTransform([0.0, 0.0, -0.5 * rod]),
            CylinderShape(_leg_value(leg.piston_radius_m, k - 1), rod), f"rod_{k}", _STEEL)


def _leg_value(value, i: int) -> float:
    return float(value[i]) if isinstance(value, (list, tuple)) else float(value)


def _set_coordinates(model: RigModel, q, q_dot=None, context=None) -> None:
    for joint, value, rate in zip(model.coordinate_joints, q,
                                  np.zeros(len(q)) if q_dot is None else q_dot):
        prismatic = isinstance(joint, PrismaticJoint)
        if context is None:
            (joint.set_default_translation if prismatic else joint.set_default_angle)(value)
        elif prismatic:
            joint.set_translation(context, value)
            joint.set_translation_rate(context, rate)
        else:
            joint.set_angle(context, value)
            joint.set_angular_rate(context, rate)


def set_default_pose(model: RigModel, q) -> None:
    """Make platform pose ``q`` at rest the plant's default state: every joint
    set consistently (legs from exact kinematics), so that a default context
    starts with the ball constraints closed."""
    q = np.asarray(q, float).reshape(model.mechanism.dof)
    motion = leg_motion(q, None, None, model.mechanism)
    _set_coordinates(model, q)
    for i in range(model.legs):
        model.universal_joints[i].set_default_angles(motion.angles[i])
        model.stroke_joints[i].set_default_translation(motion.lengths[i])


def set_platform_state(model: RigModel, context, q, q_dot=None) -> None:
    """Set every joint of the plant consistently with platform ``(q, q_dot)``.

    ``context`` is the plant's context. Legs follow from exact kinematics, so
    the ball constraints start closed and at rest relative to each other.
    """
    k = model.mechanism.dof
    q = np.asarray(q, float).reshape(k)
    q_dot = np.zeros(k) if q_dot is None else np.asarray(q_dot, float).reshape(k)
    motion = leg_motion(q, q_dot, None, model.mechanism)
    _set_coordinates(model, q, q_dot, context)
    for i in range(model.legs):
        model.universal_joints[i].set_angles(context, motion.angles[i])
        model.universal_joints[i].set_angular_rates(context, motion.rates[i])
        model.stroke_joints[i].set_translation(context, motion.lengths[i])
        model.stroke_joints[i].set_translation_rate(context, motion.length_rates[i])


def platform_state(model: RigModel, context) -> tuple[np.ndarray, np.ndarray]:
    """Platform ``(q, q_dot)`` read from the support joints."""
    x = model.platform_selector() @ model.plant.GetPositionsAndVelocities(context)
    k = len(model.coordinate_joints)
    return x[:k], x[k:]


def stroke_state(model: RigModel, context) -> tuple[np.ndarray, np.ndarray]:
    """Cylinder lengths and rates read from the prismatic joints."""
    x = model.stroke_selector() @ model.plant.GetPositionsAndVelocities(context)
    return x[:model.legs], x[model.legs:]


def velocity_map(model: RigModel, context, q) -> np.ndarray:
    """``Phi (nv, k)``: the plant's generalized velocities are ``Phi q_dot``.

    Leaves ``context`` at ``(q, 0)``.
    """
    columns = []
    for unit in np.eye(model.mechanism.dof):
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
    return -np.linalg.solve(jacobian(q, model.mechanism).T, phi.T @ tau)


def constraint_gaps(model: RigModel, context) -> np.ndarray:
    """Distance [m] between each piston tip and its platform joint point."""
    plant = model.plant
    x_platform = plant.EvalBodyPoseInWorld(context, model.platform).GetAsMatrix34()
    joints = model.mechanism.platform @ x_platform[:, :3].T + x_platform[:, 3]
    tips = np.array([plant.EvalBodyPoseInWorld(context, piston).translation()
                     for piston in model.pistons])
    return np.linalg.norm(tips - joints, axis=1)