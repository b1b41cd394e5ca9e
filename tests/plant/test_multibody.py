import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Adder, ConstantVectorSource, MatrixGain, Sine

from hpm.plant.kinematics import inverse_kinematics
from hpm.plant.legs import leg_motion, universal_rotation
from hpm.plant.multibody import (
    add_rig_plant,
    constraint_gaps,
    platform_state,
    set_platform_state,
    static_equilibrium_forces,
    stroke_state,
)
from hpm.plant.parameters import GRAVITY


def _open_loop(rig, forces, *, wobble=None, time_step=1e-3):
    """Constant forces; with ``wobble = (amplitude, frequency, stiffness,
    damping)`` also a sine and a spring-damper on each stroke about its
    initial length (the platform is an inverted pendulum on its support, so
    constant forces alone do not bound a disturbed motion)."""
    builder = DiagramBuilder()
    model = add_rig_plant(builder, rig, time_step)
    if wobble is None:
        source = builder.AddSystem(ConstantVectorSource(forces))
        builder.Connect(source.get_output_port(), model.plant.get_actuation_input_port())
    else:
        amplitude, frequency, stiffness, damping, lengths = wobble
        source = builder.AddSystem(ConstantVectorSource(forces + stiffness * lengths))
        sine = builder.AddSystem(Sine(amplitude, frequency, np.zeros(3), True))
        gains = np.hstack([-stiffness * np.eye(3), -damping * np.eye(3)])
        spring = builder.AddSystem(MatrixGain(gains @ model.stroke_selector()))
        adder = builder.AddSystem(Adder(3, 3))
        builder.Connect(source.get_output_port(), adder.get_input_port(0))
        builder.Connect(sine.get_output_port(0), adder.get_input_port(1))
        builder.Connect(model.plant.get_state_output_port(), spring.get_input_port())
        builder.Connect(spring.get_output_port(), adder.get_input_port(2))
        builder.Connect(adder.get_output_port(), model.plant.get_actuation_input_port())
    diagram = builder.Build()
    return model, diagram


def test_universal_joint_convention_matches_drake(rig):
    builder = DiagramBuilder()
    model = add_rig_plant(builder, rig, 1e-3, counterbalance=False)
    context = model.plant.CreateDefaultContext()
    angles = np.array([0.3, -0.2])
    model.universal_joints[0].set_angles(context, angles)
    r_drake = model.plant.EvalBodyPoseInWorld(context, model.cylinders[0]).rotation().matrix()
    np.testing.assert_allclose(universal_rotation(angles), r_drake, atol=1e-14)


def test_set_state_closes_constraints_and_matches_leg_velocities(rig):
    builder = DiagramBuilder()
    model = add_rig_plant(builder, rig, 1e-3)
    context = model.plant.CreateDefaultContext()
    q, q_dot = np.array([0.7, 0.12, -0.15]), np.array([0.05, 0.6, -0.4])
    set_platform_state(model, context, q, q_dot)
    assert np.max(constraint_gaps(model, context)) < 1e-12
    # Tip velocity of each piston equals the platform joint point's velocity.
    plant = model.plant
    p_plat = model.platform.body_frame()
    for i, piston in enumerate(model.pistons):
        v_tip = plant.EvalBodySpatialVelocityInWorld(context, piston).translational()
        x_tip = plant.EvalBodyPoseInWorld(context, piston).translation()
        v_plat = plant.EvalBodySpatialVelocityInWorld(context, model.platform)
        x_plat = plant.EvalBodyPoseInWorld(context, model.platform).translation()
        v_point = v_plat.translational() + np.cross(v_plat.rotational(), x_tip - x_plat)
        np.testing.assert_allclose(v_tip, v_point, atol=1e-12)
    del p_plat
    # Barrel angular velocity from Drake equals the leg kinematics' omega.
    motion = leg_motion(q, q_dot, None, rig)
    for i, cylinder in enumerate(model.cylinders):
        w = plant.EvalBodySpatialVelocityInWorld(context, cylinder).rotational()
        np.testing.assert_allclose(w, motion.omega[i], atol=1e-12)


def test_static_equilibrium_at_home_by_hand(rig):
    builder = DiagramBuilder()
    model = add_rig_plant(builder, rig, 1e-3)
    forces = static_equilibrium_forces(model, [0.6, 0.0, 0.0])
    # Legs vertical: each carries a third of platform+payload, its own piston,
    # less a third of the counterbalance.
    hand = ((rig.platform.mass_kg + rig.payload.mass_kg) * GRAVITY / 3
            + rig.leg.piston_mass_kg * GRAVITY - rig.support.counterbalance_force_N / 3)
    np.testing.assert_allclose(forces, [hand] * 3, rtol=1e-12)
    assert abs(hand - 100.0) < 1.0  # the paper's "about 100 N"


@pytest.mark.parametrize("q", [[0.6, 0.0, 0.0], [0.68, 0.15, -0.1], [0.75, -0.12, 0.18]])
def test_static_equilibrium_holds_platform(rig, q):
    builder = DiagramBuilder()
    probe = add_rig_plant(builder, rig, 1e-3)
    forces = static_equilibrium_forces(probe, q)
    model, diagram = _open_loop(rig, forces)
    context = diagram.CreateDefaultContext()
    plant_context = model.plant.GetMyContextFromRoot(context)
    set_platform_state(model, plant_context, q)
    Simulator(diagram, context).AdvanceTo(1.0)
    q_end, _ = platform_state(model, plant_context)
    # 0.1 mm at the platform joint points: translate angles by the radius.
    drift = np.abs(q_end - q) * np.array([1.0, rig.geometry.radius_m, rig.geometry.radius_m])
    assert np.max(drift) < 1e-4


def test_plant_lengths_follow_inverse_kinematics_in_motion(rig):
    builder = DiagramBuilder()
    probe = add_rig_plant(builder, rig, 1e-3)
    q0 = np.array([0.65, 0.0, 0.0])
    forces = static_equilibrium_forces(probe, q0)
    wobble = (np.array([60.0, -40.0, 30.0]), np.array([1.0, 1.5, 2.5]), 4000.0, 300.0,
              inverse_kinematics(q0, rig))
    model, diagram = _open_loop(rig, forces, wobble=wobble)
    context = diagram.CreateDefaultContext()
    plant_context = model.plant.GetMyContextFromRoot(context)
    set_platform_state(model, plant_context, q0)
    simulator = Simulator(diagram, context)
    worst_length, worst_gap, motion = 0.0, 0.0, 0.0
    for t in np.linspace(0.01, 2.0, 200):
        simulator.AdvanceTo(t)
        q, _ = platform_state(model, plant_context)
        lengths, _ = stroke_state(model, plant_context)
        worst_length = max(worst_length, np.max(np.abs(lengths - inverse_kinematics(q, rig))))
        worst_gap = max(worst_gap, np.max(constraint_gaps(model, plant_context)))
        motion = max(motion, np.max(np.abs(q - q0)))
    assert 0.005 < motion < 0.1  # it really moved, and stayed in the workspace
    assert worst_length < 1e-6
    assert worst_gap < 1e-6
