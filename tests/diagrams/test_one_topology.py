"""The diagram that is drawn is the diagram that runs: one topology per
controller, its Fig. 9 blocks by name, a registry open to new controllers."""

from __future__ import annotations

import dataclasses as dc
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import hpm.analysis.run.simulation as simulate_module
from hpm.analysis.run.metrics import iae_mm_s
from hpm.analysis.run.simulation import simulate
from hpm.diagrams.registry import MODULES_VARIABLE, controller_entry, controllers
from hpm.diagrams.variants import CONTROLLERS, FIG9_BLOCKS, build_controller
from hpm.plant.parameters import Scenario
from hpm.systems.trajectories import PaperTrajectory

ROOT = Path(__file__).resolve().parents[2]
PLUGINS = str(ROOT / "tests" / "plugins")


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_the_simulated_diagram_is_the_drawn_one_and_holds_its_blocks(controller, monkeypatch):
    built, simulated = [], []
    original_build = simulate_module.build_controller

    def recording_build(*args, **kw):
        built.append(original_build(*args, **kw))
        return built[-1]

    import hpm.diagrams.variants as variants

    class RecordingSimulator(variants.Simulator):
        def __init__(self, system, context=None):
            simulated.append(system)
            super().__init__(system, context)

    monkeypatch.setattr(simulate_module, "build_controller", recording_build)
    monkeypatch.setattr(variants, "Simulator", RecordingSimulator)  # loop.make_simulator()
    log = simulate(controller, 1, Scenario(name="paper"), 0.05)
    (loop,) = built
    assert simulated == [loop.diagram]
    assert log.diagram_dot == loop.diagram.GetGraphvizString(max_depth=1)
    entry = controller_entry(controller)
    assert set(entry.blocks) <= set(FIG9_BLOCKS)
    for name in entry.blocks:
        assert loop.diagram.GetSubsystemByName(name) is loop.block(name)
        assert f"{name}" in log.diagram_dot
    for name in set(FIG9_BLOCKS) - set(entry.blocks):
        assert not loop.diagram.HasSubsystemNamed(name)


def test_a_port_getter_never_returns_none():
    loop = build_controller("velocity", PaperTrajectory(1), Scenario(name="paper"), duration=1.0)
    with pytest.raises(RuntimeError, match="without force computation"):
        loop.valve_law.get_input_port_computed_force()
    with pytest.raises(KeyError, match="has no block 'ccpm'"):
        loop.block("ccpm")


def _with_plugin(monkeypatch):
    """Register the plugin for this test only: the registry, the modules it
    loaded and the import are restored afterwards."""
    import hpm.diagrams.registry as registry

    monkeypatch.setattr(registry, "_REGISTRY", dict(registry._REGISTRY))
    monkeypatch.setattr(registry, "_loaded_modules", set(registry._loaded_modules))
    monkeypatch.delitem(sys.modules, "extra_controller", raising=False)
    monkeypatch.syspath_prepend(PLUGINS)
    monkeypatch.setenv(MODULES_VARIABLE, "extra_controller")


def test_a_fifth_controller_from_outside_runs_like_its_definition(monkeypatch):
    _with_plugin(monkeypatch)
    assert controllers()[:4] == CONTROLLERS and "velocity_kp30" in controllers()
    scenario = Scenario(name="paper")
    stiff = simulate("e", 2, scenario, 1.0)
    # Its definition: velocity control with K_p = 30 1/s, to the bit.
    same = simulate("velocity", 2, dc.replace(scenario, controller=dc.replace(
        scenario.controller, kp_per_s=30.0)), 1.0)
    np.testing.assert_array_equal(stiff.data, same.data)
    assert stiff.controller == "velocity_kp30"
    assert not np.allclose(iae_mm_s(stiff), iae_mm_s(simulate("velocity", 2, scenario, 1.0)))


def test_a_fifth_controller_through_the_command_line_and_the_reproduction(monkeypatch, tmp_path):
    from hpm.analysis.paper.reproduction import reproduce

    env = {**os.environ, MODULES_VARIABLE: "extra_controller",
           "PYTHONPATH": os.pathsep.join([PLUGINS, os.environ.get("PYTHONPATH", "")])}
    done = subprocess.run([sys.executable, "-m", "hpm.analysis.cli.main", "simulate", "--controller",
                           "velocity_kp30", "--trajectory", "1", "--duration", "0.3", "--out",
                           str(tmp_path / "run")], env=env, capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics["controller"] == "velocity_kp30"
    assert (tmp_path / "run" / "diagram.svg").read_text().count("valve_law") >= 1

    _with_plugin(monkeypatch)
    tables = reproduce(["paper"], tmp_path / "repro", duration=0.3, jobs=1, progress=False,
                       animation=False)
    for trajectory in ("1", "2"):
        assert set(tables["iae_mm_s"]["paper"][trajectory]) == set(controllers())
        assert len(tables["iae_mm_s"]["paper"][trajectory]["velocity_kp30"]) == 3
    report = (tmp_path / "repro" / "report.md").read_text()
    assert "(e) velocity, K_p = 30" in report


def test_the_path_check_reports_the_first_violation_in_time():
    """Above the upper stroke limit at 1.2 s, below the lower one at 3.6 s:
    the check names the first, whichever limit it is."""
    from hpm.analysis.run.simulation import check_trajectory
    from hpm.systems.trajectories import TrajectoryError, WaypointTrajectory

    # z through 0.95 m near 1.2 s, then down through 0.45 m near 3.6 s.
    path = WaypointTrajectory([0.0, 1.2, 2.4, 3.6, 4.8],
                              [[0.70, 0, 0], [0.95, 0, 0], [0.70, 0, 0], [0.45, 0, 0],
                               [0.70, 0, 0]], name="up_then_down")
    with pytest.raises(TrajectoryError, match=r"length 0\.9\d+ m at t = [01]\.\d+ s .*"
                                              r"limit 0\.9 m"):
        check_trajectory(path, Scenario(name="paper"), 4.8)


def test_a_misspelt_controller_is_refused_with_a_suggestion():
    from hpm.diagrams.registry import controller_name

    with pytest.raises(ValueError, match=r"controller = 'ccmp_force'.*did you mean 'ccpm_force'"):
        controller_name("ccmp_force")
