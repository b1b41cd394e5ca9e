import dataclasses as dc
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from hpm.diagrams.rig import add_rig
from hpm.plant.multibody import add_rig_plant, set_platform_state, stroke_state
from hpm.plant.parameters import (
    CompressibleActuator,
    Cylinder,
    Friction,
    Geometry,
    Scenario,
    SteadyActuator,
    Valve,
)
from hpm.systems.hydraulics import (
    HydraulicActuator,
    actuator_constants,
    effective_volume,
    pressure_step,
)

DT = 1e-3


def _constants(model="steady", **valve):
    actuator = CompressibleActuator() if model == "compressible" else SteadyActuator()
    return actuator_constants(dc.replace(Valve(), **valve), Cylinder(), Friction(), Geometry(),
                              actuator)


def _evaluate(actuator, command, piston_state, state=None, steps=0):
    context = actuator.CreateDefaultContext()
    actuator.get_input_port_valve_command().FixValue(context, command)
    actuator.get_input_port_piston_state().FixValue(context, piston_state)
    if state is not None:
        context.SetDiscreteState(0, state)
    for _ in range(steps):
        update = actuator.EvalUniquePeriodicDiscreteUpdate(context)
        context.SetDiscreteState(0, update.get_vector(0).get_value())
    return actuator.get_output_port_actuator_force().Eval(context), context


def test_constants_reproduce_eq23():
    c = _constants()
    # k1 = A_p / (k_iv K_v), k2 = (C_l + K_p) / (k_iv K_v A_p)
    np.testing.assert_allclose(c.area / c.flow_gain, np.array(Valve().k1_V_per_mm_s) * 1e3, rtol=1e-14)
    np.testing.assert_allclose((c.leakage + c.pressure_coeff) / (c.flow_gain * c.area),
                               Valve().k2_V_per_N, rtol=1e-14)


def test_steady_force_is_eq23_inverted():
    c = _constants()
    actuator = HydraulicActuator(c, DT)
    spool = np.array([3.0, -2.0, 5.0])
    velocity = np.array([0.05, -0.1, 0.0])
    force, _ = _evaluate(actuator, spool, np.r_[0.6, 0.6, 0.6, velocity], state=spool)
    k1 = np.array([0.0206, 0.0191, 0.0202]) * 1e3
    k2 = np.array([0.0470, 0.0314, 0.0314])
    np.testing.assert_allclose(force, (spool - k1 * velocity) / k2, rtol=1e-14)


@pytest.mark.parametrize("explicit", [0.0, 0.5, 1.0])
@pytest.mark.parametrize("dead_zone", [0.0, 0.5])
def test_primitive_actuator_splits_the_damping(explicit, dead_zone):
    from hpm.systems.hydraulics import SteadyValveActuator

    c = _constants(dead_zone_V=dead_zone)
    actuator = SteadyValveActuator(c, DT, explicit_share=explicit)
    spool = np.array([3.0, -0.3, 5.0])  # cylinder 2 inside the 0.5 V band when set
    velocity = np.array([0.05, -0.1, 0.02])
    context = actuator.CreateDefaultContext()
    actuator.get_input_port_valve_command().FixValue(context, spool)
    port = actuator.get_input_port_piston_state()
    assert (port is None) == (explicit == 0.0)  # nothing to read the speed for
    if port is not None:
        port.FixValue(context, np.r_[0.6, 0.6, 0.6, velocity])
    actuator.set_steady_state(context, spool)
    k1 = np.array([0.0206, 0.0191, 0.0202]) * 1e3
    k2 = np.array([0.0470, 0.0314, 0.0314])
    opening = spool - np.clip(spool, -dead_zone, dead_zone)
    whole = (opening - k1 * velocity) / k2
    # The same as the LeafSystem at this state.
    leaf, _ = _evaluate(HydraulicActuator(c, DT), spool, np.r_[0.6, 0.6, 0.6, velocity],
                        state=spool)
    np.testing.assert_allclose(leaf, whole, rtol=1e-12, atol=1e-9)
    # To the plant: the law less the share the plant applies itself.
    out = actuator.get_output_port_actuator_force().Eval(context)
    np.testing.assert_allclose(out, whole + (1.0 - explicit) * (k1 / k2) * velocity,
                               rtol=1e-12, atol=1e-9)
    # For logs: the whole law at this state, whatever the share.
    np.testing.assert_allclose(actuator.cylinder_force(out, velocity), whole, rtol=1e-12,
                               atol=1e-9)


