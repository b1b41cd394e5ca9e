"""The reference hexapod (scenarios/hexapod.yaml) and an asymmetric 6-6 rig:
kinematics, inverse dynamics, M and h, and the MultibodyPlant, each against a
formulation the project does not share (tests/plant/independent_hexapod.py:
Newton-Euler per body with every joint reaction), finite differences, the
statics of each body and Drake's own dynamics of the open tree."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.multibody.tree import MultibodyForces
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

import independent_hexapod as ref
from hpm.plant import kinematics as k
from hpm.plant.dynamics import RigDynamicsModel, bias, inverse_dynamics, mass_matrix
from hpm.plant.multibody import (add_rig_plant, constraint_gaps, platform_state,
                                 set_platform_state, static_equilibrium_forces, velocity_map)
from hpm.plant.scenario import load_scenario, with_changes

HOME = np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
# Within the stroke and well away from singularities, about home.
SPAN = np.array([0.08, 0.08, 0.06, 0.12, 0.12, 0.15])


def _moved_points(seed: int):
    """The reference layout with each joint moved by up to 5 cm (seeded)."""
    rng = np.random.default_rng(seed)
    base, platform = ref.reference_geometry()
    return (base + rng.uniform(-0.05, 0.05, base.shape) * [1, 1, 0.4],
            platform + rng.uniform(-0.05, 0.05, platform.shape) * [1, 1, 0.4])


def _points_scenario(base, platform):
    hexapod = load_scenario("hexapod")
    return with_changes(hexapod, {"rig.geometry": _tagged("PointGeometry", {
        "base_points_m": np.round(base, 12).tolist(),
        "platform_points_m": np.round(platform, 12).tolist(),
        "min_length_m": 0.80, "max_length_m": 1.30})})


def _tagged(tag, value):
    from hpm.plant.files import Tagged

    return Tagged(tag, value)


RIGS = {"reference": None, "moved": 7}


@pytest.fixture(scope="module", params=list(RIGS))
def rigs(request):
    """(scenario, the independent formulation's rig) of the same mechanism."""
    if RIGS[request.param] is None:
        scenario = load_scenario("hexapod")
        independent = ref.reference_rig()
    else:
        base, platform = _moved_points(RIGS[request.param])
        scenario = _points_scenario(base, platform)
        independent = ref.reference_rig(base_joints=np.round(base, 12),
                                        platform_joints=np.round(platform, 12))
    return scenario, independent


def _states(n, seed):
    rng = np.random.default_rng(seed)
    q = HOME + rng.uniform(-1, 1, (n, 6)) * SPAN
    qd = rng.normal(size=(n, 6)) * [0.1, 0.1, 0.1, 0.3, 0.3, 0.3]
    qdd = rng.normal(size=(n, 6)) * [1.0, 1.0, 1.0, 3.0, 3.0, 3.0]
    return q, qd, qdd


def test_the_reference_hexapod_is_the_one_described():
    s = load_scenario("hexapod")
    m = k.mechanism(s.rig)
    base, platform = ref.reference_geometry()
    np.testing.assert_allclose(m.base, base, rtol=0, atol=1e-15)
    np.testing.assert_allclose(m.platform, platform, rtol=0, atol=1e-15)
    assert m.coordinates == ("x", "y", "z", "roll", "pitch", "yaw") and m.free
    lengths = k.inverse_kinematics(m.home, m)
    np.testing.assert_allclose(lengths, ref.reference_home_length(), rtol=0, atol=1e-14)
    assert round(lengths[0], 4) == 1.1112
    # Each base joint is joined to its nearest platform joint (at home, in world).
    world = platform + m.home[:3]
    nearest = np.argmin(np.linalg.norm(base[:, None, :] - world[None, :, :], axis=-1), axis=1)
    assert nearest.tolist() == list(range(6))
    r = s.rig
    assert (r.platform.mass_kg + r.payload.mass_kg, r.platform.com_m) == (250.0, [0.0, 0.0, 0.1])
    assert (r.platform.ixx_kg_m2, r.platform.iyy_kg_m2, r.platform.izz_kg_m2) == (20, 20, 35)
    assert (r.leg.cylinder_mass_kg, r.leg.cylinder_length_m, r.leg.cylinder_radius_m,
            r.leg.cylinder_com_m) == (12.0, 0.70, 0.05, 0.35)
    assert (r.leg.piston_mass_kg, r.leg.piston_length_m, r.leg.piston_radius_m,
            r.leg.piston_com_from_tip_m) == (6.0, 0.70, 0.02, 0.35)
    np.testing.assert_array_equal(m.min_lengths, 0.8)
    np.testing.assert_array_equal(m.max_lengths, 1.3)
    # The universal joints' first axes: unit(e_z x n_home).
    _, legs = k.leg_vectors(m.home, m)
    axes = np.cross([0.0, 0.0, 1.0], legs)
    np.testing.assert_allclose(m.first_axes(), axes / np.linalg.norm(axes, axis=-1,
                                                                      keepdims=True), atol=1e-15)


def test_kinematics_round_trip_and_jacobian(rigs):
    scenario, independent = rigs
    m = k.mechanism(scenario.rig)
    rng = np.random.default_rng(3)
    poses = HOME + rng.uniform(-1, 1, (2000, 6)) * SPAN * 1.6
    lengths = k.inverse_kinematics(poses, m)
    inside = np.all((lengths > m.min_lengths) & (lengths < m.max_lengths), axis=1)
    poses = poses[inside][:500]
    assert len(poses) == 500
    np.testing.assert_allclose(k.inverse_kinematics(poses, m),
                               [ref.inverse_kinematics(q, independent) for q in poses],
                               rtol=0, atol=1e-14)
    worst = 0.0
    for q in poses:
        back = k.forward_kinematics(k.inverse_kinematics(q, m), m)
        worst = max(worst, np.max(np.abs(back - q)))
    assert worst <= 1e-10, worst
    h = 1e-6
    for q in poses[:100]:
        columns = [(k.inverse_kinematics(q + h * e, m) - k.inverse_kinematics(q - h * e, m))
                   / (2 * h) for e in np.eye(6)]
        fd = np.stack(columns, axis=-1)
        jac = k.jacobian(q, m)
        assert np.max(np.abs(jac - fd)) <= 1e-7 * np.max(np.abs(jac))
        np.testing.assert_allclose(jac, ref.jacobian(q, independent), rtol=0, atol=1e-13)


def test_forward_kinematics_says_when_it_is_near_a_singularity():
    """At a yaw of 90 degrees the reference hexapod is singular (det J = 0).
    Just past it, Newton from home converges to the mirror pose on the near
    side (the lengths match; the pose is not the one the legs came from): it
    is reported near a singularity, and forward_kinematics raises rather than
    return it."""
    s = load_scenario("hexapod")
    m = k.mechanism(s.rig)
    assert abs(np.linalg.det(k.jacobian(HOME + [0, 0, 0, 0, 0, np.pi / 2], m))) < 1e-12
    for past in (1e-2, 1e-3):
        q = HOME + [0.0, 0.0, 0.0, 0.0, 0.0, np.pi / 2 + past]
        solution = k.solve_forward_kinematics(k.inverse_kinematics(q, m), m)
        assert solution.converged and np.max(np.abs(solution.q - q)) > past  # the mirror pose
        assert solution.near_singular and solution.condition > 300, solution
        with pytest.raises(k.KinematicsError, match="near a singular pose"):
            k.forward_kinematics(k.inverse_kinematics(q, m), m)
    # Well away from it, the pose comes back.
    q = HOME + [0.0, 0.0, 0.0, 0.0, 0.0, 0.5]
    np.testing.assert_allclose(k.forward_kinematics(k.inverse_kinematics(q, m), m), q,
                               atol=1e-12)
    # Unreachable lengths: not converged, and an error naming them.
    lengths = [1.29, 0.81, 1.29, 0.81, 1.29, 0.81]
    assert not k.solve_forward_kinematics(lengths, m).converged
    with pytest.raises(k.KinematicsError, match="did not converge"):
        k.forward_kinematics(lengths, m)


@pytest.fixture(scope="module")
def hexapod_plants(rigs):
    scenario, independent = rigs
    return scenario, independent, add_rig_plant(DiagramBuilder(), scenario.rig, 1e-3)


def test_at_rest_against_the_statics_of_every_body(hexapod_plants):
    scenario, independent, model = hexapod_plants
    dyn = RigDynamicsModel.from_rig(scenario.rig)
    context = model.plant.CreateDefaultContext()
    for q in _states(20, 5)[0]:
        mine = inverse_dynamics(dyn, q)
        reactions = ref.static_reactions(q, independent)
        np.testing.assert_allclose(mine, reactions.leg_forces, rtol=1e-9)
        np.testing.assert_allclose(mine, static_equilibrium_forces(model, q, context), rtol=1e-9)


def test_in_motion_against_newton_euler_per_body_and_drake_open_tree(hexapod_plants):
    """200 states: the independent Newton-Euler within 1e-9 (the barrels'
    joint-driven spin is about 2e-7 of the forces, so a looser bound would
    not see it missing); Drake's open tree (M vdot + C - tau_g, projected by
    the velocity map) within 1e-6, its vdot by central differences."""
    scenario, independent, model = hexapod_plants
    dyn = RigDynamicsModel.from_rig(scenario.rig)
    q, qd, qdd = _states(200, 11)
    mine = inverse_dynamics(dyn, q, qd, qdd)
    theirs = np.array([ref.inverse_dynamics(*state, independent) for state in zip(q, qd, qdd)])
    scale = np.max(np.abs(theirs), axis=1, keepdims=True)
    assert np.max(np.abs(mine - theirs) / scale) <= 1e-9
    plant = model.plant
    context = plant.CreateDefaultContext()
    forces = MultibodyForces(plant)
    h = 1e-5
    for qi, qdi, qddi, fi in zip(q, qd, qdd, mine):
        def v_full(t):
            set_platform_state(model, context, qi + qdi * t + 0.5 * qddi * t * t, qdi + qddi * t)
            return plant.GetVelocities(context).copy()

        v_dot = (v_full(h) - v_full(-h)) / (2 * h)
        phi = velocity_map(model, context, qi)
        set_platform_state(model, context, qi, qdi)
        plant.CalcForceElementsContribution(context, forces)
        tau = plant.CalcInverseDynamics(context, v_dot, forces)
        drake = np.linalg.solve(k.jacobian(qi, dyn.mechanism).T, phi.T @ tau)
        np.testing.assert_allclose(fi, drake, rtol=1e-6, atol=1e-6 * np.max(np.abs(fi)))


def test_mass_matrix_and_bias_reproduce_the_inverse_dynamics(rigs):
    scenario, _ = rigs
    dyn = RigDynamicsModel.from_rig(scenario.rig)
    q, qd, qdd = _states(200, 13)
    m_q = mass_matrix(dyn, q)
    h_q = bias(dyn, q, qd)
    lhs = np.einsum("nij,nj->ni", m_q, qdd) + h_q
    rhs = np.einsum("nji,nj->ni", k.jacobian(q, dyn.mechanism), inverse_dynamics(dyn, q, qd, qdd))
    assert np.max(np.abs(lhs - rhs) / np.max(np.abs(rhs), axis=1, keepdims=True)) <= 1e-12
    np.testing.assert_allclose(m_q, np.swapaxes(m_q, -1, -2), rtol=0, atol=1e-12)
    assert np.all(np.linalg.eigvalsh(m_q) > 0)
    # The kinetic energy of the independent formulation is q_dot^T M q_dot / 2.
    _, independent = rigs
    for qi, qdi, mi in list(zip(q, qd, m_q))[:20]:
        kinetic, _ = ref.energy(qi, qdi, independent)
        assert 0.5 * qdi @ mi @ qdi == pytest.approx(kinetic, rel=1e-12)


def _heave(t):
    """z = 1 + 0.05 sin(2 pi 0.5 t) about home, the rest at home."""
    w = 2 * np.pi * 0.5
    t = np.asarray(t, float)[:, None]
    q = HOME + np.array([0, 0, 0.05, 0, 0, 0]) * np.sin(w * t)
    qd = np.array([0, 0, 0.05 * w, 0, 0, 0]) * np.cos(w * t)
    qdd = -np.array([0, 0, 0.05 * w * w, 0, 0, 0]) * np.sin(w * t)
    return q, qd, qdd


def test_inverse_dynamics_forces_drive_the_plant_along_a_heave():
    """Open loop: the forces of a 0.05 m, 0.5 Hz heave, sampled at the 1 ms
    plant step, drive the hexapod's MultibodyPlant from the motion's initial
    state for 0.5 s within 1 mm and 1 mrad of it, its ball constraints closed
    within 1e-4 m, at a 1 ms and a 0.5 ms step."""
    from pydrake.systems.primitives import TrajectorySource
    from pydrake.trajectories import PiecewisePolynomial

    scenario = load_scenario("hexapod")
    dyn = RigDynamicsModel.from_rig(scenario.rig)
    deviations = []
    for step in (1e-3, 5e-4):
        builder = DiagramBuilder()
        model = add_rig_plant(builder, scenario.rig, step, counterbalance=False)
        times = np.arange(int(round(0.5 / step)) + 1) * step
        q, qd, qdd = _heave(times)
        forces = inverse_dynamics(dyn, q, qd, qdd)
        source = builder.AddSystem(TrajectorySource(PiecewisePolynomial.ZeroOrderHold(
            times, forces.T)))
        builder.Connect(source.get_output_port(), model.plant.get_actuation_input_port())
        diagram = builder.Build()
        context = diagram.CreateDefaultContext()
        plant_context = model.plant.GetMyContextFromRoot(context)
        set_platform_state(model, plant_context, q[0], qd[0])
        simulator = Simulator(diagram, context)
        worst_position = worst_angle = worst_gap = 0.0
        # Steps counted, not summed: 15 * 0.01 s is past the plant's 150th step.
        for n in range(round(0.01 / step), len(times), round(0.01 / step)):
            t = n * step
            simulator.AdvanceTo(t)
            pose, _ = platform_state(model, plant_context)
            error = np.abs(pose - _heave([t])[0][0])
            worst_position = max(worst_position, error[:3].max())
            worst_angle = max(worst_angle, error[3:].max())
            worst_gap = max(worst_gap, constraint_gaps(model, plant_context).max())
        deviations.append((worst_position, worst_angle, worst_gap))
    for position, angle, gap in deviations:
        assert position < 1e-3 and angle < 1e-3 and gap < 1e-4, deviations
        # Measured: at most 2.5e-8 m, 1e-15 rad and gaps of 3e-8 m at either step
        # (SAP's compliant constraints, not the forces): far inside those bounds.
        assert position < 1e-6 and angle < 1e-9 and gap < 1e-6, deviations


SIX = ("  valve:\n    k1_V_per_mm_s: [0.0333, 0.0333, 0.0333, 0.0333, 0.0333, 0.0333]\n"
       "    k2_V_per_N: [0.00124, 0.00124, 0.00124, 0.00124, 0.00124, 0.00124]\n"
       "controller:\n  k1_V_per_mm_s: [0.0333, 0.0333, 0.0333, 0.0333, 0.0333, 0.0333]\n"
       "  k2_V_per_N: [0.00124, 0.00124, 0.00124, 0.00124, 0.00124, 0.00124]\n")

BAD = [
    ("fewer legs than coordinates",
     "rig:\n  geometry: !CircleGeometry\n    base_angles_deg: [0, 120, 240]\n"
     "    platform_angles_deg: [60, 180, 300]\n  support: !NoSupport {}\n",
     "rig.geometry.base_angles_deg", "lays out 3 legs, where rig.support, a free platform"),
    ("the paper's support on six legs",
     "rig:\n  geometry: !CircleGeometry {}\n" + SIX, "rig.geometry.base_angles_deg",
     "leaves 3 coordinates (z, alpha, beta): one leg each"),
    ("two legs sharing a joint",
     "rig:\n  geometry: !CircleGeometry\n    base_angles_deg: [-15, -15, 105, 135, 225, 255]\n"
     "  support: !NoSupport {}\n" + SIX, "rig.geometry.base_angles_deg", "share a base joint"),
    ("a leg outside its stroke at home",
     "rig:\n  geometry: !CircleGeometry {max_length_m: 1.1}\n  support: !NoSupport {}\n" + SIX,
     "rig.support.home_pose", "outside its stroke"),
    ("a singular home pose",
     "rig:\n  geometry: !CircleGeometry {max_length_m: 1.6}\n  support: !NoSupport\n"
     "    home_pose: [0, 0, 1.0, 0, 0, 1.5707963]\n" + SIX, "rig.support.home_pose",
     "is singular"),
    ("a support with a free platform's coordinates",
     "rig:\n  support:\n    home_pose: [0, 0, 0.6, 0, 0, 0]\n", "rig.support.home_pose",
     "must be 3 finite numbers"),
    ("a per-leg list of the wrong length",
     "rig:\n  valve:\n    k1_V_per_mm_s: [0.02, 0.02]\n", "rig.valve.k1_V_per_mm_s",
     "must be 3 finite numbers (one per leg)"),
]


@pytest.mark.parametrize("text, field, allowed", [b[1:] for b in BAD], ids=[b[0] for b in BAD])
def test_a_bad_rig_file_is_refused_in_one_line_naming_the_field(tmp_path, text, field, allowed):
    from hpm.plant.errors import ScenarioError

    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    message = str(err.value)
    assert err.value.field == field and allowed in message, message
    assert "\n" not in message


@pytest.mark.parametrize("name", ["hexapod", "paper"])
def test_a_rig_round_trips_through_its_document_and_its_written_yaml(tmp_path, name):
    """What a run folder writes (Drake's yaml_dump_typed, each choice tagged)
    loads back to the same scenario, as does its plain document."""
    from pydrake.common.yaml import yaml_dump_typed

    from hpm.plant.scenario import scenario_document, scenario_from_document

    scenario = load_scenario(name)
    assert scenario_from_document(scenario_document(scenario), "document") == scenario
    path = tmp_path / "written.yaml"
    path.write_text(yaml_dump_typed(scenario))
    assert load_scenario(path) == scenario
    assert ("!CircleGeometry" in path.read_text()) == (name == "hexapod")
    assert ("!NoSupport" in path.read_text()) == (name == "hexapod")
