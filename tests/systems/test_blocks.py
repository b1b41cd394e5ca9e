"""Each controller block alone against its equation."""

import dataclasses as dc

import numpy as np
import pytest

from hpm.plant.kinematics import inverse_kinematics, length_rates
from hpm.plant.errors import ScenarioError
from hpm.plant.parameters import CCPMGains, Controller, Sensors
from hpm.systems.ccpm import CCPM
from hpm.systems.inverse_kinematics import InverseKinematics
from hpm.systems.sensors import StrokeSensors, measure
from hpm.systems.trajectories import CallableTrajectory, PaperTrajectory, WaypointTrajectory
from hpm.systems.tables import SampledMotion
from hpm.systems.trajectory_source import TrajectorySource
from hpm.systems.valve_law import ValveLaw


def _advance(system, context, update_count=1):
    for _ in range(update_count):
        values = system.EvalUniquePeriodicDiscreteUpdate(context)
        for i in range(values.num_groups()):
            context.SetDiscreteState(i, values.get_vector(i).get_value())


@pytest.mark.parametrize("number", [1, 2])
def test_trajectory_source_is_the_paper_formula_held_per_sample(number):
    motion = SampledMotion(PaperTrajectory(number), 0.01, 2.0)
    source = TrajectorySource(motion)
    context = source.CreateDefaultContext()
    t = motion.times[137]  # 1.37 s; asked between samples, the setpoint held since then
    context.SetTime(t + 0.004)
    out = source.get_output_port_desired_motion().Eval(context)
    if number == 1:
        q = [0.6 + 0.01 * t, 0.0, np.pi / 18 * np.sin(0.4 * np.pi * t)]
        qd = [0.01, 0.0, np.pi / 18 * 0.4 * np.pi * np.cos(0.4 * np.pi * t)]
        qdd = [0.0, 0.0, -np.pi / 18 * (0.4 * np.pi) ** 2 * np.sin(0.4 * np.pi * t)]
    else:
        w = 1.2 * np.pi
        q = [0.65 + 0.005 * t, np.pi / 16 * np.cos(w * t), np.pi / 16 * np.sin(w * t)]
        qd = [0.005, -np.pi / 16 * w * np.sin(w * t), np.pi / 16 * w * np.cos(w * t)]
        qdd = [0.0, -np.pi / 16 * w * w * np.cos(w * t), -np.pi / 16 * w * w * np.sin(w * t)]
    np.testing.assert_allclose(out, np.concatenate([q, qd, qdd]), atol=1e-14)
    # Past the horizon the last sample is held.
    context.SetTime(2.5)
    np.testing.assert_array_equal(source.get_output_port_desired_motion().Eval(context),
                                  motion.motions[-1])


def test_waypoint_spline_passes_waypoints_with_exact_derivatives():
    times = [0.0, 1.0, 2.5, 4.0]
    poses = [[0.6, 0, 0], [0.65, 0.05, 0.0], [0.7, 0.0, -0.08], [0.62, 0.0, 0.0]]
    traj = WaypointTrajectory(times, poses)
    np.testing.assert_allclose(traj.evaluate(np.array(times))[0], poses, atol=1e-14)
    np.testing.assert_allclose(traj.evaluate(0.0)[1], 0.0, atol=1e-14)  # starts at rest
    t = np.linspace(0.1, 3.9, 50)
    h = 1e-6
    fd = (traj.evaluate(t + h)[0] - traj.evaluate(t - h)[0]) / (2 * h)
    np.testing.assert_allclose(traj.evaluate(t)[1], fd, atol=1e-7)


def test_callable_trajectory_differentiates_numerically():
    paper = PaperTrajectory(2)
    traj = CallableTrajectory(lambda t: paper.evaluate(t)[0])
    t = np.array([0.3, 2.2])
    for mine, exact in zip(traj.evaluate(t), paper.evaluate(t)):
        np.testing.assert_allclose(mine, exact, atol=2e-6)


