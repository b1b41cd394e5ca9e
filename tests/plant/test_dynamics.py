import dataclasses as dc

import numpy as np
import pytest
from pydrake.multibody.tree import MultibodyForces
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from hpm.plant.dynamics import RigDynamicsModel, inverse_dynamics, kinetic_energy, potential_energy
from hpm.plant.kinematics import jacobian, length_rates
from hpm.plant.multibody import (
    add_rig_plant,
    platform_state,
    set_platform_state,
    static_equilibrium_forces,
    velocity_map,
)
from hpm.systems.inverse_dynamics import InverseDynamics
from hpm.systems.trajectories import PaperTrajectory
from hpm.systems.tables import SampledMotion
from hpm.systems.trajectory_source import TrajectorySource


@pytest.fixture(scope="module")
def model_and_plant(rig):
    model = add_rig_plant(DiagramBuilder(), rig, 1e-3)
    return RigDynamicsModel.from_rig(rig), model


def _random_states(n, seed):
    rng = np.random.default_rng(seed)
    q = np.array([0.65, 0.0, 0.0]) + rng.uniform(-1, 1, (n, 3)) * [0.06, 0.2, 0.2]
    qd = rng.normal(size=(n, 3)) * [0.05, 0.6, 0.6]
    qdd = rng.normal(size=(n, 3)) * [0.3, 4.0, 4.0]
    return q, qd, qdd


def test_at_rest_equals_static_equilibrium_from_plant_gravity(model_and_plant):
    dyn, model = model_and_plant
    context = model.plant.CreateDefaultContext()
    q, _, _ = _random_states(20, 1)
    for qi in q:
        np.testing.assert_allclose(inverse_dynamics(dyn, qi), static_equilibrium_forces(model, qi, context),
                                   rtol=1e-9)


def test_equals_drake_tree_inverse_dynamics_by_virtual_work(model_and_plant):
    """Independent formulation: Drake's recursive Newton-Euler on the open tree,
    tau = M vdot + C - tau_g, projected on the platform coordinates by the
    velocity map Phi (J^T F = Phi^T (tau - tau_cb)); vdot by central differences."""
    dyn, model = model_and_plant
    plant = model.plant
    context = plant.CreateDefaultContext()
    forces = MultibodyForces(plant)
    h = 1e-5
    for q, qd, qdd in zip(*_random_states(20, 2)):
        def v_full(t):
            set_platform_state(model, context, q + qd * t + 0.5 * qdd * t * t, qd + qdd * t)
            return plant.GetVelocities(context).copy()

        v_dot = (v_full(h) - v_full(-h)) / (2 * h)
        phi = velocity_map(model, context, q)
        set_platform_state(model, context, q, qd)
        plant.CalcForceElementsContribution(context, forces)
        tau = plant.CalcInverseDynamics(context, v_dot, forces) - model.counterbalance_generalized_force()
        drake = np.linalg.solve(jacobian(q, dyn.rig).T, phi.T @ tau)
        np.testing.assert_allclose(inverse_dynamics(dyn, q, qd, qdd), drake, rtol=1e-6)


@pytest.mark.parametrize("number", [1, 2])
def test_power_balance_along_trajectory(model_and_plant, number):
    """Energy: F . l_dot = d/dt (kinetic + potential) along the path."""
    dyn, _ = model_and_plant
    traj = PaperTrajectory(number)
    t = np.linspace(0.2, 9.8, 97)
    h = 1e-5

    def energy(time):
        q, qd, _ = traj.evaluate(time)
        return kinetic_energy(dyn, q, qd) + potential_energy(dyn, q)

    q, qd, qdd = traj.evaluate(t)
    power = np.sum(inverse_dynamics(dyn, q, qd, qdd) * length_rates(q, qd, dyn.rig), axis=-1)
    d_energy = (energy(t + h) - energy(t - h)) / (2 * h)
    np.testing.assert_allclose(power, d_energy, rtol=1e-6, atol=1e-6 * np.max(np.abs(power)))


def test_mass_estimate_scales_forces_linearly(rig):
    literal = dc.replace(rig, support=dc.replace(rig.support, counterbalance_force_N=0.0))
    q, qd, qdd = _random_states(5, 3)
    exact = inverse_dynamics(RigDynamicsModel.from_rig(literal), q, qd, qdd)
    scaled = inverse_dynamics(RigDynamicsModel.from_rig(literal, 1.1), q, qd, qdd)
    np.testing.assert_allclose(scaled, 1.1 * exact, rtol=1e-12)


def _open_loop_deviation(rig, number, time_step, duration=0.5):
    builder = DiagramBuilder()
    model = add_rig_plant(builder, rig, time_step)
    traj = PaperTrajectory(number)
    # Sampled at the plant step: the discrete plant reads its input at each
    # step's start, so this is the continuous path as the plant sees it.
    motion = SampledMotion(traj, time_step, duration)
    source = builder.AddSystem(TrajectorySource(motion))
    block = builder.AddSystem(InverseDynamics(RigDynamicsModel.from_rig(rig), motion))
    builder.Connect(source.get_output_port_desired_motion(), block.get_input_port_desired_motion())
    builder.Connect(block.get_output_port_computed_force(), model.plant.get_actuation_input_port())
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant_context = model.plant.GetMyContextFromRoot(context)
    q0, qd0, _ = traj.evaluate(0.0)
    set_platform_state(model, plant_context, q0, qd0)
    simulator = Simulator(diagram, context)
    dz = dang = 0.0
    # Steps counted, not summed: 15 * 0.01 s would be past the 150th step.
    every = round(0.01 / time_step)
    for n in range(every, round(duration / time_step) + 1, every):
        t = n * time_step
        simulator.AdvanceTo(t)
        q, _ = platform_state(model, plant_context)
        err = np.abs(q - traj.evaluate(t)[0])
        dz, dang = max(dz, err[0]), max(dang, err[1:].max())
    return dz, dang


@pytest.mark.parametrize("number", [1, 2])
def test_computed_forces_drive_plant_along_path(rig, number):
    dz, dang = _open_loop_deviation(rig, number, 1e-3)
    assert dz < 1e-3 and np.degrees(dang) < 0.2
    dz2, dang2 = _open_loop_deviation(rig, number, 5e-4)
    if number == 1:
        # The slow path: 5e-8 m and 3e-8 rad, near SAP's constraint compliance.
        assert max(dz, dang) < 1e-6 and dz2 < dz and dang2 < dang
    else:
        # The fast path: first order in the plant step (the forces are held over
        # each step), halving it halves the deviation (7e-6 m, 1.1e-3 rad at 1 ms).
        assert 1.8 < dz / dz2 < 2.2
        assert 1.8 < dang / dang2 < 2.2
