"""Per-cylinder rig imperfections (valve null offset, dead zone, friction) and
the stroke signal's filter: each against a hand computation, in the block
and in the rig; their scenario fields, checks and dotted keys."""

import dataclasses as dc
import math

import numpy as np
import pytest
from scipy.optimize import brentq
from pydrake.common.yaml import yaml_dump_typed
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, VectorLogSink

from hpm.diagrams.rig import add_rig
from hpm.plant.multibody import set_platform_state
from hpm.plant.scenario import apply_overrides, base_value, field_type, parse_assignment
from hpm.plant.parameters import (CompressibleActuator, Friction, OrificeActuator, Scenario,
                                  Sensors, SteadyActuator, per_leg)
from hpm.plant.errors import ScenarioError
from hpm.plant.scenario import load_scenario, scenario_from_document
from hpm.plant.files import load_yaml_text
from hpm.systems.hydraulics import HydraulicActuator, SteadyValveActuator, rig_actuator_constants
from hpm.plant.loads import level_holding_forces
from hpm.systems.sensors import IdealStrokeSensors, StrokeSensors

DT = 1e-3
PAPER = Scenario(name="paper")
K1 = np.array(PAPER.rig.valve.k1_V_per_mm_s) * 1e3   # [V s/m]
K2 = np.array(PAPER.rig.valve.k2_V_per_N)            # [V/N]


def _rig(scenario=PAPER, **parts):
    """``scenario`` with rig parts replaced field by field: ``valve={...}``."""
    rig = scenario.rig
    for name, fields in parts.items():
        value = fields if not isinstance(fields, dict) else dc.replace(getattr(rig, name),
                                                                       **fields)
        rig = dc.replace(rig, **{name: value})
    return dc.replace(scenario, rig=rig)


# Scenario fields, loading, dotted keys

def test_a_scalar_stands_for_three_and_a_list_gives_one_each(tmp_path):
    path = tmp_path / "rig.yaml"
    path.write_text("rig:\n  friction:\n    coulomb_N: 12\n    viscous_N_s_per_m: [10, 20, 30]\n"
                    "  valve:\n    dead_zone_V: [0.1, 0.0, 0.2]\n"
                    "    null_offset_V: [0.05, -0.1, 0.0]\n  sensors:\n    filter_hz: 25\n")
    s = load_scenario(path)
    assert s.rig.friction.coulomb_N == 12.0 and type(s.rig.friction.coulomb_N) is float
    assert s.rig.friction.viscous_N_s_per_m == [10.0, 20.0, 30.0]
    assert s.rig.sensors.filter_hz == 25.0
    c = rig_actuator_constants(s.rig)
    np.testing.assert_array_equal(c.coulomb, [12.0] * 3)
    np.testing.assert_array_equal(c.viscous, [10.0, 20.0, 30.0])
    np.testing.assert_array_equal(c.dead_zone, [0.1, 0.0, 0.2])
    np.testing.assert_array_equal(c.null_offset, [0.05, -0.1, 0.0])
    assert per_leg(7) == [7.0] * 3 and per_leg([1, 2, 3]) == [1.0, 2.0, 3.0]


def test_dotted_keys_address_one_cylinder_of_a_scalar_field():
    """``rig.friction.coulomb_N[1]=20`` on a file that gives a scalar, on one
    that leaves it out and on one that gives three; the scalar key sets all."""
    for document, expected in (({"rig": {"friction": {"coulomb_N": 5.0}}}, [5.0, 20.0, 5.0]),
                               ({}, [0.0, 20.0, 0.0]),
                               ({"rig": {"friction": {"coulomb_N": [1.0, 2.0, 3.0]}}},
                                [1.0, 20.0, 3.0])):
        changed = apply_overrides(document, [parse_assignment("rig.friction.coulomb_N[1]=20")])
        assert scenario_from_document(changed, "t", "t").rig.friction.coulomb_N == expected
        assert base_value(changed, "rig.friction.coulomb_N[2]") == expected[2]
    s = load_scenario("paper", [parse_assignment("rig.friction.coulomb_N=15"),
                                parse_assignment("rig.valve.null_offset_V[2]=-0.2"),
                                parse_assignment("rig.valve.dead_zone_V[0]=0.1")])
    assert s.rig.friction.coulomb_N == 15.0
    assert s.rig.valve.null_offset_V == [0.0, 0.0, -0.2]
    assert s.rig.valve.dead_zone_V == [0.1, 0.0, 0.0]
    # A sweep draws a number for the whole field or for one cylinder.
    assert field_type("rig.friction.coulomb_N") is float
    assert field_type("rig.friction.viscous_N_s_per_m[0]") is float
    assert field_type("rig.valve.null_offset_V[1]") is float