def test_plant_applies_the_damping_at_both_ends_of_the_step():
    """``stroke_damping`` d on the end-of-step speed and ``start_of_step_damping``
    e through the desired speed give the step that d alone plus an explicit
    force ``-e v_start`` gives: two formulations of the same law."""
    rig = Scenario(name="paper").rig
    d, e = np.array([900.0, 1000.0, 1100.0]), np.array([500.0, 400.0, 300.0])
    q0, qd0 = np.array([0.62, 0.03, -0.02]), np.array([0.05, -0.2, 0.3])
    ends = []
    for split in (True, False):
        builder = DiagramBuilder()
        model = add_rig_plant(builder, rig, DT, stroke_damping=d,
                              start_of_step_damping=e if split else None)
        context_probe = model.plant.CreateDefaultContext()
        set_platform_state(model, context_probe, q0, qd0)
        v_start = stroke_state(model, context_probe)[1]
        force = np.full(3, 200.0) - (0.0 if split else e * v_start)
        source = builder.AddSystem(ConstantVectorSource(force))
        builder.Connect(source.get_output_port(), model.plant.get_actuation_input_port())
        diagram = builder.Build()
        context = diagram.CreateDefaultContext()
        plant_context = model.plant.GetMyContextFromRoot(context)
        set_platform_state(model, plant_context, q0, qd0)
        start = model.plant.GetPositionsAndVelocities(plant_context)
        Simulator(diagram, context).AdvanceTo(DT)  # one plant step
        ends.append(model.plant.GetPositionsAndVelocities(plant_context))
    assert np.max(np.abs(ends[0] - start)) > 1e-4
    np.testing.assert_allclose(ends[0], ends[1], rtol=0, atol=1e-12)


def test_spool_follows_first_order_with_valve_bandwidth():
    actuator = HydraulicActuator(_constants(), DT)
    _, context = _evaluate(actuator, [4.0, 4.0, 4.0], np.r_[[0.6] * 3, [0.0] * 3],
                           state=np.zeros(3), steps=3)
    tau = 1 / (2 * math.pi * 100.0)
    np.testing.assert_allclose(actuator.spool_and_pressure(context)[0],
                               4.0 * (1 - math.exp(-3 * DT / tau)), rtol=1e-12)


def test_command_saturates_at_10_volts():
    actuator = HydraulicActuator(_constants(), DT)
    _, context = _evaluate(actuator, [15.0, -30.0, 9.0], np.r_[[0.6] * 3, [0.0] * 3],
                           state=np.zeros(3), steps=200)
    np.testing.assert_allclose(actuator.spool_and_pressure(context)[0], [10.0, -10.0, 9.0], atol=1e-9)


def test_dead_zone_removes_small_spool_openings():
    actuator = HydraulicActuator(_constants(dead_zone_V=0.5), DT)
    velocity = np.array([0.01, 0.01, 0.01])
    spool = np.array([0.3, -0.4, 2.0])
    force, _ = _evaluate(actuator, spool, np.r_[[0.6] * 3, velocity], state=spool)
    k1 = np.array([0.0206, 0.0191, 0.0202]) * 1e3
    k2 = np.array([0.0470, 0.0314, 0.0314])
    np.testing.assert_allclose(force, (np.array([0.0, 0.0, 1.5]) - k1 * velocity) / k2, rtol=1e-12)


def test_friction_adds_coulomb_and_viscous():
    c = dc.replace(_constants(), coulomb=20.0, viscous=100.0, stiction_speed=0.002)
    actuator = HydraulicActuator(c, DT)
    velocity = np.array([0.05, -0.001, 0.0])
    spool = np.zeros(3)
    force, _ = _evaluate(actuator, spool, np.r_[[0.6] * 3, velocity], state=spool)
    expected = -c.k1 * velocity / c.k2 - (20.0 * np.tanh(velocity / 0.002) + 100.0 * velocity)
    np.testing.assert_allclose(force, expected, rtol=1e-12)


def test_pressure_step_matches_ode_integration():
    c = _constants("compressible")
    p0 = np.array([1e5, -2e5, 0.0])
    spool = np.array([2.0, -1.0, 0.5])
    velocity = np.array([0.02, -0.05, 0.0])
    lengths = np.array([0.55, 0.7, 0.85])
    volume = effective_volume(lengths, c)

    def rhs(_, p):  # Merritt: (V_e / beta) dP/dt = K_x x_v - K_p P - A v - C_l P
        return c.bulk_modulus / volume * (c.flow_gain * spool - c.pressure_coeff * p
                                          - c.area * velocity - c.leakage * p)

    h = 5e-5  # short enough that the supply clamp does not act
    ref = solve_ivp(rhs, (0, h), p0, method="Radau", rtol=1e-11, atol=1e-3).y[:, -1]
    np.testing.assert_allclose(pressure_step(p0, spool, velocity, lengths, c, h), ref, rtol=1e-7)


def test_effective_volume_is_quarter_total_at_mid_stroke():
    c = _constants("compressible")
    total = 2 * c.hose_volume + c.area * c.stroke
    np.testing.assert_allclose(effective_volume(np.full(3, 0.7), c), total / 4, rtol=1e-14)


def test_supply_pressure_limits_load_pressure():
    c = _constants("compressible")
    actuator = HydraulicActuator(c, DT)
    force, _ = _evaluate(actuator, [10.0, -10.0, 10.0], np.r_[[0.7] * 3, -1.0, 1.0, -1.0],
                         state=np.r_[[10.0, -10.0, 10.0], [0.0] * 3], steps=50)
    np.testing.assert_allclose(np.abs(force), c.area * c.supply_pressure, rtol=1e-12)