@pytest.mark.parametrize("from_the_samples, sample", [(True, 42), (True, 7), (False, 42)])
def test_inverse_kinematics_block(rig, from_the_samples, sample):
    """Its output is eqs. 7-9 of its input, whether the input is a sample it
    precomputed (looked up, at its own time or another's) or not (evaluated)."""
    motion = SampledMotion(PaperTrajectory(2), 0.01, 1.0)
    block = InverseKinematics(rig, motion)
    context = block.CreateDefaultContext()
    context.SetTime(motion.times[sample] + 0.0015)
    m = motion.motions[42] if from_the_samples else np.r_[0.66, 0.1, -0.05, 0.01, 0.3, -0.2,
                                                          0, 0, 0]
    block.get_input_port_desired_motion().FixValue(context, m)
    q, qd = m[:3], m[3:6]
    np.testing.assert_allclose(block.get_output_port_desired_lengths().Eval(context),
                               inverse_kinematics(q, rig), rtol=1e-15)
    np.testing.assert_allclose(block.get_output_port_desired_length_rates().Eval(context),
                               length_rates(q, qd, rig), rtol=1e-15)


@pytest.mark.parametrize("from_the_samples", [True, False])
def test_inverse_dynamics_block(from_the_samples):
    from hpm.plant.dynamics import RigDynamicsModel, inverse_dynamics
    from hpm.plant.parameters import Scenario
    from hpm.systems.inverse_dynamics import InverseDynamics

    model = RigDynamicsModel.from_rig(Scenario().rig)
    motion = SampledMotion(PaperTrajectory(2), 0.01, 1.0)
    block = InverseDynamics(model, motion)
    context = block.CreateDefaultContext()
    context.SetTime(motion.times[17] + 0.0015)
    m = motion.motions[17] if from_the_samples else motion.motions[17] + 1e-3
    block.get_input_port_desired_motion().FixValue(context, m)
    np.testing.assert_allclose(block.get_output_port_computed_force().Eval(context),
                               inverse_dynamics(model, m[:3], m[3:6], m[6:9]), rtol=1e-13)


@pytest.mark.parametrize("with_force", [False, True])
def test_valve_law_is_eq24_25(with_force):
    """Built from the scenario's controller section, in its units: k1 in
    V/(mm/s), so the command is k1 [V/(mm/s)] x 1000 x (V + K_p e) [m/s]."""
    controller = Controller(k1_V_per_mm_s=[0.0206, 0.0191, 0.0202],
                            k2_V_per_N=[0.047, 0.0314, 0.0314], kp_per_s=20.0)
    law = ValveLaw(controller, with_force=with_force)
    k1 = np.array([0.0206, 0.0191, 0.0202]) * 1e3   # V per m/s, by hand
    k2 = np.array([0.047, 0.0314, 0.0314])
    context = law.CreateDefaultContext()
    l_d, v, l_m, f = [0.61, 0.62, 0.63], [0.01, -0.02, 0.03], [0.60, 0.625, 0.64], [100, 90, 80]
    law.get_input_port_desired_lengths().FixValue(context, l_d)
    law.get_input_port_velocity_command().FixValue(context, v)
    law.get_input_port_measured_lengths().FixValue(context, l_m)
    if with_force:
        law.get_input_port_computed_force().FixValue(context, f)
    np.testing.assert_allclose(law.get_output_port_valve_command().Eval(context), 0.0)  # held
    _advance(law, context)
    hand = k1 * (np.array(v) + 20.0 * (np.array(l_d) - np.array(l_m)))
    if with_force:
        hand = hand + k2 * np.array(f)
    np.testing.assert_allclose(law.get_output_port_valve_command().Eval(context), hand, rtol=1e-14)
    # 1 mm/s of error on cylinder 1 alone: 20.6 mV per mm/s, x K_p = 20/s.
    law.get_input_port_velocity_command().FixValue(context, [0.0, 0.0, 0.0])
    law.get_input_port_measured_lengths().FixValue(context, l_d)
    law.get_input_port_desired_lengths().FixValue(context, [l_d[0] + 1e-3, l_d[1], l_d[2]])
    if with_force:
        law.get_input_port_computed_force().FixValue(context, [0.0, 0.0, 0.0])
    _advance(law, context, 2)
    np.testing.assert_allclose(law.get_output_port_valve_command().Eval(context),
                               [0.0206 * 20.0, 0.0, 0.0], rtol=1e-13, atol=1e-15)


