"""The compiled forward dynamics in the rig's coordinates (plant/reduced.py),
each against a computation it does not share: the vectorised formulation of
plant/dynamics.py, Drake's own dynamics of the open tree with the ball
constraints closing it, and the energy of plant/dynamics.py along a free
response."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder

from hpm.plant.dynamics import (RigDynamicsModel, bias, inverse_dynamics, kinetic_energy,
                                mass_matrix, potential_energy)
from hpm.plant.kinematics import inverse_kinematics
from hpm.plant.multibody import add_rig_plant, set_platform_state
from hpm.plant.reduced import forward_dynamics, mass_and_bias, reduced_rig, step
from hpm.plant.scenario import load_scenario

# (scenario, centre pose, half-widths of the random poses, of the rates)
RIGS = {"paper": ("paper", [0.65, 0.0, 0.0], [0.06, 0.2, 0.2], [0.05, 0.6, 0.6]),
        "hexapod": ("hexapod", [0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
                    [0.08, 0.08, 0.06, 0.12, 0.12, 0.15], [0.1, 0.1, 0.1, 0.5, 0.5, 0.5])}


def _states(name, n, seed):
    _, centre, span, rates = RIGS[name]
    rng = np.random.default_rng(seed)
    q = np.array(centre) + rng.uniform(-1, 1, (n, len(centre))) * span
    return q, rng.normal(size=q.shape) * rates


@pytest.fixture(scope="module", params=list(RIGS))
def rig(request):
    scenario = load_scenario(RIGS[request.param][0])
    model = RigDynamicsModel.from_rig(scenario.rig)
    return request.param, scenario, model, reduced_rig(model)


def test_mass_matrix_and_bias_equal_the_dynamics_module(rig):
    name, _, model, reduced = rig
    # Measured: 1e-15 relative; the two sum the same terms in other orders.
    _assert_as_the_dynamics_module(model, reduced, *_states(name, 200, 1))


def _assert_as_the_dynamics_module(model, reduced, q, q_dot):
    """The compiled M and h at each state within 1e-12 of plant/dynamics.py's."""
    expected_m, expected_h = mass_matrix(model, q), bias(model, q, q_dot)
    for qi, qdi, mi, hi in zip(q, q_dot, expected_m, expected_h):
        m_i, h_i = mass_and_bias(reduced, qi, qdi)
        np.testing.assert_allclose(m_i, mi, rtol=0, atol=1e-12 * np.max(np.abs(mi)))
        np.testing.assert_allclose(h_i, hi, rtol=0, atol=1e-12 * np.max(np.abs(hi)))


def test_legs_without_symmetry_turn_their_inertia_with_the_universal_joint(rig):
    """Barrels and pistons of three different moments with products of
    inertia (the kernel's general path, which turns each by its joint's
    frame and angles): still the dynamics module's M and h within 1e-12."""
    import dataclasses as dc

    from hpm.plant.inertia import BodyMass

    name, _, model, _ = rig
    skewed = np.array([[1.0, 0.1, -0.05], [0.1, 0.8, 0.02], [-0.05, 0.02, 0.3]])
    bodies = {part: [BodyMass(b.mass, b.com, b.inertia + 0.2 * b.mass * skewed * 1e-2)
                     for b in getattr(model, part)] for part in ("cylinders", "pistons")}
    uneven = dc.replace(model, **bodies)
    reduced = reduced_rig(uneven)
    assert not reduced.axisymmetric  # the general path
    _assert_as_the_dynamics_module(uneven, reduced, *_states(name, 50, 7))
    assert reduced_rig(model).axisymmetric  # the shipped legs: solid cylinders