@pytest.mark.parametrize("velocity", [0.0, 0.02, -0.05])
def test_compressible_settles_to_steady_force(velocity):
    steady = HydraulicActuator(_constants("steady"), DT)
    compressible = HydraulicActuator(_constants("compressible"), DT)
    command = np.array([3.0, -1.0, 2.0])
    piston = np.r_[[0.62, 0.7, 0.8], [velocity] * 3]
    f_steady, _ = _evaluate(steady, command, piston, state=command)
    f_comp, _ = _evaluate(compressible, command, piston, state=np.r_[command, [0.0] * 3], steps=20)
    np.testing.assert_allclose(f_comp, f_steady, rtol=1e-9, atol=1e-9)


def _constant_command_run(scenario, command, duration):
    builder = DiagramBuilder()
    rig = add_rig(builder, scenario)
    source = builder.AddSystem(ConstantVectorSource(command))
    builder.Connect(source.get_output_port(), rig.valve_command_input())
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant_context = rig.plant.GetMyContextFromRoot(context)
    set_platform_state(rig.model, plant_context, [0.6, 0.0, 0.0])
    rig.actuator.set_steady_state(rig.actuator.GetMyMutableContextFromRoot(context), command,
                                  np.r_[[0.6] * 3, [0.0] * 3])
    simulator = Simulator(diagram, context)
    out = []
    for t in np.arange(0.01, duration + 1e-9, 0.01):
        simulator.AdvanceTo(t)
        out.append(np.concatenate(stroke_state(rig.model, plant_context)))
    return np.array(out)


def _leaf_actuator(monkeypatch):
    """Build the steady law as the HydraulicActuator LeafSystem too, as for
    the models that are not linear in the piston speed."""
    import hpm.systems.hydraulics as hydraulics

    monkeypatch.setattr(hydraulics, "supports_primitives", lambda constants: False)


def test_compressible_matches_steady_in_slow_motion(monkeypatch):
    """Low-frequency limit in closed chain: a slow constant-command rise."""
    base = Scenario(name="paper")
    # Both as the LeafSystem, so that only the model differs, not the damping's discretisation.
    _leaf_actuator(monkeypatch)
    command = np.array([5.5, 3.8, 3.8])  # about 30-35 mm/s up under load
    runs = {}
    for model, actuator in (("steady", SteadyActuator()),
                            ("compressible", CompressibleActuator())):
        s = dc.replace(base, rig=dc.replace(base.rig, actuator=actuator))
        runs[model] = _constant_command_run(s, command, 1.0)
    # Tolerance: 0.05 mm in lengths, 0.1 mm/s in rates after 1 s.
    np.testing.assert_allclose(runs["compressible"][:, :3], runs["steady"][:, :3], atol=5e-5)
    np.testing.assert_allclose(runs["compressible"][-1, 3:], runs["steady"][-1, 3:], atol=1e-4)
    assert np.all(runs["steady"][-1, 3:] > 0.02)


@pytest.mark.parametrize("sign", [1, -1])
def test_end_stops_hold_the_stroke_limits(sign):
    # Full command drives every cylinder into its stop.
    runs = _constant_command_run(Scenario(name="paper"), np.full(3, 10.0 * sign), 1.5)
    limit = 0.9 if sign > 0 else 0.5
    final = runs[-1, :3]
    np.testing.assert_allclose(final, limit, atol=2e-4)
    assert np.max(np.abs(runs[-1, 3:])) < 1e-3


def test_primitive_actuator_matches_the_leaf_actuator_in_closed_loop(monkeypatch):
    from hpm.analysis.run.metrics import iae_mm_s
    from hpm.analysis.run.simulation import simulate

    base = Scenario(name="paper")
    explicit = dc.replace(base, rig=dc.replace(base.rig, actuator=SteadyActuator(
        implicit_damping_share=0.0)))
    a = simulate("velocity", 2, explicit, 3.0)
    c = simulate("velocity", 2, base, 3.0)
    with monkeypatch.context() as patch:
        _leaf_actuator(patch)
        b = simulate("velocity", 2, base, 3.0)
    # All damping explicit: the same equations and discretisation, equal to rounding.
    np.testing.assert_allclose(iae_mm_s(a), iae_mm_s(b), rtol=1e-9)
    lengths = ("l1_m", "l2_m", "l3_m")
    np.testing.assert_allclose(a.columns(*lengths), b.columns(*lengths), atol=1e-10)
    forces = ("f1_N", "f2_N", "f3_N")
    np.testing.assert_allclose(a.columns(*forces), b.columns(*forces), atol=1e-6)
    # Half of it implicit (the default): the same law, a different first-order
    # step error: lengths within 0.2 mm, IAE within 0.5 %, forces within 2 N
    # (the net actuation carries the implicit half).
    np.testing.assert_allclose(c.columns(*lengths), b.columns(*lengths), atol=2e-4)
    np.testing.assert_allclose(iae_mm_s(c), iae_mm_s(b), rtol=5e-3)
    np.testing.assert_allclose(c.columns(*forces)[1:], b.columns(*forces)[1:], atol=2.0)
    assert np.max(np.abs(c.columns(*lengths) - b.columns(*lengths))) > 1e-8
