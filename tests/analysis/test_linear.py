"""The linear model against the nonlinear rig, hand equations and simulation."""

import dataclasses as dc
import json
import math

import control
import numpy as np
import pytest

from hpm.analysis.design.linear import variant_analysis, write_linear
from hpm.analysis.design.margins import continuous_poles
from hpm.analysis.design.plant_model import PlantLinearisation, RigLinearModel, controller_model, holding_command, linearize_plant, path_tangent, rig_linear_model, sample_with_delay, valve_to_stroke
from hpm.analysis.errors import LinearisationError
from hpm.systems.hydraulics import rig_actuator_constants
from sine import open_loop_sine_run, sine_fit
from hpm.analysis.run.simulation import simulate
from hpm.plant.inertia import platform_mass
from hpm.plant.kinematics import inverse_kinematics, jacobian, leg_vectors, rotation
from hpm.plant.parameters import GRAVITY, CompressibleActuator, Scenario, SteadyActuator
from hpm.plant.files import Tagged
from hpm.plant.scenario import load_scenario, with_changes
from hpm.systems.trajectories import CallableTrajectory, PaperTrajectory

POSE = np.array([0.70, 0.05, -0.04])


@pytest.fixture(scope="module")
def paper():
    return load_scenario("paper")


@pytest.fixture(scope="module")
def model(paper):
    return rig_linear_model(paper, POSE)


@pytest.mark.parametrize("frequency, duration", [(0.5, 5.0), (2.0, 1.5), (10.0, 0.5)])
def test_sine_response_matches_the_nonlinear_rig(paper, model, frequency, duration):
    amplitude = 0.05  # [V] on the ~4 V holding command
    t, lengths = open_loop_sine_run(paper, POSE, 0, frequency, amplitude, duration)
    poles = continuous_poles(model.valve.poles(), model.plant.time_step)
    # The slow drift: the z integrator and the unstable tilt, fitted beside the sine.
    drift = [p.real for p in poles if abs(p.imag) < 1e-9 and p.real > 1e-3]
    start = duration - 2.0 / frequency
    expected = np.asarray(model.valve(np.exp(2j * math.pi * frequency * model.plant.time_step)))
    for i in range(3):
        measured = sine_fit(t, lengths[:, i], frequency, start, drift) / amplitude
        predicted = complex(expected[i, 0])
        assert abs(measured) == pytest.approx(abs(predicted), rel=0.03), (frequency, i)
        phase = math.degrees(np.angle(measured / predicted))
        assert abs(phase) < 5.0, (frequency, i, phase)


def _potential(q, rig, force, counterbalance):
    """Gravity of every body less the work of constant cylinder forces [J]."""
    p, legs = leg_vectors(q, rig)
    lengths = np.linalg.norm(legs, axis=-1)
    n = legs / lengths[:, None]
    platform = platform_mass(rig)
    height = q[0] + (rotation(q[1], q[2]) @ platform.com)[2]
    energy = platform.mass * GRAVITY * height - counterbalance * q[0]
    leg = rig.leg
    for i in range(3):
        energy += leg.cylinder_mass_kg * GRAVITY * leg.cylinder_com_m * n[i, 2]
        energy += leg.piston_mass_kg * GRAVITY * (legs[i, 2] - leg.piston_com_from_tip_m * n[i, 2])
    return energy - force @ lengths


def test_open_loop_has_the_unstable_tilt_of_the_hand_model(paper, model):
    """Quasi-static hand model: the valve law is a damper ``k1 / k2`` on each
    stroke, gravity over the support's axes a negative spring; the slow poles
    are ``eig(-D^-1 K)`` with ``D = J^T diag(k1/k2) J``, ``K`` the Hessian
    of the potential under the holding forces (inertia neglected: ~1 %)."""
    rig = paper.rig
    force = model.plant.equilibrium_force
    h = 1e-4
    hessian = np.zeros((3, 3))
    for a in range(3):
        for b in range(3):
            da, db = np.eye(3)[a] * h, np.eye(3)[b] * h
            hessian[a, b] = (_potential(POSE + da + db, rig, force, rig.support.counterbalance_force_N)
                             - _potential(POSE + da - db, rig, force, rig.support.counterbalance_force_N)
                             - _potential(POSE - da + db, rig, force, rig.support.counterbalance_force_N)
                             + _potential(POSE - da - db, rig, force, rig.support.counterbalance_force_N)
                             ) / (4 * h * h)
    damping = np.asarray(rig.valve.k1_V_per_mm_s) * 1e3 / np.asarray(rig.valve.k2_V_per_N)
    j = jacobian(POSE, rig)
    hand = np.sort(np.linalg.eigvals(-np.linalg.solve(j.T @ np.diag(damping) @ j, hessian)).real)
    poles = continuous_poles(model.valve.poles(), model.plant.time_step)
    unstable = np.sort([p.real for p in poles if p.real > 1e-6])
    assert len(unstable) == 2 and np.all(hand[1:] > 0.05)
    np.testing.assert_allclose(unstable, hand[1:], rtol=0.03)
    # The third is the height: the counterbalanced platform has no stiffness in z.
    assert abs(hand[0]) < 1e-3 and np.min(np.abs(poles)) < 1e-6