def test_blocks_refuse_values_outside_the_fields_ranges():
    """The units slip the scenario's ranges catch: k1 given in V s/m where
    V/(mm/s) is meant, a negative gain."""
    with pytest.raises(ScenarioError, match=r"controller\.k1_V_per_mm_s.*\[1e-06, 10\]"):
        ValveLaw(Controller(k1_V_per_mm_s=[20.6, 19.1, 20.2]), with_force=False)
    with pytest.raises(ScenarioError, match=r"controller\.ccpm\.kiv_per_s2"):
        CCPM(CCPMGains(kiv_per_s2=-1.0), 0.01)
    with pytest.raises(ScenarioError, match=r"rig\.sensors\.noise_std_m"):
        StrokeSensors(Sensors(noise_std_m=-1e-3))


def test_ccpm_is_eq29_with_clamped_integral():
    ccpm = CCPM(CCPMGains(kv_per_s=20.0, kiv_per_s2=40.0, integral_limit_m_s=0.001), 0.01)
    context = ccpm.CreateDefaultContext()
    rates, err = np.array([0.1, -0.1, 0.0]), np.array([0.002, -0.001, 0.05])
    ccpm.get_input_port_desired_length_rates().FixValue(context, rates)
    ccpm.get_input_port_contour_error().FixValue(context, err)
    np.testing.assert_allclose(ccpm.get_output_port_velocity_command().Eval(context), rates + 20 * err)
    _advance(ccpm, context, 3)
    integral = np.clip(3 * 0.01 * err, -0.001, 0.001)  # third component clamps
    assert integral[2] == 0.001
    np.testing.assert_allclose(ccpm.get_output_port_velocity_command().Eval(context),
                               rates + 20 * err + 40 * integral, rtol=1e-12)


def test_ccpm_block_is_its_equation_functions_to_the_bit():
    """Sample by sample, the block's command and integral are what
    ccpm_velocity and integrate_contour_error give, to the bit (the clamp
    acting on one axis)."""
    from hpm.systems.ccpm import ccpm_velocity, integrate_contour_error

    rng = np.random.default_rng(9)
    kv, kiv, limit, period = 23.7, 41.3, 0.0004, 0.01
    ccpm = CCPM(CCPMGains(kv_per_s=kv, kiv_per_s2=kiv, integral_limit_m_s=limit), period)
    context = ccpm.CreateDefaultContext()
    integral = np.zeros(3)
    for _ in range(40):
        rates, err = rng.normal(0, 0.05, 3), rng.normal(0, 0.002, 3) + [0.0, 0.0, 0.004]
        ccpm.get_input_port_desired_length_rates().FixValue(context, rates)
        ccpm.get_input_port_contour_error().FixValue(context, err)
        np.testing.assert_array_equal(ccpm.get_output_port_velocity_command().Eval(context),
                                      ccpm_velocity(rates, err, integral, kv, kiv))
        _advance(ccpm, context)
        integral = integrate_contour_error(integral, err, period, limit)
        np.testing.assert_array_equal(ccpm.integral(context), integral)
    assert integral[2] == limit


def test_sensors_sample_on_the_period_and_hold():
    sensors = StrokeSensors(Sensors())
    context = sensors.CreateDefaultContext()
    sensors.set_initial_reading(context, [0.6, 0.6, 0.6])
    sensors.get_input_port_piston_state().FixValue(context, [0.61, 0.62, 0.63, 0, 0, 0])
    attrs = sensors.GetUniquePeriodicDiscreteUpdateAttribute()
    assert attrs.period_sec() == pytest.approx(0.01)
    assert attrs.offset_sec() == 0.0
    np.testing.assert_allclose(sensors.get_output_port_measured_lengths().Eval(context), 0.6)
    _advance(sensors, context)
    np.testing.assert_allclose(sensors.get_output_port_measured_lengths().Eval(context),
                               [0.61, 0.62, 0.63])


