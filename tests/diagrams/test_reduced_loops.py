"""The closed loops on the reduced plant (``simulation.plant: !ReducedPlant``)
against the same loops on the MultibodyPlant: the 16 runs of the stored-runs
fixture, the Fig. 9 drawing and the animation."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hpm.analysis.run.log import LOG_COLUMNS, RunLog
from hpm.analysis.run.metrics import iae_mm_s
from hpm.analysis.run.simulation import simulate
from hpm.plant.files import Tagged
from hpm.plant.scenario import load_scenario, with_changes

STORED = np.load(Path(__file__).resolve().parents[1] / "fixtures" / "run_logs_16.npz")
CONTROLLERS = ("velocity", "velocity_force", "ccpm", "ccpm_force")
CASES = [(s, c, t) for s in ("paper", "realistic") for c in CONTROLLERS for t in ("1", "2")]
LENGTHS = [LOG_COLUMNS.index(f"l{i}_m") for i in (1, 2, 3)]


def _reduced(scenario):
    return with_changes(scenario, {"simulation.plant": Tagged("ReducedPlant", {})})


def _multibody_log(name, controller, trajectory, scenario):
    """The MultibodyPlant's log: the fixture's for the paper rig (the
    stored-runs test holds it to the bit), a run for the others."""
    if name == "paper":
        return STORED[f"paper__{controller}__{trajectory}"]
    return simulate(controller, trajectory, scenario, 10.0).data


@pytest.mark.parametrize("name,controller,trajectory", CASES)
def test_the_16_runs_match_the_multibody_plants(name, controller, trajectory):
    """Every cylinder's IAE within 1e-3 of the MultibodyPlant's and every
    stroke within 1e-5 m at every sample, 10 s each; ``realistic`` with its
    stroke quantisation off (a reading one rounding step apart is 0.1 mm).
    Measured: IAE within 5.9e-5 (paper) and 7.8e-6 (realistic), strokes
    within 4.0e-7 m (both on the fast trajectory 2; 1.5e-6 and 7.6e-9 m on
    trajectory 1). The paper rig's difference halves with the step: two
    first-order steps whose errors differ, 40 times less than either plant's
    own change with the step."""
    scenario = load_scenario(name)
    if name == "realistic":
        scenario = with_changes(scenario, {"rig.sensors.quantization_m": 0.0})
    expected = _multibody_log(name, controller, trajectory, scenario)
    log = simulate(controller, trajectory, _reduced(scenario), 10.0)
    assert log.data.shape == expected.shape
    reference = iae_mm_s(RunLog(controller, trajectory, name, 10.0, expected))
    np.testing.assert_allclose(iae_mm_s(log), reference, rtol=1e-3, atol=0)
    np.testing.assert_allclose(log.data[:, LENGTHS], expected[:, LENGTHS], rtol=0, atol=1e-5)


def test_the_reduced_loop_holds_the_figures_blocks_and_draws_them():
    """One block is the actuator and the plant: the drawing shows the valve
    command into the plant and its state to the sensors."""
    from hpm.analysis.output.drawing import figure_edges
    from hpm.diagrams.registry import controller_entry
    from hpm.diagrams.variants import build_controller
    from hpm.systems.reduced_plant import ReducedRigPlant
    from hpm.systems.trajectories import PaperTrajectory

    loop = build_controller("ccpm_force", PaperTrajectory(1), _reduced(load_scenario("paper")),
                            duration=0.5)
    plant = loop.block("plant")
    assert isinstance(plant, ReducedRigPlant) and loop.block("hydraulic_actuator") is plant
    for name in controller_entry("ccpm_force").blocks:
        if name != "hydraulic_actuator":
            assert loop.diagram.GetSubsystemByName(name) is loop.block(name)
    edges = figure_edges(loop.diagram)
    assert ("valve_law", "valve_command", "plant", "valve_command") in edges
    assert ("plant", "state", "stroke_sensors", "state") in edges


def test_the_animation_poses_the_bodies_as_the_multibody_plant_does():
    """The Meshcat recording's last pose of every body, on either plant:
    within 1e-5 (rotations) and 1e-5 m."""
    import msgpack
    from pydrake.geometry import Meshcat, MeshcatParams

    bodies = ["platform"] + [f"{part}_{i}" for part in ("cylinder", "piston") for i in (1, 2, 3)]
    poses = []
    for scenario in (load_scenario("paper"), _reduced(load_scenario("paper"))):
        meshcat = Meshcat(MeshcatParams(host="localhost"))
        simulate("velocity_force", 2, scenario, 0.5, meshcat=meshcat)
        poses.append(np.array([msgpack.unpackb(meshcat._GetPackedTransform(
            f"/drake/visualizer/{body}"))["matrix"] for body in bodies]))
    np.testing.assert_allclose(poses[1], poses[0], rtol=0, atol=1e-5)
    assert np.ptp(poses[0][:, 14]) > 0.1  # the platform above the cylinders' base joints


HEXAPOD_CASES = [(m, c) for m in ("heave", "roll_yaw", "sway")
                 for c in ("velocity", "velocity_force")]


@pytest.mark.parametrize("name,controller", HEXAPOD_CASES)
def test_the_hexapods_runs_match_the_multibody_plants(name, controller):
    """The hexapod on its three reference motions, 10 s, under velocity
    control and computed force: every leg's IAE within 1e-3 of the
    MultibodyPlant's, every stroke within 1e-5 m. Measured: 4.3e-6 and
    4.2e-8 m (sway)."""
    from hpm.systems.motions import resolve_path

    scenario = load_scenario("hexapod")
    path = resolve_path(name, scenario)
    expected = simulate(controller, path, scenario, 10.0)
    log = simulate(controller, path, _reduced(scenario), 10.0)
    np.testing.assert_allclose(iae_mm_s(log), iae_mm_s(expected), rtol=1e-3, atol=0)
    np.testing.assert_allclose(log.per_leg("l{i}_m"), expected.per_leg("l{i}_m"), rtol=0,
                               atol=1e-5)