def test_every_variant_closes_stable(paper, model):
    tangent = path_tangent(PaperTrajectory(1), paper.rig, 1.0)
    for ccpm in (False, True):
        result = variant_analysis(model, controller_model(paper, ccpm=ccpm,
                                                                       tangent=tangent))
        assert result["stable"]
        assert max(p[0] for p in result["closed_loop_poles_rad_s"]) < 0.0


@pytest.mark.parametrize("share", [0.5, 0.0])
def test_finite_differences_agree_with_drake_linearize(paper, share):
    """Drake differentiates the step, the stroke joints' damping included:
    central differences of the same step give the same plant."""
    scenario = dc.replace(paper, rig=dc.replace(paper.rig, actuator=SteadyActuator(
        implicit_damping_share=share)))
    automatic = linearize_plant(scenario, POSE, method="autodiff")
    differenced = linearize_plant(scenario, POSE, method="finite_difference")
    assert automatic.method == "autodiff" and differenced.method == "finite_difference"
    for frequency in (0.5, 2.0, 10.0):
        z = np.exp(2j * math.pi * frequency * automatic.time_step)
        a, b = np.asarray(automatic.system(z)), np.asarray(differenced.system(z))
        assert np.max(np.abs(a - b)) < 1e-5 * np.max(np.abs(a))


def _hand_sampled_cylinder(k1, k2, tau, h, period_steps, delay_steps, samples=40):
    """Pulse response of one massless cylinder under the steady law, written
    out step by step: spool ``x += (1 - e^(-h/tau)) (u - x)``, stroke
    ``l += h (x / k2) / (k1 / k2)``, command held from ``delay_steps`` after
    its sample; the stroke read every ``period_steps``. Returns the 10 ms
    transfer function as a python-control ``tf``."""
    decay = math.exp(-h / tau)
    x = length = 0.0
    readings = []
    for n in range(samples * period_steps):
        if n % period_steps == 0:
            readings.append(length)
        command = 1.0 if delay_steps <= n < period_steps + delay_steps else 0.0
        length += h * (x / k2) / (k1 / k2)
        x = decay * x + (1.0 - decay) * command
    g = np.array(readings)
    # From sample K on the spool has settled (to rounding): g_k = g_K, an integrator.
    settled = np.abs(g - g[-1]) <= 1e-15 * abs(g[-1])
    big_k = int(np.flatnonzero(~settled)[-1]) + 1
    # G(z) = sum_{k<K} g_k z^-k + g_K z^-K / (1 - z^-1), over z^K (z - 1).
    numerator = np.polyadd(np.polymul(np.r_[g[:big_k], 0.0], [1.0, -1.0]), [g[big_k], 0.0])
    denominator = np.polymul(np.r_[1.0, np.zeros(big_k)], [1.0, -1.0])
    return control.tf(numerator, denominator, h * period_steps)


# python-control evaluates the hand tf at z = 1 too, where its integrator's pole sits.
@pytest.mark.filterwarnings("ignore:divide by zero", "ignore:invalid value")
@pytest.mark.parametrize("kp", [20.0, 60.0])
def test_margins_match_a_hand_assembled_loop(kp):
    """The module's assembly (spool, steady law, delay, holds) on a massless
    plant whose own step carries the whole damping, against the same loop
    written out by hand; margins by python-control's polynomial method."""
    scenario = with_changes(Scenario(name="hand"), {
        "rig.actuator": Tagged("SteadyActuator", {"implicit_damping_share": 1.0}),
        "controller.kp_per_s": kp})
    c = scenario.rig.valve
    k1 = np.asarray(c.k1_V_per_mm_s) * 1e3
    k2 = np.asarray(c.k2_V_per_N)
    h = scenario.simulation.time_step_s
    damping = k1 / k2
    eye = np.eye(3)
    plant = control.ss(eye, h * np.diag(1.0 / damping), np.vstack([np.zeros((3, 3)), eye]),
                       np.vstack([np.diag(1.0 / damping), np.zeros((3, 3))]), h)
    fake = PlantLinearisation(POSE, h, plant, np.zeros(3), np.zeros(3), "hand", 0.0,
                                     np.zeros(0), damping)
    valve = valve_to_stroke(scenario, fake)
    period, delay = scenario.controller.sample_period_s, scenario.controller.computation_delay_s
    model = RigLinearModel(fake, valve, sample_with_delay(valve, period, delay),
                                  period, delay)
    result = variant_analysis(model, controller_model(scenario, ccpm=False))
    tau = 1.0 / (2.0 * math.pi * c.bandwidth_hz)
    for i in range(3):
        hand = _hand_sampled_cylinder(k1[i], k2[i], tau, h, 10, 2)
        gm, pm, _, _, _, _ = control.stability_margins(k1[i] * kp * hand, method="poly")
        assert result["gain_margin_db"][i] == pytest.approx(20 * math.log10(gm), abs=1e-6)
        assert result["phase_margin_deg"][i] == pytest.approx(pm, abs=1e-6)