def test_quantisation_and_seeded_noise():
    quant = Sensors(quantization_m=0.001)
    np.testing.assert_allclose(measure([0.6004, 0.6006, 0.59949], 3, quant), [0.600, 0.601, 0.599])
    noisy = Sensors(noise_std_m=1e-4, seed=7)
    a = np.array([measure([0.6] * 3, k, noisy) for k in range(4000)])
    b = np.array([measure([0.6] * 3, k, noisy) for k in range(4000)])
    np.testing.assert_array_equal(a, b)  # deterministic for a seed
    assert abs(np.std(a - 0.6) - 1e-4) < 5e-6  # 4000 x 3 samples: 2 % of sigma
    other = np.array([measure([0.6] * 3, k, dc.replace(noisy, seed=8)) for k in range(10)])
    assert not np.allclose(other, a[:10])


@pytest.mark.parametrize("controller", ["velocity", "ccpm_force"])
def test_logged_setpoints_are_what_the_blocks_output(controller):
    """The run log's reference columns equal the source, inverse kinematics
    and inverse dynamics blocks of the diagram, evaluated between samples."""
    from hpm.analysis.run.simulation import simulate
    from hpm.diagrams.variants import build_controller
    from hpm.plant.parameters import Scenario

    scenario = Scenario(name="paper")
    log = simulate(controller, 2, scenario, 0.3)
    loop = build_controller(controller, PaperTrajectory(2), scenario, with_logs=False,
                            duration=0.3)
    context = loop.diagram.CreateDefaultContext()
    source, ik = loop.block("trajectory_source"), loop.block("inverse_kinematics")
    for row, t in enumerate(log.t):
        context.SetTime(t + 0.004)  # between samples: the held setpoint of sample t
        q_ref = source.get_output_port_desired_motion().Eval(
            source.GetMyContextFromRoot(context))[:3]
        np.testing.assert_allclose(log.columns("z_ref_m", "alpha_ref_rad", "beta_ref_rad")[row],
                                   q_ref, rtol=0, atol=1e-15)
        np.testing.assert_allclose(log.columns("l1_ref_m", "l2_ref_m", "l3_ref_m")[row],
                                   ik.get_output_port_desired_lengths().Eval(
                                       ik.GetMyContextFromRoot(context)), atol=1e-15)
        f_ref = log.columns("f1_ref_N", "f2_ref_N", "f3_ref_N")[row]
        if "inverse_dynamics" not in loop.blocks:
            assert np.all(f_ref == 0.0)
        else:
            force = loop.block("inverse_dynamics")
            np.testing.assert_allclose(f_ref, force.get_output_port_computed_force()
                                       .Eval(force.GetMyContextFromRoot(context)), rtol=1e-12)


def test_ideal_sensors_read_like_the_leaf_system():
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import Sine, VectorLogSink

    from hpm.systems.sensors import IdealStrokeSensors

    # The third reads the lengths out of a longer state, in another order.
    pick = np.zeros((3, 6))
    pick[[0, 1, 2], [4, 2, 0]] = 1.0
    order = [4, 2, 0, 1, 3, 5]  # wave[order] puts lengths 0, 1, 2 at rows 0, 1, 2

    logs = []
    for block in (StrokeSensors(Sensors()), IdealStrokeSensors(Sensors()),
                  IdealStrokeSensors(Sensors(), selector=pick)):
        builder = DiagramBuilder()
        sensors = builder.AddSystem(block)
        phases = np.arange(6.0)
        if sensors.get_input_port_piston_state() is None:
            phases = phases[np.argsort(order)]
        wave = builder.AddSystem(Sine(np.full(6, 0.1), np.full(6, 7.0), phases, True))
        builder.Connect(wave.get_output_port(0), sensors.get_input_port(0))
        sink = builder.AddSystem(VectorLogSink(3, 0.001))
        builder.Connect(sensors.get_output_port_measured_lengths(), sink.get_input_port())
        diagram = builder.Build()
        context = diagram.CreateDefaultContext()
        sensors.set_initial_reading(sensors.GetMyMutableContextFromRoot(context), [0.6, 0.6, 0.6])
        Simulator(diagram, context).AdvanceTo(0.1)
        logs.append(sink.FindLog(context).data())
    np.testing.assert_array_equal(logs[0], logs[1])
    np.testing.assert_array_equal(logs[0], logs[2])
    assert len(np.unique(logs[0][0])) > 5  # it really sampled a moving input


