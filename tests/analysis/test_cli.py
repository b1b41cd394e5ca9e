import json

import numpy as np
import pytest

from hpm.analysis.cli.main import main
from hpm.analysis.run.folder import read_log_csv
from hpm.analysis.run.log import LOG_COLUMNS
from hpm.diagrams.variants import CONTROLLERS


# The module's tests share the eight 10 s runs: one worker makes them once.
pytestmark = pytest.mark.xdist_group(name="cli_runs")


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """All four variants on both trajectories, 10 s, from the command line."""
    root = tmp_path_factory.mktemp("runs")
    out = {}
    for controller in CONTROLLERS:
        for trajectory in ("1", "2"):
            folder = root / f"{controller}_{trajectory}"
            assert main(["simulate", "--controller", controller, "--trajectory", trajectory,
                         "--duration", "10", "--out", str(folder)]) == 0
            out[controller, trajectory] = folder
    return out


def test_outputs_exist_and_log_has_the_columns(runs):
    for folder in runs.values():
        header, data = read_log_csv(folder / "log.csv")
        assert header == list(LOG_COLUMNS)
        assert data.shape == (1001, len(LOG_COLUMNS))
        np.testing.assert_allclose(data[:, 0], np.arange(1001) * 0.01, atol=1e-9)
        assert (folder / "tracking.png").stat().st_size > 10_000


def test_metrics_agree_with_log(runs):
    for (controller, trajectory), folder in runs.items():
        metrics = json.loads((folder / "metrics.json").read_text())
        _, data = read_log_csv(folder / "log.csv")
        col = {name: data[:, i] for i, name in enumerate(LOG_COLUMNS)}
        err = np.stack([col[f"l{i}_ref_m"] - col[f"l{i}_m"] for i in (1, 2, 3)], axis=-1)
        iae = np.abs(err[1:]).sum(axis=0) * 0.01 * 1e3
        assert metrics["controller"] == controller and metrics["trajectory"] == trajectory
        assert metrics["scenario"] == "paper" and metrics["duration_s"] == 10.0
        # The CSV holds 10 significant digits.
        np.testing.assert_allclose(metrics["iae_mm_s"], iae, rtol=1e-6)
        np.testing.assert_allclose(metrics["max_abs_error_mm"], np.abs(err).max(axis=0) * 1e3, rtol=1e-6)
        er = np.stack([col[f"er{i}_m"] for i in (1, 2, 3)], axis=-1)
        np.testing.assert_allclose(metrics["contour_iae_mm_s"],
                                   np.linalg.norm(er[1:], axis=1).sum() * 0.01 * 1e3, rtol=1e-6)
        if "force" not in controller:
            assert np.all(data[:, LOG_COLUMNS.index("f1_ref_N")] == 0.0)


@pytest.mark.parametrize("trajectory", ["1", "2"])
def test_computed_force_lowers_iae(runs, trajectory):
    def iae(controller):
        return np.array(json.loads((runs[controller, trajectory] / "metrics.json").read_text())["iae_mm_s"])

    assert np.all(iae("velocity_force") < iae("velocity"))
    assert iae("velocity_force").sum() < iae("velocity").sum()


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_diagram_names_every_block(tmp_path, controller):
    blocks = ["trajectory_source", "inverse_kinematics", "valve_law", "hydraulic_actuator",
              "plant", "stroke_sensors"]
    if "force" in controller:
        blocks.append("inverse_dynamics")
    if controller.startswith("ccpm"):
        blocks += ["contour_error", "ccpm"]
    figure, drake = tmp_path / f"{controller}.svg", tmp_path / f"{controller}_drake.svg"
    assert main(["diagram", "--controller", controller, "--out", str(figure)]) == 0
    assert main(["diagram", "--controller", controller, "--style", "drake",
                 "--out", str(drake)]) == 0
    for name in blocks:
        assert f">{name}</text>" in figure.read_text(), name
    # Drake's own graph also shows the rig's plumbing, which the figure folds away.
    svg = drake.read_text()
    for name in blocks + ["applied_forces", "scene_graph"]:
        assert f"name={name}" in svg, name
    assert "applied_forces" not in figure.read_text()
    if "force" not in controller:
        assert "inverse_dynamics" not in svg
    if not controller.startswith("ccpm"):
        assert "contour_error" not in svg


def test_aliases_and_png(tmp_path):
    out = tmp_path / "b.png"
    assert main(["diagram", "--controller", "b", "--out", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_waypoint_trajectory_from_the_command_line(tmp_path):
    path = tmp_path / "lift.yaml"
    path.write_text("waypoints:\n"
                    "  - {t_s: 0.0, z_m: 0.60, alpha_rad: 0.0, beta_rad: 0.0}\n"
                    "  - {t_s: 1.0, z_m: 0.66, alpha_rad: 0.06, beta_rad: -0.04}\n"
                    "  - {t_s: 2.0, z_m: 0.62, alpha_rad: 0.0, beta_rad: 0.0}\n")
    out = tmp_path / "run"
    assert main(["simulate", "--controller", "d", "--trajectory", str(path), "--duration", "2",
                 "--out", str(out)]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["trajectory"] == "lift" and metrics["controller"] == "ccpm_force"
    _, data = read_log_csv(out / "log.csv")
    z_ref = data[:, LOG_COLUMNS.index("z_ref_m")]
    # The spline passes its waypoints at their times.
    np.testing.assert_allclose(z_ref[[0, 100, 200]], [0.60, 0.66, 0.62], atol=1e-12)
    # Computed force and CCPM on the exact model track it to well under a millimetre.
    assert max(metrics["max_abs_error_mm"]) < 1.0


def test_quiet_and_verbose(tmp_path, capsys):
    """-q prints nothing but warnings and errors; Meshcat's address only with -v."""
    args = ["--controller", "a", "--trajectory", "1", "--duration", "0.2"]
    assert main(["-q", "simulate", *args, "--out", str(tmp_path / "q")]) == 0
    assert capsys.readouterr().out == ""
    assert main(["simulate", "-q", *args, "--out", str(tmp_path / "q2")]) == 0
    assert capsys.readouterr().out == ""
    assert main(["simulate", *args, "--out", str(tmp_path / "loud")]) == 0
    assert "IAE" in capsys.readouterr().out
    assert (tmp_path / "q" / "metrics.json").exists()


def test_every_option_has_help():
    import argparse

    from hpm.analysis.cli.main import build_parser

    parser = build_parser()
    commands = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    for name, sub in commands.choices.items():
        for action in sub._actions:
            assert action.help, f"hpm {name} {action.option_strings or action.dest}"


def test_simulate_and_calibration_report_their_progress():
    """The progress callbacks see the simulated time and the runs as they end."""

    from hpm.analysis.run.calibration import calibration_runs, run_calibration
    from hpm.analysis.run.simulation import simulate
    from hpm.plant.parameters import Scenario

    scenario = Scenario(name="paper")
    seen = []
    simulate("a", 1, scenario, 1.2, progress=lambda t, total: seen.append((t, total)))
    assert seen == [(0.5, 1.2), (1.0, 1.2), (1.2, 1.2)]  # every guard interval, then the end
    runs = []
    run_calibration(scenario, duration=0.4, window_start=0.2,
                    progress=lambda done, total: runs.append((done, total)))
    total = len(calibration_runs(scenario))
    assert runs == [(k, total) for k in range(1, total + 1)]
