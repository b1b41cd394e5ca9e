"""The valve's square-root orifice law (``rig.actuator: !OrificeActuator``)
against Merritt's formula by hand, in the block and in the rig, and its
constants against the paper's calibration."""

import dataclasses as dc
import math

import numpy as np
import pytest
from scipy.optimize import brentq
from pydrake.systems.framework import DiagramBuilder

from hpm.analysis.run.calibration import calibration_runs, fit_constants, run_calibration
from hpm.diagrams.rig import add_rig
from hpm.plant.multibody import static_equilibrium_forces
from hpm.plant.parameters import OrificeActuator, Scenario, SteadyActuator
from hpm.plant.errors import ScenarioError
from hpm.plant.scenario import load_scenario, validate_scenario
from hpm.systems.hydraulics import HydraulicActuator, orifice_force, orifice_speed, rig_actuator_constants
from hpm.plant.loads import calibration_loads, level_holding_forces

DT = 1e-3
PAPER = Scenario(name="paper")
K1 = np.array(PAPER.rig.valve.k1_V_per_mm_s) * 1e3   # [V s/m]
K2 = np.array(PAPER.rig.valve.k2_V_per_N)            # [V/N]


def _orifice(scenario=PAPER, **actuator):
    return dc.replace(scenario, rig=dc.replace(scenario.rig, actuator=OrificeActuator(**actuator)))


def _merritt_speed(x, force, c):
    """Merritt's load flow of a critically centred symmetric four-way valve,
    ``Q_L = K_q x sgn(d) sqrt(|d|)``, ``d = 1 - sgn(x) P_L / P_s``, balanced by
    the piston and the leakage: ``v = (Q_L - C_l P_L) / A``."""
    p_load = force / c.area
    d = 1.0 - np.where(x < 0.0, -1.0, 1.0) * p_load / c.supply_pressure
    return (c.flow_gain * x * np.sign(d) * np.sqrt(np.abs(d)) - c.leakage * p_load) / c.area


def _merritt_command(v, force, c):
    """The opening [V] that drives the piston at ``v`` against ``force`` (the
    spool on the side the flow needs: sign of ``A v + C_l P_L``)."""
    p_load = force / c.area
    flow = c.area * v + c.leakage * p_load
    s = np.where(flow < 0.0, -1.0, 1.0)
    return flow / (c.flow_gain * np.sqrt(1.0 - s * p_load / c.supply_pressure))


def test_holding_forces_of_the_level_rig_are_the_plants():
    """The loads the constants are derived from: by hand (vertical legs) and
    from the plant's own statics, at two heights, with and without payload."""
    for payload in (38.5, 0.0):
        rig = dc.replace(PAPER.rig, payload=dc.replace(PAPER.rig.payload, mass_kg=payload))
        model = add_rig(DiagramBuilder(), dc.replace(PAPER, rig=rig)).model
        for z in (0.55, 0.8):
            np.testing.assert_allclose(static_equilibrium_forces(model, [z, 0.0, 0.0]),
                                       level_holding_forces(PAPER.rig, payload), rtol=1e-9)
    # The paper's "about 100 N per cylinder" with the payload.
    np.testing.assert_allclose(calibration_loads(PAPER.rig)[0], 99.955, atol=1e-3)


def test_eq30_fitted_to_the_law_at_the_calibration_loads_returns_k1_k2():
    """hpm calibrate's runs by hand: its commands ``k1 v_t + k2 F`` at each
    load, the speeds Merritt's formula gives for them (offset from the aims
    where the flow per volt is not 1 / k1), least squares: the paper's k1, k2
    to rounding. The aims' spread is the actuator's calibration speed."""
    c = rig_actuator_constants(_orifice().rig)
    loads = calibration_loads(PAPER.rig)
    aims = np.array([speeds for payload, speeds in calibration_runs(PAPER)
                     if payload == PAPER.rig.payload.mass_kg])
    np.testing.assert_allclose(np.sqrt(np.mean(aims**2, axis=0)),
                               OrificeActuator().calibration_speed_m_per_s, rtol=1e-12)
    assert np.all(np.abs(np.mean(aims, axis=0)) < 1e-15)
    command = np.concatenate([K1 * aims + K2 * load for load in loads])
    force = np.repeat(loads, len(aims), axis=0)
    speed = _merritt_speed(command, force, c)
    assert np.max(np.abs(speed - np.concatenate([aims, aims]))) > 4e-3  # not where aimed
    k1, k2 = fit_constants(command, speed, force)
    np.testing.assert_allclose(k1, K1, rtol=1e-12)
    np.testing.assert_allclose(k2, K2, rtol=1e-12)
    # The law linearised at the null instead (K_q = A / k1, all of k2 as
    # leakage) reads k1 5-6 % and k2 11 % high on the same runs.
    null = dc.replace(c, flow_gain=c.area / K1, leakage=K2 * c.area**2 / K1)
    k1, k2 = fit_constants(command, _merritt_speed(command, force, null), force)
    assert np.all(k1 / K1 > 1.045) and np.all(k2 / K2 > 1.10)