def _held_commands(block, inputs, offset, samples, period):
    """Drive ``block`` with ``inputs[name](k)`` fixed per sample and return its
    (only) output just after each event (``offset + k period``)."""
    from pydrake.systems.analysis import Simulator

    context = block.CreateDefaultContext()
    simulator = Simulator(block, context)
    out = []
    for k in range(samples):
        for name, values in inputs.items():
            block.GetInputPort(name).FixValue(context, values(k))
        simulator.AdvanceTo(offset + k * period + 1e-6)
        out.append(block.get_output_port(0).Eval(context).copy())
    return np.array(out)


def test_ccpm_into_the_valve_law_is_eqs_25_29_sample_by_sample():
    """CCPM -> ValveLaw over a dozen samples, fed contour errors and rates,
    commands what eqs. 25 and 29 give with the clamped integral of the
    samples before each (:func:`integrate_contour_error`)."""
    from pydrake.systems.framework import DiagramBuilder
    from hpm.systems.ccpm import ccpm_velocity, integrate_contour_error
    from hpm.systems.valve_law import valve_command

    rng = np.random.default_rng(4)
    n, period, offset = 12, 0.01, 0.004
    desired, rates, measured = (rng.normal(size=(n, 3)) for _ in range(3))
    errors = rng.normal(size=(n, 3)) * 0.004
    errors[:, 1] = 0.03  # this axis runs into the integral clamp
    k1, k2, kp, kv, kiv, limit = np.array([0.29, 0.30, 0.31]), 0.05, 5.0, 20.0, 40.0, 0.001
    builder = DiagramBuilder()
    ccpm = builder.AddSystem(CCPM(CCPMGains(kv_per_s=kv, kiv_per_s2=kiv, integral_limit_m_s=limit),
                                  period, offset=offset))
    law = builder.AddSystem(ValveLaw(Controller(sample_period_s=period, kp_per_s=kp,
                                                k1_V_per_mm_s=list(k1), k2_V_per_N=[k2] * 3),
                                     with_force=False, offset=offset))
    builder.Connect(ccpm.get_output_port_velocity_command(), law.get_input_port_velocity_command())
    builder.ExportInput(ccpm.get_input_port_desired_length_rates(), "rates")
    builder.ExportInput(ccpm.get_input_port_contour_error(), "errors")
    builder.ExportInput(law.get_input_port_desired_lengths(), "desired")
    builder.ExportInput(law.get_input_port_measured_lengths(), "measured")
    builder.ExportOutput(law.get_output_port_valve_command())
    signals = {"rates": rates, "errors": errors, "desired": desired, "measured": measured}
    held = _held_commands(builder.Build(), {k: (lambda i, v=v: v[i]) for k, v in signals.items()},
                          offset, n, period)
    integral = [np.zeros(3)]
    for e in errors[:-1]:
        integral.append(integrate_contour_error(integral[-1], e, period, limit))
    hand = np.array([valve_command(desired[i], ccpm_velocity(rates[i], errors[i], integral[i],
                                                             kv, kiv), measured[i], k1 * 1e3, k2,
                                   kp) for i in range(n)])
    np.testing.assert_allclose(held, hand, rtol=1e-13, atol=1e-12)
    assert np.max(np.abs(integral[-1][1])) == limit
    assert len(np.unique(held[:, 0])) == n  # a new command every sample


def test_motion_table_is_the_same_in_chunks():
    """Long runs precompute the computed force a chunk at a time (bounded
    memory); row for row the table is the one computed at once."""
    from hpm.plant.dynamics import RigDynamicsModel, inverse_dynamics
    from hpm.plant.parameters import Scenario
    from hpm.systems.tables import chunked

    model = RigDynamicsModel.from_rig(Scenario(name="paper").rig)
    motions = np.hstack(PaperTrajectory(2).evaluate(np.arange(50) * 0.01))

    def force(m):
        return inverse_dynamics(model, m[:, :3], m[:, 3:6], m[:, 6:9])

    whole = chunked(force, motions, chunk=10**6)
    np.testing.assert_array_equal(chunked(force, motions, chunk=7), whole)
    assert np.all(np.abs(whole) > 1.0)