def _hold_with_a_nudge(pose):
    """Hold ``pose`` after a smooth 0.1 s nudge of 1 mm and 2 mrad."""
    nudge = np.array([1e-3, 2e-3, -2e-3])

    def q(t):
        s = min(max(t / 0.1, 0.0), 1.0)
        return pose + nudge * (3 * s * s - 2 * s ** 3)

    return CallableTrajectory(q, name="nudge")


def _oscillation(log, start, stop):
    t = log.t
    error = log.columns("l1_ref_m", "l2_ref_m", "l3_ref_m") - log.columns("l1_m", "l2_m", "l3_m")
    window = error[(t >= start) & (t < stop)]
    return float(np.max(np.abs(window - window.mean(axis=0))))


def test_kp_past_the_gain_margin_oscillates_and_below_it_settles(paper):
    """All three loops' K_p scaled together: the joint gain margin."""
    pose = POSE
    model = rig_linear_model(paper, pose)
    result = variant_analysis(model, controller_model(paper, ccpm=False))
    critical = paper.controller.kp_per_s * 10 ** (result["joint_gain_margin_db"] / 20.0)
    trajectory = _hold_with_a_nudge(pose)
    envelopes = {}
    for factor in (1.15, 0.85):
        scenario = dc.replace(paper, controller=dc.replace(paper.controller,
                                                           kp_per_s=factor * critical))
        log = simulate("velocity", trajectory, scenario, 5.0)
        envelopes[factor] = (_oscillation(log, 0.5, 1.5), _oscillation(log, 4.0, 5.0))
    early, late = envelopes[1.15]
    assert late >= early > 1e-5
    early, late = envelopes[0.85]
    assert late < 0.1 * early


def test_bad_inputs_are_named(paper):
    with pytest.raises(LinearisationError, match="pose"):
        linearize_plant(paper, [0.95, 0.0, 0.0])
    compressible = dc.replace(paper, rig=dc.replace(paper.rig, actuator=CompressibleActuator()))
    with pytest.raises(LinearisationError, match="rig.actuator"):
        linearize_plant(compressible, POSE)
    with pytest.raises(LinearisationError, match="command_limit_V"):
        linearize_plant(load_scenario("paper_literal"), [0.6, 0.0, 0.0])
    with pytest.raises(LinearisationError, match="method"):
        linearize_plant(paper, POSE, method="symbolic")
    assert np.all(inverse_kinematics(POSE, paper.rig) < 0.9)


def test_the_holding_command_holds_a_rig_with_a_null_offset_and_a_dead_zone(paper):
    """Driven by its holding command alone, a rig whose valves have a null
    offset and a dead zone stays at the pose: ignoring the offset's 0.1 V
    would move cylinder 1 at about 0.1 V / k1 = 5 mm/s."""
    rig = dc.replace(paper.rig, valve=dc.replace(paper.rig.valve, null_offset_V=[0.1, -0.05, 0.0],
                                                 dead_zone_V=0.05))
    scenario = dc.replace(paper, rig=rig)
    constants = rig_actuator_constants(rig)
    force = np.array([400.0, -300.0, 250.0])
    np.testing.assert_allclose(holding_command(constants, force),
                               constants.k2 * force + [0.05, -0.05, 0.05] - [0.1, -0.05, 0.0],
                               rtol=0, atol=1e-15)
    t, lengths = open_loop_sine_run(scenario, POSE, 0, 1.0, 0.0, 1.0)
    start = inverse_kinematics(POSE, rig)
    # The tilt is unstable (+0.15, +0.19 rad/s), but from rest at the
    # equilibrium only rounding moves it.
    assert np.max(np.abs(lengths - start)) < 1e-6