def _drake_accelerations(model, context, q, q_dot, forces):
    """The platform's accelerations by Drake alone: the open tree's
    ``M v_dot + C v = tau_g + tau_cb + B F + J_c^T lambda`` with the ball
    constraints' ``J_c v_dot + J_c_dot v = 0``, solved together."""
    from pydrake.multibody.tree import JacobianWrtVariable

    plant = model.plant
    set_platform_state(model, context, q, q_dot)
    nv = plant.num_velocities()
    world = plant.world_frame()
    jacobians, biases = [], []
    for piston, point in zip(model.pistons, model.mechanism.platform):
        rows, bias_rows = [], []
        for frame, p in ((piston.body_frame(), np.zeros(3)), (model.platform.body_frame(), point)):
            rows.append(plant.CalcJacobianTranslationalVelocity(
                context, JacobianWrtVariable.kV, frame, p, world, world))
            bias_rows.append(plant.CalcBiasTranslationalAcceleration(
                context, JacobianWrtVariable.kV, frame, p, world, world)[:, 0])
        jacobians.append(rows[0] - rows[1])
        biases.append(bias_rows[0] - bias_rows[1])
    jc, jc_dot_v = np.vstack(jacobians), np.concatenate(biases)
    v = plant.GetVelocities(context)
    assert np.max(np.abs(jc @ v)) < 1e-12  # the legs follow the platform
    tau = (plant.CalcGravityGeneralizedForces(context) + model.counterbalance_generalized_force()
           + plant.MakeActuationMatrix() @ forces - plant.CalcBiasTerm(context))
    m = plant.CalcMassMatrix(context)
    nc = jc.shape[0]
    kkt = np.block([[m, -jc.T], [jc, np.zeros((nc, nc))]])
    v_dot = np.linalg.solve(kkt, np.concatenate([tau, -jc_dot_v]))[:nv]
    return np.array([v_dot[joint.velocity_start()] for joint in model.coordinate_joints])


def test_accelerations_equal_drakes_open_tree_projected(rig):
    """At 200 random states and leg forces: ``M^-1 (J^T F - h)`` of the
    compiled kernel against Drake's tree dynamics with its ball constraints
    (no solver, no step: Drake's mass matrix, bias, gravity and constraint
    kinematics in one linear solve), within 1e-9 of the largest component."""
    name, scenario, model, reduced = rig
    mbp = add_rig_plant(DiagramBuilder(), scenario.rig, 1e-3)
    context = mbp.plant.CreateDefaultContext()
    q, q_dot = _states(name, 200, 2)
    rng = np.random.default_rng(3)
    worst = 0.0
    for qi, qdi in zip(q, q_dot):
        forces = inverse_dynamics(model, qi) + rng.normal(0.0, 100.0, reduced.legs)
        compiled = forward_dynamics(reduced, qi, qdi, forces)
        drake = _drake_accelerations(mbp, context, qi, qdi, forces)
        worst = max(worst, np.max(np.abs(compiled - drake)) / np.max(np.abs(drake)))
    assert worst <= 1e-9, worst


def _free_energy_error(name, scenario, reduced, model, dt, duration=0.5):
    """The largest change of ``T + V - F . l`` (kinetic and gravity's from
    plant/dynamics.py, the held forces' work) over a free response: the
    forces that hold the start pose still, held, no damping, from a start
    with a push."""
    q = _states(name, 1, 5)[0][0]
    q_dot = 0.3 * np.array(RIGS[name][3])
    forces = inverse_dynamics(model, q)
    legs = reduced.legs

    def energy(q, q_dot):
        return (kinetic_energy(model, q, q_dot) + potential_energy(model, q)
                - forces @ inverse_kinematics(q, scenario.rig))

    start, worst = energy(q, q_dot), 0.0
    for _ in range(int(round(duration / dt))):
        q, q_dot = step(reduced, q, q_dot, forces, np.zeros(legs), dt)
        worst = max(worst, abs(energy(q, q_dot) - start))
    lengths = inverse_kinematics(q, scenario.rig)
    m = model.mechanism
    assert np.all((lengths > m.min_lengths + 1e-3) & (lengths < m.max_lengths - 1e-3))
    return worst, start


def test_a_free_response_conserves_energy_to_first_order(rig):
    """Forces held, no valves: the energy's largest error halves with the
    step (the step is first order, as Drake's for the MultibodyPlant: forces
    at the step's start, then ``q += dt q_dot``)."""
    name, scenario, model, reduced = rig
    errors = [_free_energy_error(name, scenario, reduced, model, dt)[0]
              for dt in (1e-3, 5e-4, 2.5e-4)]
    ratios = [a / b for a, b in zip(errors, errors[1:])]
    assert all(1.8 < r < 2.2 for r in ratios), (errors, ratios)