def test_a_single_calibration_load_makes_the_law_linear_there():
    """At one load the law is the paper's linear one, u = k1 v + k2 F, for
    every speed with the spool on the load's side."""
    from hpm.systems.hydraulics import actuator_constants

    rig = PAPER.rig
    load = np.full(3, 150.0)
    c = actuator_constants(rig.valve, rig.cylinder, rig.friction, rig.geometry,
                           OrificeActuator(), calibration_loads=[load])
    assert np.all(np.abs(c.area / c.flow_gain / K1 - 1.0) > 0.05)  # not the null's A / k1
    v = np.array([-0.1, 0.0, 0.2])
    np.testing.assert_allclose(_merritt_command(v, load, c), K1 * v + K2 * load, rtol=1e-12)


def test_the_block_solves_merritts_flow_balance():
    """The block's force at a spool opening and piston speed, put back into
    Merritt's formula, gives that speed; through a closed valve, both flow
    directions and past the supply pressure (the load driving the piston
    against the valve)."""
    c = rig_actuator_constants(_orifice().rig)
    actuator = HydraulicActuator(c, DT)
    stall = c.area * c.supply_pressure
    for spool in ([6.0, -3.0, 0.0], [-8.0, 0.5, 2.0], [1e-9, -1e-9, 9.0]):
        for velocity in ([0.05, -0.2, 0.01], [-0.4, 0.3, -0.02], [2.0, -2.0, 0.0]):
            context = actuator.CreateDefaultContext()
            actuator.get_input_port_valve_command().FixValue(context, spool)
            actuator.get_input_port_piston_state().FixValue(context, np.r_[[0.7] * 3, velocity])
            context.SetDiscreteState(0, spool)
            force = actuator.get_output_port_actuator_force().Eval(context)
            np.testing.assert_allclose(_merritt_speed(np.array(spool), force, c), velocity,
                                       rtol=1e-10, atol=1e-12)
            np.testing.assert_allclose(orifice_speed(spool, force, c), velocity, rtol=1e-10,
                                       atol=1e-12)
    # Some cases above drive |P_L| past P_s.
    beyond = orifice_force(np.array([6.0, -8.0, 6.0]), np.array([-2.0, 2.0, -2.0]), c)
    assert np.all(np.abs(beyond) > stall)
    # Continuous through the null and through the supply pressure.
    v = np.full(3, 0.03)
    np.testing.assert_allclose(orifice_force(np.array([1e-12, -1e-12, 0.0]), v, c),
                               -c.area**2 / c.leakage * v, rtol=1e-9)
    edge = -c.leakage * c.supply_pressure / c.area  # the speed at P_L = P_s, any x > 0
    near = orifice_force(np.full(3, 4.0), edge * (1 + np.array([-1e-9, 0.0, 1e-9])), c)
    np.testing.assert_allclose(near, stall, rtol=1e-6)


@pytest.mark.parametrize("share", [0.2, 0.45])
def test_flow_per_volt_differs_extending_and_retracting_under_load(share):
    """Against a load of 20 % or 45 % of stall, the speed gained per volt of
    opening is ``K_q sqrt(1 - F / F_s) / A`` with the spool opened to extend
    and ``K_q sqrt(1 + F / F_s) / A`` opened to retract (Merritt): the
    block's law inverted numerically, slopes by differences."""
    c = rig_actuator_constants(_orifice().rig)
    stall = c.area * c.supply_pressure
    force = share * stall

    def speed(x, i):
        # The speed at which the block's force equals the load.
        return brentq(lambda v: orifice_force(np.full(3, x), np.full(3, v), c)[i] - force,
                      -5.0, 5.0, xtol=1e-14, rtol=1e-14)

    for i in range(3):
        extending = (speed(8.0, i) - speed(7.0, i)) / 1.0
        retracting = (speed(-7.0, i) - speed(-8.0, i)) / 1.0
        np.testing.assert_allclose(extending, c.flow_gain[i] * math.sqrt(1 - share) / c.area,
                                   rtol=1e-9)
        np.testing.assert_allclose(retracting, c.flow_gain[i] * math.sqrt(1 + share) / c.area,
                                   rtol=1e-9)
        np.testing.assert_allclose(retracting / extending, math.sqrt((1 + share) / (1 - share)),
                                   rtol=1e-9)


def _vertical_run(scenario, command, z0, duration, z_dot0=0.0):
    """The stroke speeds [m/s] and lengths [m] at the end of a constant
    ``command`` from the level pose at ``z0`` [m] rising at ``z_dot0`` [m/s]."""
    from test_rig_extensions import _run

    strokes, _ = _run(scenario, command, z0, duration, z_dot0)
    return strokes[-1, 3:], strokes[-1, :3]