@pytest.fixture(scope="module")
def written(paper, tmp_path_factory):
    """``hpm linearize``'s files at POSE on path 1, and the objects behind them."""
    tangent = path_tangent(PaperTrajectory(1), paper.rig, 0.0)
    out = tmp_path_factory.mktemp("linear")
    result = write_linear(paper, POSE, tangent, out, formats=("npz", "mat"))
    return result["models"], out


def test_each_returned_loop_has_the_margins_of_linear_json(written):
    """python-control on the returned objects, two ways, against linear.json.

    ``control.stability_margins`` with its default method roots a polynomial
    built from the realisation and, on loops holding near pole-zero
    cancellations, reports crossings where ``Im L != 0``; on the frequency
    response (``method="frd"``) it agrees. The exact check: at the crossovers
    in linear.json the returned loop has ``|L| = 10^(-GM/20)`` and ``angle
    L = -180 deg``, and ``|L| = 1`` with ``angle L = PM - 180 deg``."""
    linear_models_, out = written
    stored = json.loads((out / "linear.json").read_text())
    for name, loops in linear_models_.loops.items():
        for i, loop in enumerate(loops):
            cylinder = stored["variants"][name]["cylinders"][i]
            gm, pm = cylinder["gain_margin_db"], cylinder["phase_margin_deg"]
            f_pc, f_gc = cylinder["phase_crossover_hz"], cylinder["gain_crossover_hz"]
            response = complex(np.asarray(loop(np.exp(2j * math.pi * f_pc * loop.dt))).item())
            assert abs(response) == pytest.approx(10.0 ** (-gm / 20.0), rel=1e-9)
            assert abs(abs(math.degrees(np.angle(response))) - 180.0) < 1e-7
            response = complex(np.asarray(loop(np.exp(2j * math.pi * f_gc * loop.dt))).item())
            assert abs(response) == pytest.approx(1.0, rel=1e-9)
            assert math.degrees(np.angle(response)) + 180.0 == pytest.approx(pm, abs=1e-7)
            frd_gm, frd_pm, *_ = control.stability_margins(loop, method="frd")
            assert 20.0 * math.log10(frd_gm) == pytest.approx(gm, abs=1e-5), (name, i)
            assert frd_pm == pytest.approx(pm, abs=1e-5), (name, i)


def test_linear_json_matrices_rebuild_the_returned_objects(written):
    linear_models_, tmp_path = written
    stored = json.loads((tmp_path / "linear.json").read_text())["matrices"]
    arrays = np.load(tmp_path / "linear.npz")
    import scipy.io

    mat = scipy.io.loadmat(tmp_path / "linear.mat")
    checks = [("plant", linear_models_.plant, stored["plant"])]
    checks += [(f"controllers_{n}", k, stored["controllers"][n])
               for n, k in linear_models_.controllers.items()]
    checks += [(f"loops_{n}_{i + 1}", loop, stored["loops"][n][i])
               for n, loops in linear_models_.loops.items() for i, loop in enumerate(loops)]
    for prefix, system, document in checks:
        rebuilt = control.ss(*(np.asarray(document[k], float).reshape(np.shape(getattr(system, k)))
                               for k in "ABCD"), document["dt"])
        z = np.exp(2j * math.pi * 3.0 * system.dt)
        np.testing.assert_allclose(np.asarray(rebuilt(z)), np.asarray(system(z)), rtol=1e-12,
                                   atol=1e-15)
        for key in "ABCD":
            np.testing.assert_array_equal(arrays[f"{prefix}_{key}"],
                                          np.atleast_2d(getattr(system, key)))
            np.testing.assert_array_equal(mat[f"{prefix}_{key}"],
                                          np.atleast_2d(getattr(system, key)))
    # The closed loop from linear.json's matrices alone has linear.json's poles.
    document = json.loads((tmp_path / "linear.json").read_text())

    def system(doc):
        return control.ss(*(np.asarray(doc[k], float) for k in "ABCD"), doc["dt"])

    for name in ("velocity", "ccpm"):
        closed = control.feedback(control.series(system(stored["controllers"][name]),
                                                 system(stored["plant"])), np.eye(3))
        poles = continuous_poles(closed.poles(), document["sample_period_s"])
        expected = np.array([complex(*p) for p in
                             document["variants"][name]["closed_loop_poles_rad_s"]])
        np.testing.assert_allclose(np.sort_complex(poles), np.sort_complex(expected), rtol=1e-7,
                                   atol=1e-6)
