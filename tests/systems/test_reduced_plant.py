"""The compiled rig block (systems/reduced_plant.py) against the blocks it
stands for: the actuator laws of systems/hydraulics.py, the MultibodyPlant's
state, and the MultibodyPlant rig driven alike (end stops, friction, the
three actuator models, the calibration)."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, VectorLogSink

from hpm.diagrams.rig import add_rig
from hpm.plant.errors import KinematicsError
from hpm.plant.files import Tagged
from hpm.plant.multibody import add_rig_plant, set_platform_state
from hpm.plant.scenario import load_scenario, with_changes
from hpm.systems import hydraulics as h
from hpm.systems import reduced_plant as rp


def _reduced(scenario):
    return with_changes(scenario, {"simulation.plant": Tagged("ReducedPlant", {})})


def _orifice(scenario):
    return with_changes(scenario, {"rig.actuator": Tagged("OrificeActuator", {})})


def _constants(scenario):
    return h.rig_actuator_constants(scenario.rig)


@pytest.mark.parametrize("model", ["steady", "compressible", "orifice"])
def test_the_kernels_actuator_laws_are_the_hydraulics_modules(model):
    """Opening, force with friction and the pressure's step, leg by leg, at
    random spools, speeds, pressures and lengths: within 1e-12 of
    systems/hydraulics.py's functions (the same arithmetic, one leg at a
    time; tanh and exp may round apart)."""
    scenario = load_scenario("realistic")
    scenario = {"steady": lambda s: with_changes(s, {"rig.actuator": Tagged("SteadyActuator", {})}),
                "compressible": lambda s: s, "orifice": _orifice}[model](scenario)
    scenario = with_changes(scenario, {"rig.valve.null_offset_V": [0.05, -0.1, 0.0]})
    c = _constants(scenario)
    act = rp._actuator_data(c, np.zeros(3), np.zeros(3), 1e-3)
    rng = np.random.default_rng(4)
    for _ in range(200):
        spool = rng.uniform(-10, 10, 3)
        velocity = rng.normal(0, 0.05, 3)
        pressure = rng.uniform(-1, 1, 3) * c.supply_pressure
        lengths = rng.uniform(0.45, 0.95, 3)  # beyond the stroke too: the volumes clip
        opening = h.valve_opening(spool, c)
        if model == "compressible":
            law = c.area * pressure
        elif model == "orifice":
            law = h.orifice_force(opening, velocity, c)
        else:
            law = h.steady_force(opening, velocity, c.k1, c.k2)
        law = law + h.friction_force(velocity, c)
        stepped = h.pressure_step(pressure, opening, velocity, lengths, c, 1e-3)
        for i in range(3):
            assert rp._opening(act, spool[i], i) == opening[i]
            assert rp._law(act, opening[i], velocity[i], pressure[i], i) == \
                pytest.approx(law[i], rel=1e-12, abs=1e-9)
            if model == "compressible":
                assert rp._pressure_step(act, pressure[i], opening[i], velocity[i], lengths[i],
                                         1e-3, i) == pytest.approx(stepped[i], rel=1e-12,
                                                                   abs=1e-6)


@pytest.mark.parametrize("name", ["paper", "hexapod"])
def test_the_state_is_the_multibody_plants(name):
    """At moving states the block's ``state`` output equals the
    MultibodyPlant's own state for the same platform motion (its joints set
    by plant/multibody.py): every position and velocity, within 1e-12."""
    scenario = _reduced(load_scenario(name))
    block = rp.ReducedRigPlant(scenario, _constants(scenario), 1e-3)
    context = block.CreateDefaultContext()
    model = add_rig_plant(DiagramBuilder(), scenario.rig, 1e-3)
    plant_context = model.plant.CreateDefaultContext()
    home = np.array(scenario.rig.support.home_pose, float)
    rng = np.random.default_rng(5)
    for _ in range(20):
        q = home + rng.uniform(-1, 1, home.size) * 0.05
        q_dot = rng.normal(0, 0.3, home.size)
        block.set_platform_state(context, q, q_dot)
        set_platform_state(model, plant_context, q, q_dot)
        np.testing.assert_allclose(block.get_state_output_port().Eval(context),
                                   model.plant.GetPositionsAndVelocities(plant_context),
                                   rtol=0, atol=1e-12)


def _open_loop(scenario, command, pose, duration=1.0):
    """The rig under a constant valve command from rest at ``pose``: the log's
    times and the strokes and rates every 10 ms."""
    builder = DiagramBuilder()
    rig = add_rig(builder, scenario, initial_pose=pose)
    source = builder.AddSystem(ConstantVectorSource(command))
    builder.Connect(source.get_output_port(), rig.valve_command_input())
    state = rig.plant.get_state_output_port()
    log = builder.AddSystem(VectorLogSink(state.size(), 0.01))
    builder.Connect(state, log.get_input_port())
    diagram = builder.Build()
    rig.actuator.configure_initial_command(command)
    context = diagram.CreateDefaultContext()
    Simulator(diagram, context).AdvanceTo(duration)
    sink = log.FindLog(context)
    return sink.sample_times(), sink.data().T @ rig.model.stroke_selector().T


@pytest.mark.parametrize("name", ["paper", "realistic"])
def test_the_end_stops_are_the_multibody_plants(name):
    """All three cylinders driven into their upper stop and held there: the
    strokes within 1e-7 m of the MultibodyPlant's at every sample, and the
    stops give way alike (SAP's near-rigid limit: 7-14 nm under the load)."""
    scenario = load_scenario(name)
    command = np.array([9.0, 9.0, 6.0])
    t, mbp = _open_loop(scenario, command, [0.85, 0.0, 0.0])
    t_reduced, reduced = _open_loop(_reduced(scenario), command, [0.85, 0.0, 0.0])
    np.testing.assert_array_equal(t, t_reduced)
    np.testing.assert_allclose(reduced[:, :3], mbp[:, :3], rtol=0, atol=1e-7)
    beyond, beyond_reduced = mbp[-1, :3] - 0.9, reduced[-1, :3] - 0.9
    assert np.all(beyond > 1e-9) and np.all(beyond < 1e-7)
    np.testing.assert_allclose(beyond_reduced, beyond, rtol=1e-3)


@pytest.mark.parametrize("variant", ["paper", "realistic", "orifice"])
def test_an_open_loop_run_follows_the_multibody_plants(variant):
    """A constant command for 1 s from rest, the cylinders moving at up to
    0.2 m/s without feedback: every model (steady, compressible with dead
    zone and Coulomb friction, orifice) within 1e-5 m of the MultibodyPlant
    at every sample."""
    scenario = _orifice(load_scenario("paper")) if variant == "orifice" else \
        load_scenario(variant)
    command = np.array([3.0, 2.0, -1.0])
    _, mbp = _open_loop(scenario, command, [0.7, 0.0, 0.0])
    _, reduced = _open_loop(_reduced(scenario), command, [0.7, 0.0, 0.0])
    assert np.ptp(mbp[:, :3], axis=0).min() > 0.02  # it moved
    np.testing.assert_allclose(reduced[:, :3], mbp[:, :3], rtol=0, atol=1e-5)


def test_near_a_singular_pose_the_run_stops_with_the_guards_error(monkeypatch):
    """Where the pose passes the rig's singularity limit the block raises
    the kinematics error naming it, and simulate() stops there with the
    partial log, as the guard stops a run. (The path check would refuse the
    path first; it is passed by here, to reach the plant's own.)"""
    import hpm.analysis.run.simulation as simulation
    from hpm.analysis.errors import SimulationError
    from hpm.plant.kinematics import singularity
    from hpm.systems.trajectories import PaperTrajectory

    scenario = _reduced(load_scenario("paper"))
    q = PaperTrajectory(2).evaluate(np.linspace(0.0, 2.0, 201))[0]
    _, dets, _ = singularity(q, scenario.rig)
    # A limit the path's start clears and its first 2 s do not.
    limit = round(0.5 * (dets[0] + dets.min()), 4)
    scenario = with_changes(scenario, {"rig.geometry.min_abs_det_jacobian": limit})
    monkeypatch.setattr(simulation, "check_trajectory", lambda *args: None)
    with pytest.raises(SimulationError, match=r"too near a singularity .*\|det J\| = 0\.\d+ is "
                                              r"below rig.geometry.min_abs_det_jacobian = "
                                              + str(limit)) as err:
        simulation.simulate("velocity", 2, scenario, 2.0)
    stopped = err.value.time
    assert 0.0 < stopped < 2.0 and err.value.partial_log.t[-1] <= stopped
    crossing = np.argmax(dets < limit) * 0.01
    assert abs(stopped - crossing) < 0.1, (stopped, crossing)
    with pytest.raises(KinematicsError, match="too near a singularity"):
        rp.ReducedRigPlant(scenario, _constants(scenario), 1e-3,
                           initial_pose=q[np.argmin(dets)])


def test_the_calibration_finds_the_multibody_plants_constants():
    """Eq. 30's experiment on either plant: the same constants within 1e-5."""
    from hpm.analysis.run.calibration import run_calibration

    scenario = load_scenario("paper")
    mbp, reduced = run_calibration(scenario), run_calibration(_reduced(scenario))
    np.testing.assert_allclose(reduced.k1_V_per_mm_s, mbp.k1_V_per_mm_s, rtol=1e-5)
    np.testing.assert_allclose(reduced.k2_V_per_N, mbp.k2_V_per_N, rtol=1e-5)