@pytest.mark.parametrize("command, z0", [(6.5, 0.6), (-4.0, 0.85)])
def test_steady_speed_in_the_rig_is_merritts(command, z0):
    """The three valves alike (cylinder 1's constants), one constant command:
    the platform rises or sinks level, each cylinder against its constant
    holding load, at Merritt's speed. Extending (6.5 V) and with the spool
    opened to retract (-4 V, the payload helping it down at about 0.44 m/s).

    Started at that speed it stays there to 1e-6 relative over 0.5 s;
    started 1 % off it is pulled back to within 1e-4 (the law's own
    equilibrium, not the start, decides). Not tighter from an arbitrary
    start: the plant's step response has a slow tail (about 10 % of a speed
    error decaying with a 0.24 s time constant, with either law), so from
    rest the speed is still 3e-5 off after 0.8 s."""
    valve = dc.replace(PAPER.rig.valve, k1_V_per_mm_s=[PAPER.rig.valve.k1_V_per_mm_s[0]] * 3,
                       k2_V_per_N=[PAPER.rig.valve.k2_V_per_N[0]] * 3)
    scenario = _orifice(dc.replace(PAPER, rig=dc.replace(PAPER.rig, valve=valve)))
    c = rig_actuator_constants(scenario.rig)
    load = level_holding_forces(scenario.rig, scenario.rig.payload.mass_kg)
    expected = _merritt_speed(np.full(3, command), load, c)
    speeds, lengths = _vertical_run(scenario, np.full(3, command), z0, 0.5, expected[0])
    np.testing.assert_allclose(speeds, expected, rtol=1e-6)
    # Level: the loads stayed the holding ones.
    np.testing.assert_allclose(lengths, lengths[0], rtol=0, atol=1e-9)
    pulled, _ = _vertical_run(scenario, np.full(3, command), z0, 0.5, 1.01 * expected[0])
    np.testing.assert_allclose(pulled, expected, rtol=1e-4)
    # Both directions of flow are exercised, and the law is not the linear one there.
    assert np.all(np.sign(expected) == np.sign(command))
    linear = (command - K2[0] * load) / K1[0]
    assert np.all(np.abs(expected / linear - 1.0) > 0.03)


def test_plant_damping_split_changes_only_the_step_error():
    """Half the law's null damping applied by the plant on the end-of-step
    speed and added back by the actuator, against all of it explicit: the
    same closed-loop run to 0.2 mm, and the logged cylinder forces are the
    law's to 2.5 N either way (the split is removed from the log; the
    largest differences are the start-up's accelerations, 2.1 N in the first
    0.1 s, 1.2 N after)."""
    from hpm.analysis.run.simulation import simulate

    explicit = simulate("velocity", 2, _orifice(implicit_damping_share=0.0), 1.5)
    split = simulate("velocity", 2, _orifice(), 1.5)
    lengths, forces = ("l1_m", "l2_m", "l3_m"), ("f1_N", "f2_N", "f3_N")
    np.testing.assert_allclose(split.columns(*lengths), explicit.columns(*lengths), atol=2e-4)
    np.testing.assert_allclose(split.columns(*forces), explicit.columns(*forces), atol=2.5)
    assert np.max(np.abs(split.columns(*lengths) - explicit.columns(*lengths))) > 1e-8


def test_calibration_on_the_orifice_rig_returns_the_papers_constants():
    """hpm calibrate's experiment on the orifice rig (its 32 runs, 0.6 s
    each) returns the paper's k1, k2 within 0.3 %. The derivation is exact
    for the runs by hand (above); what is left is the experiment's own
    departure from steady runs at the level holding loads (the differential
    runs tilt the platform and shift the loads by up to 2.3 N; the
    start-up's tail in the fitted window), which costs the linear law on
    the same runs up to 0.07 % in k1 and this law up to 0.08 %."""
    result = run_calibration(_orifice(), duration=0.6)
    e1, e2 = result.relative_errors()
    assert np.max(np.abs(e1)) < 3e-3 and np.max(np.abs(e2)) < 3e-3
    assert len(calibration_runs(PAPER)) == len(result.commands_V) == 32


def test_the_orifice_actuator_loads_from_yaml_and_checks_its_stall(tmp_path):
    path = tmp_path / "orifice.yaml"
    path.write_text("rig:\n  actuator: !OrificeActuator\n    calibration_payload_kg: 20.0\n")
    scenario = load_scenario(path)
    assert scenario.rig.actuator == OrificeActuator(calibration_payload_kg=20.0)
    # A 15 mm bore stalls at 177 N, below the 217 N the literal rig's cylinders hold.
    literal = load_scenario("paper_literal")
    small = _orifice(dc.replace(literal, rig=dc.replace(
        literal.rig, cylinder=dc.replace(literal.rig.cylinder, bore_m=0.015))))
    with pytest.raises(ScenarioError, match=r"rig\.actuator\.calibration_payload_kg' = 38\.5: "
                                            r"gives level holding loads up to 217\.5 N.*176\.7 N"):
        validate_scenario(small)
    # The same bore is fine for the steady law, which has no stall in it.
    validate_scenario(dc.replace(small, rig=dc.replace(small.rig, actuator=SteadyActuator())))