def test_drakes_yaml_writes_both_forms_back():
    """The run folders' scenario.yaml and digest: a per-cylinder list as a
    list, a scalar as a number, read back to the same scenario."""
    for friction in (Friction(coulomb_N=[1.0, 2.5, 0.0], viscous_N_s_per_m=40.0), Friction()):
        s = _rig(friction=friction, valve={"null_offset_V": [0.1, 0.0, -0.1]},
                 sensors={"filter_hz": 30.0})
        again = scenario_from_document(load_yaml_text(yaml_dump_typed(s)), "dump")
        assert again == s


@pytest.mark.parametrize("text, field, value, allowed", [
    ("rig:\n  valve:\n    null_offset_V: [0.0, 1.5, 0.0]\n", "rig.valve.null_offset_V",
     "[0.0, 1.5, 0.0]", "must be a finite number in [-1, 1] V, or 3 such numbers (one per leg)"),
    ("rig:\n  valve:\n    null_offset_V: [0.1, 0.1]\n", "rig.valve.null_offset_V", "[0.1, 0.1]",
     "or 3 such numbers (one per leg)"),
    ("rig:\n  friction:\n    coulomb_N: [5, -1, 5]\n", "rig.friction.coulomb_N", "[5.0, -1.0, 5.0]",
     "must be a finite number in [0, 100000] N, or 3 such numbers (one per leg)"),
    ("rig:\n  friction:\n    viscous_N_s_per_m: [5, 5]\n", "rig.friction.viscous_N_s_per_m",
     "[5.0, 5.0]", "or 3 such numbers"),
    ("rig:\n  friction:\n    coulomb_N: [5, fast, 5]\n", "rig.friction.coulomb_N",
     "[5, 'fast', 5]", "must be a number or a list of numbers"),
    ("rig:\n  valve:\n    dead_zone_V: [0.1, 10.0, 0.1]\n", "rig.valve.dead_zone_V",
     "[0.1, 10.0, 0.1]", "rig.valve.command_limit_V = 10"),
    ("rig:\n  sensors:\n    filter_hz: -5\n", "rig.sensors.filter_hz", "-5.0",
     "must be a finite number in [0, 100000] Hz"),
])
def test_each_new_field_is_checked_by_name_value_and_range(tmp_path, text, field, value,
                                                           allowed):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    assert err.value.field == field
    assert f"= {value}:" in str(err.value) and allowed in str(err.value)


# Null offset

