"""Runs that finish but could not do what was asked say so; JSON is strict."""

import json
import math

import numpy as np
import pytest

from hpm.analysis.cli.main import main
from hpm.analysis.run.feasibility import desired_command_share, run_warnings, trajectory_warnings
from hpm.analysis.output.files import strict_json
from hpm.analysis.run.log import LOG_COLUMNS, RunLog
from hpm.plant.kinematics import inverse_kinematics
from hpm.plant.parameters import Scenario
from hpm.plant.scenario import scenario_from_document
from hpm.systems.trajectories import PaperTrajectory


def _refuse(constant):
    raise AssertionError(f"{constant} is not JSON")


def test_run_warnings_by_hand():
    data = np.zeros((10, len(LOG_COLUMNS)))
    for i in range(3):
        data[:, LOG_COLUMNS.index(f"l{i + 1}_m")] = 0.7
    data[[1, 4, 7], LOG_COLUMNS.index("u1_cmd_V")] = [10.5, -10.5, 12.0]
    data[5, LOG_COLUMNS.index("u2_cmd_V")] = -10.5
    data[:, LOG_COLUMNS.index("u3_cmd_V")] = 9.99  # close, never beyond the limit
    data[8, LOG_COLUMNS.index("l3_m")] = 0.89995  # within 0.1 mm of the 0.9 m stop
    data[2, LOG_COLUMNS.index("l2_m")] = 0.5002  # 0.2 mm off the 0.5 m stop: no contact
    log = RunLog("velocity", "1", "x", 0.09, data, command_limit_V=10.0,
                 stroke_limits_m=(0.5, 0.9))
    name = "velocity on trajectory 1 (x)"
    assert run_warnings({}, log) == [  # from the log: 3 and 1 samples in 10
        f"{name}: the valve command of cylinders 1, 2 was saturated in 30%, 10% of samples",
        f"{name}: cylinder 3 reached an end stop"]
    # metrics.json's figures when it has them; 5 % exactly is not above the threshold.
    assert run_warnings({"saturated_share": [0.0, 0.05, 0.06],
                         "end_stop_contact": [False, False, False]}, log) == [
        f"{name}: the valve command of cylinder 3 was saturated in 6% of samples"]


def test_desired_command_share_against_finite_differences():
    """With a negligible force constant the command is k1 l_dot; l_dot here
    by central differences of inverse kinematics."""
    # All of the valve law's damping k1/k2, huge here, treated implicitly.
    scenario = scenario_from_document(
        {"rig": {"valve": {"k2_V_per_N": [1e-6] * 3, "command_limit_V": 5.0},
                 "actuator": {"implicit_damping_share": 1.0}}}, "t", "t")
    trajectory = PaperTrajectory(2)
    t = np.arange(1001) * 0.01
    h = 1e-6
    plus = inverse_kinematics(trajectory.evaluate(t + h)[0], scenario.rig)
    minus = inverse_kinematics(trajectory.evaluate(t - h)[0], scenario.rig)
    command = np.abs((plus - minus) / (2 * h) * 1e3 * np.array(scenario.rig.valve.k1_V_per_mm_s))
    expected = (command > 5.0).mean(axis=0)
    share = desired_command_share(trajectory, scenario, 10.0)
    assert np.all(expected > 0.05)  # the case is not trivial
    np.testing.assert_allclose(share, expected, atol=1.5 / len(t))


def test_paper_trajectory_two_asks_too_much_of_cylinder_one_only():
    paper = Scenario(name="paper")
    (line,) = trajectory_warnings(PaperTrajectory(2), paper, 10.0)
    assert "cylinder 1 (" in line and "cylinders" not in line
    assert trajectory_warnings(PaperTrajectory(1), paper, 10.0) == []


@pytest.mark.parametrize("document, duration, needles", [
    ("rig:\n  payload:\n    mass_kg: 5000\n", "1", ["saturated in 100%, 100%, 100%", "end stop"]),
    # The spool takes 16 s to follow: the command piles up within 2 s.
    ("rig:\n  valve:\n    bandwidth_hz: 0.01\n", "2", ["was saturated"]),
    ("rig:\n  valve:\n    command_limit_V: 0.5\n", "1", ["needs more than the valve's 0.5 V",
                                                         "was saturated"]),
], ids=["5000 kg payload", "0.01 Hz valve", "0.5 V valve"])
def test_hopeless_run_warns_and_succeeds(tmp_path, capsys, document, duration, needles):
    path = tmp_path / "hopeless.yaml"
    path.write_text(document)
    assert main(["simulate", "--controller", "b", "--trajectory", "1", "--duration", duration,
                 "--scenario", str(path), "--out", str(tmp_path / "run")]) == 0
    err = capsys.readouterr().err
    for needle in needles:
        assert needle in err, err
    assert all(line.startswith("hpm simulate: warning: ") and len(line) <= 300
               for line in err.splitlines())


def test_sound_run_is_quiet_and_its_metrics_strict_json(tmp_path, capsys):
    assert main(["simulate", "--controller", "a", "--trajectory", "1", "--duration", "0.5",
                 "--out", str(tmp_path / "run")]) == 0
    assert capsys.readouterr().err == ""
    json.loads((tmp_path / "run" / "metrics.json").read_text(), parse_constant=_refuse)


def test_strict_json_writes_null_for_what_json_lacks():
    text = strict_json({"a": math.nan, "b": [math.inf, 1.5], "c": np.float64(-np.inf),
                        "d": np.array([1.0, np.nan]), "e": np.int64(3), "f": np.bool_(True)})
    assert json.loads(text, parse_constant=_refuse) == {"a": None, "b": [None, 1.5], "c": None,
                                                       "d": [1.0, None], "e": 3, "f": True}
