"""A run folder holds what runs it again: the scenario (every value and what
it changed), the trajectory, the version and the command; its log and the
results of a sweep read as pandas tables."""

from __future__ import annotations

import json

import numpy as np
import pytest
from documented import documented_columns
from PIL import Image

from hpm.analysis.cli.main import main
from hpm.analysis.run import LOG_COLUMNS, simulate
from hpm.plant import load_scenario

BASE = ["simulate", "--controller", "velocity", "--trajectory", "1", "--duration", "1"]


def _tree(folder):
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def test_a_run_folder_runs_again_to_the_bit_and_is_not_replaced_unasked(tmp_path, capsys):
    a, b = tmp_path / "A", tmp_path / "B"
    assert main(BASE + ["--set", "controller.kp_per_s=40", "--out", str(a)]) == 0
    assert main(BASE + ["--scenario", str(a / "scenario.yaml"), "--out", str(b)]) == 0
    assert (a / "log.csv").read_bytes() == (b / "log.csv").read_bytes()
    for folder in (a, b):
        metrics = json.loads((folder / "metrics.json").read_text())
        assert metrics["changes"] == ["controller.kp_per_s=40"]
        assert metrics["scenario"] == "paper" and metrics["trajectory_file"] is None
        title = Image.open(folder / "tracking.png").info["Title"]
        assert title == "velocity, trajectory 1, paper + controller.kp_per_s=40"
    assert json.loads((a / "metrics.json").read_text())["command"] == [
        "hpm", *BASE, "--set", "controller.kp_per_s=40", "--out", str(a)]
    assert load_scenario(a / "scenario.yaml").controller.kp_per_s == 40.0
    capsys.readouterr()
    before = _tree(a)
    assert main(BASE + ["--out", str(a)]) == 2
    message = capsys.readouterr().err.strip().splitlines()
    assert len(message) == 1 and "--force" in message[0] and str(a) in message[0]
    assert _tree(a) == before
    assert main(BASE + ["--out", str(a), "--force"]) == 0
    assert json.loads((a / "metrics.json").read_text())["changes"] == []


def test_a_waypoint_run_keeps_its_path(tmp_path):
    path = tmp_path / "lift.yaml"
    path.write_text("waypoints:\n  - {t_s: 0, z_m: 0.6, alpha_rad: 0, beta_rad: 0}\n"
                    "  - {t_s: 0.5, z_m: 0.63, alpha_rad: 0.04, beta_rad: -0.02}\n")
    a, b = tmp_path / "A", tmp_path / "B"
    common = ["simulate", "--controller", "b", "--duration", "0.6"]
    assert main(common + ["--trajectory", str(path), "--out", str(a)]) == 0
    assert main(common + ["--trajectory", str(a / "trajectory.yaml"), "--scenario",
                          str(a / "scenario.yaml"), "--out", str(b)]) == 0
    assert (a / "log.csv").read_bytes() == (b / "log.csv").read_bytes()
    assert json.loads((a / "metrics.json").read_text())["trajectory_file"] == "trajectory.yaml"


def test_the_log_as_a_pandas_table():
    log = simulate("a", 2, load_scenario("paper"), 0.2)
    frame = log.to_pandas()
    assert list(frame.columns) == list(LOG_COLUMNS) == documented_columns("A run folder")
    assert len(frame) == 21
    np.testing.assert_array_equal(frame["l1_m"].to_numpy(), log.column("l1_m"))
    assert frame["t_s"].iloc[-1] == pytest.approx(0.2)