@pytest.mark.parametrize("actuator", ["steady", "steady_primitives", "compressible", "orifice"])
def test_a_null_offset_opens_the_valve_as_that_command_would(actuator):
    """At zero command the valve passes what a command of ``null_offset_V``
    passes without an offset; a command of minus the offset closes it. The
    dead zone sits around the hydraulic null. Every actuator model."""
    offsets, dead = [0.3, -0.2, 0.05], [0.0, 0.1, 0.02]
    model = {"steady": SteadyActuator(), "steady_primitives": SteadyActuator(),
             "compressible": CompressibleActuator(), "orifice": OrificeActuator()}[actuator]
    plain = _rig(actuator=model, valve={"dead_zone_V": dead})
    shifted = _rig(plain, valve={"null_offset_V": offsets})
    velocity = np.array([0.01, -0.02, 0.0])
    piston = np.r_[[0.7] * 3, velocity]

    def force(scenario, command):
        c = rig_actuator_constants(scenario.rig)
        block = (SteadyValveActuator(c, DT) if actuator == "steady_primitives"
                 else HydraulicActuator(c, DT))
        context = block.CreateDefaultContext()
        block.get_input_port_valve_command().FixValue(context, command)
        block.get_input_port_piston_state().FixValue(context, piston)
        block.set_steady_state(context, command, piston)
        return block.get_output_port_actuator_force().Eval(context)

    np.testing.assert_allclose(force(shifted, np.zeros(3)), force(plain, np.array(offsets)),
                               rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(force(shifted, -np.array(offsets)), force(plain, np.zeros(3)),
                               rtol=1e-12, atol=1e-9)
    assert np.max(np.abs(force(shifted, np.zeros(3)) - force(plain, np.zeros(3)))) > 1.0


def _unloaded(scenario=PAPER):
    """No payload, and a counterbalance carrying platform and pistons: the
    level holding loads are 0 (to rounding)."""
    rig = scenario.rig
    counterbalance = (rig.platform.mass_kg + 3 * rig.leg.piston_mass_kg) * 9.81
    s = _rig(scenario, payload={"mass_kg": 0.0}, support={"counterbalance_force_N":
                                                          counterbalance})
    assert np.max(np.abs(level_holding_forces(s.rig, 0.0))) < 1e-12
    return s


def _run(scenario, command, z0, duration, z_dot0=0.0):
    """Constant ``command`` from the level pose at ``z0`` [m] rising at
    ``z_dot0`` [m/s]; every 10 ms: true lengths and rates (6), measured lengths (3)."""
    builder = DiagramBuilder()
    rig = add_rig(builder, scenario)
    source = builder.AddSystem(ConstantVectorSource(np.asarray(command, float)))
    builder.Connect(source.get_output_port(), rig.valve_command_input())
    period = scenario.rig.sensors.sample_period_s
    state = rig.plant.get_state_output_port()
    states = builder.AddSystem(VectorLogSink(state.size(), period))
    readings = builder.AddSystem(VectorLogSink(3, period))
    builder.Connect(state, states.get_input_port())
    builder.Connect(rig.sensors.get_output_port_measured_lengths(), readings.get_input_port())
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    set_platform_state(rig.model, rig.plant.GetMyContextFromRoot(context), [z0, 0.0, 0.0],
                       [z_dot0, 0.0, 0.0])
    rig.actuator.set_steady_state(rig.actuator.GetMyMutableContextFromRoot(context), command,
                                  np.r_[[z0] * 3, [z_dot0] * 3])
    rig.sensors.set_initial_reading(rig.sensors.GetMyMutableContextFromRoot(context), [z0] * 3)
    Simulator(diagram, context).AdvanceTo(duration)
    strokes = states.FindLog(context).data().T @ rig.model.stroke_selector().T
    return strokes, readings.FindLog(context).data().T


def test_an_unloaded_cylinder_drifts_at_offset_over_k1():
    """Zero command, no load: each cylinder creeps at ``null_offset_V / k1``
    (offsets chosen for one speed, 10 mm/s, so the platform stays level and
    unloaded). From rest: after 1 s within 1e-4 relative (the plant's slow
    tail, see the orifice tests), and the stroke gained over the last 0.5 s
    is that speed's within 1e-4."""
    speed = 0.01
    scenario = _rig(_unloaded(), valve={"null_offset_V": (speed * K1).tolist()})
    strokes, _ = _run(scenario, np.zeros(3), 0.6, 1.0)
    np.testing.assert_allclose(strokes[-1, 3:], speed, rtol=1e-4)
    np.testing.assert_allclose((strokes[-1, :3] - strokes[50, :3]) / 0.5, speed, rtol=1e-4)
    # Without the offset it stays (below 1e-4 mm/s: the closed chains settle
    # into SAP's constraint compliance at the start).
    still, _ = _run(_unloaded(), np.zeros(3), 0.6, 0.3)
    assert np.max(np.abs(still[:, 3:])) < 1e-7


# Per-cylinder friction and dead zone

def test_per_leg_friction_gives_each_cylinder_its_own_steady_speed():
    """One command and one load, the steady law with friction per cylinder:
    each cylinder settles where ``(x - k1 v) / k2 - F_c tanh(v / v_s) - b v``
    equals the load; by hand (v_s small against v, the tanh is 1):
    ``v = (x - k2 (F + F_c)) / (k1 + k2 b)``."""
    coulomb, viscous = [0.0, 10.0, 30.0], [0.0, 150.0, 50.0]
    scenario = _rig(friction={"coulomb_N": coulomb, "viscous_N_s_per_m": viscous})
    c = rig_actuator_constants(scenario.rig)
    block = HydraulicActuator(c, DT)
    command, load = np.full(3, 5.0), 80.0

    def force(v):
        context = block.CreateDefaultContext()
        block.get_input_port_valve_command().FixValue(context, command)
        block.get_input_port_piston_state().FixValue(context, np.r_[[0.7] * 3, v])
        block.set_steady_state(context, command, np.r_[[0.7] * 3, v])
        return block.get_output_port_actuator_force().Eval(context)

    speeds = [brentq(lambda v: force(np.full(3, v))[i] - load, 0.001, 1.0, xtol=1e-15)
              for i in range(3)]
    by_hand = (command - K2 * (load + np.array(coulomb))) / (K1 + K2 * np.array(viscous))
    np.testing.assert_allclose(speeds, by_hand, rtol=1e-9)
    assert np.min(np.abs(np.diff(by_hand))) > 0.005  # the cylinders really differ


@pytest.mark.parametrize("coulomb", [0.0, [5.0, 15.0, 30.0]])
def test_commands_by_hand_move_the_rig_level_with_per_leg_imperfections(coulomb):
    """Dead zone, null offset and viscous friction per cylinder (and Coulomb
    friction per cylinder, which takes the LeafSystem actuator; without it
    the primitive one): commands worked out by hand for one speed, 30 mm/s,
    against each cylinder's holding load keep the rig rising level at that
    speed, to 1e-6 relative. With any of them taken as a scalar the same
    commands would tilt it."""
    speed = 0.03
    dead, offset, viscous = np.array([0.05, 0.2, 0.1]), np.array([0.1, -0.15, 0.0]), \
        np.array([20.0, 120.0, 60.0])
    coulomb_n = np.array(per_leg(coulomb))
    scenario = _rig(valve={"dead_zone_V": dead.tolist(), "null_offset_V": offset.tolist()},
                    friction={"coulomb_N": coulomb, "viscous_N_s_per_m": viscous.tolist()})
    load = level_holding_forces(scenario.rig, scenario.rig.payload.mass_kg)
    tanh = math.tanh(speed / scenario.rig.friction.stiction_speed_m_per_s)
    opening = K1 * speed + K2 * (load + coulomb_n * tanh + viscous * speed)
    command = opening + dead - offset          # all openings here are positive
    strokes, _ = _run(scenario, command, 0.6, 0.5, speed)
    np.testing.assert_allclose(strokes[-1, 3:], speed, rtol=1e-6)
    lengths = strokes[-1, :3]
    np.testing.assert_allclose(lengths, lengths[0], atol=1e-8)   # level


def test_a_scalar_and_three_equal_values_run_the_same_to_the_bit():
    from hpm.analysis.run.simulation import simulate

    runs = [simulate("velocity", 1, _rig(friction={"coulomb_N": c, "viscous_N_s_per_m": b},
                                         valve={"dead_zone_V": d}), 0.5)
            for c, b, d in ((15.0, 60.0, 0.1), ([15.0] * 3, [60.0] * 3, [0.1] * 3))]
    np.testing.assert_array_equal(runs[0].data, runs[1].data)


def test_calibration_notes_name_per_leg_values():
    from hpm.analysis.run.calibration import CalibrationResult, deviation_notes

    k1, k2 = np.array(PAPER.rig.valve.k1_V_per_mm_s), np.array(PAPER.rig.valve.k2_V_per_N)
    off = CalibrationResult(k1 * 1.5, k2, k1, k2, *(np.zeros((1, 3)),) * 3)
    rough = _rig(friction={"coulomb_N": [10.0, 20.0, 30.0]},
                 valve={"null_offset_V": [0.1, 0.0, 0.0]})
    (note,) = deviation_notes(off, rough)
    assert "10/20/30 N Coulomb" in note and "0.1/0/0 V null offset" in note


# The stroke signal's filter

TAU = 0.05                                   # [s]
CUTOFF = 1.0 / (2.0 * math.pi * TAU)         # [Hz]


@pytest.mark.parametrize("quantization", [0.0, 1e-4])
def test_the_filtered_reading_steps_to_one_minus_one_over_e_in_one_time_constant(quantization):
    """A 100 mm step of the true length: the reading sampled at ``t_k``
    holds ``1 - exp(-t_k / tau)`` of it (the primitive sensors to rounding,
    the LeafSystem with 0.1 mm quantisation within half a step), and at one
    time constant, 50 ms = 5 samples, ``1 - 1/e``."""
    sensors = Sensors(filter_hz=CUTOFF, quantization_m=quantization)
    block = (StrokeSensors(sensors, time_step=DT) if quantization
             else IdealStrokeSensors(sensors, time_step=DT))
    assert isinstance(block, StrokeSensors) == bool(quantization)
    context = block.CreateDefaultContext()
    block.get_input_port_piston_state().FixValue(context, np.r_[[0.7] * 3, [0.0] * 3])
    block.set_initial_reading(context, [0.6] * 3)
    simulator = Simulator(block, context)
    tolerance = 1e-12 if quantization == 0.0 else quantization / 2 + 1e-12
    for k in range(1, 13):
        # Just after t_k the held reading is the sample taken at t_k.
        simulator.AdvanceTo(k * 0.01 + DT / 2)
        reading = block.get_output_port_measured_lengths().Eval(context)
        np.testing.assert_allclose(reading, 0.6 + 0.1 * (1 - math.exp(-k * 0.01 / TAU)),
                                   rtol=0, atol=tolerance)
        if k == 5:
            np.testing.assert_allclose(reading, 0.6 + 0.1 * (1 - 1 / math.e), rtol=0,
                                       atol=tolerance)


@pytest.mark.parametrize("quantization", [0.0, 1e-9])
def test_in_the_rig_the_filter_delays_a_steady_rise_by_its_time_constant(quantization):
    """The rig rising level at constant speed (the steady law by hand): the
    reading logged at each sample is the true length one sample earlier
    (the rig computer's hold) less ``v tau`` with the filter, ``tau = 8 ms``,
    and exactly that length without. Primitive sensors, and the LeafSystem
    ones (quantising to 1e-9 m)."""
    speed, tau = 0.04, 1.0 / (2.0 * math.pi * 20.0)
    load = level_holding_forces(PAPER.rig, PAPER.rig.payload.mass_kg)
    command = K1 * speed + K2 * load
    for cutoff, lag in ((0.0, 0.0), (20.0, speed * tau)):
        scenario = _rig(sensors={"filter_hz": cutoff, "quantization_m": quantization})
        strokes, readings = _run(scenario, command, 0.6, 0.5, speed)
        # From 0.2 s the filter's start (exp(-t / tau)) has decayed below 1e-10.
        late = slice(20, None)
        np.testing.assert_allclose(readings[late][1:], strokes[late][:-1, :3] - lag, rtol=0,
                                   atol=2e-9 + quantization)
        np.testing.assert_allclose(strokes[-1, 3:], speed, rtol=1e-6)


def test_a_filter_needs_the_plant_step():
    with pytest.raises(ValueError, match="time_step"):
        IdealStrokeSensors(Sensors(filter_hz=10.0))
    with pytest.raises(ValueError, match=r"\(6, n\) selector"):
        IdealStrokeSensors(Sensors(filter_hz=10.0), selector=np.eye(3, 20), time_step=DT)
