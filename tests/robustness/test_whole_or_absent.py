"""Results are whole or absent; an interrupted reproduction resumes to the
same tables; runs are deterministic; runtime guards keep a partial log."""

import dataclasses as dc
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from hpm.analysis.cli.main import main
from hpm.analysis.run.simulation import RunGuard, simulate
from hpm.plant.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]
ARGS = ["reproduce", "--scenario", "paper", "--duration", "1", "--jobs", "1", "--no-animation"]
# The module's tests share the uninterrupted reproduction on one worker.
pytestmark = pytest.mark.xdist_group(name="whole_or_absent")


@pytest.fixture(scope="module")
def whole(tmp_path_factory):
    """The reproduction of ARGS, uninterrupted."""
    out = tmp_path_factory.mktemp("whole")
    assert main(ARGS + ["--out", str(out)]) == 0
    return out


def _finished_runs(out: Path):
    return sorted(p.parent.name for p in (out / "paper").glob("*/metrics.json")
                  if not p.parent.name.startswith("."))


def test_interrupted_reproduction_resumes_to_the_same_tables(whole, tmp_path):
    cut = tmp_path / "cut"
    cut.mkdir()
    (cut / "report.html").write_text("<html>an earlier reproduction</html>")
    proc = subprocess.Popen([sys.executable, "-m", "hpm.analysis.cli.main", *ARGS, "--out", str(cut)],
                            cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    deadline = time.time() + 120
    while len(_finished_runs(cut)) < 3 and time.time() < deadline and proc.poll() is None:
        time.sleep(0.05)
    assert proc.poll() is None, "the reproduction ended before it could be interrupted"
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    finished = _finished_runs(cut)
    assert 3 <= len(finished) < 8
    # Nothing that looks complete: no tables, no report, every visible run whole.
    assert not (cut / "tables.json").exists() and not (cut / "report.html").exists()
    for name in finished:
        for f in ("log.csv", "metrics.json", "tracking.png"):
            assert (cut / "paper" / name / f).stat().st_size > 0
    stamps = {n: (cut / "paper" / n / "metrics.json").stat().st_mtime_ns for n in finished}

    assert main(ARGS + ["--out", str(cut), "--resume"]) == 0
    for name, stamp in stamps.items():  # finished runs were kept, not redone
        assert (cut / "paper" / name / "metrics.json").stat().st_mtime_ns == stamp
    assert json.loads((cut / "tables.json").read_text()) == json.loads(
        (whole / "tables.json").read_text())
    assert not list(cut.rglob(".*partial"))


def test_another_scenario_of_the_same_name_is_not_overwritten(whole, tmp_path, capsys):
    out = tmp_path / "out"
    shutil.copytree(whole, out)  # the shared one stays as it was made
    before = (out / "tables.json").read_text()
    other = tmp_path / "paper.yaml"
    other.write_text("name: paper\ncontroller:\n  kp_per_s: 25.0\n")
    assert main(["reproduce", "--scenario", str(other), "--duration", "1", "--jobs", "1",
                 "--no-animation", "--out", str(out)]) == 2
    assert "holds results of another scenario named 'paper'" in capsys.readouterr().err
    assert (out / "tables.json").read_text() == before


def test_same_scenario_and_seed_give_identical_logs():
    realistic = load_scenario("realistic")  # noisy, quantised sensors
    a = simulate("ccpm_force", 2, realistic, 1.0)
    b = simulate("ccpm_force", 2, realistic, 1.0)
    np.testing.assert_array_equal(a.data, b.data)
    reseeded = dc.replace(realistic, rig=dc.replace(realistic.rig, sensors=dc.replace(
        realistic.rig.sensors, seed=2)))
    c = simulate("ccpm_force", 2, reseeded, 1.0)
    assert not np.array_equal(a.data, c.data)


def test_guard_stops_run_and_keeps_partial_log(tmp_path, capsys):
    path = tmp_path / "tight.yaml"
    path.write_text("simulation:\n  max_constraint_gap_m: 1.0e-14\n  guard_interval_s: 0.2\n")
    out = tmp_path / "run"
    assert main(["simulate", "--controller", "a", "--trajectory", "1", "--scenario", str(path),
                 "--out", str(out)]) == 3
    err = capsys.readouterr().err
    assert "run stopped at t = 0.200 s: ball constraint of cylinder" in err
    assert sorted(p.name for p in out.iterdir()) == ["log.partial.csv"]
    rows = (out / "log.partial.csv").read_text().splitlines()
    assert len(rows) == 1 + 21  # header, t = 0.00 .. 0.20 s: the first check


def test_guard_checks_every_interval_and_at_the_end(monkeypatch):
    times = []
    monkeypatch.setattr(RunGuard, "check",
                        lambda self, plant_context, lengths: times.append(plant_context.get_time()))
    scenario = load_scenario("paper")
    assert scenario.simulation.guard_interval_s == 0.5
    run = simulate("velocity", 1, scenario, 1.25)
    assert times == [0.5, 1.0, 1.25]  # exactly: k * interval, then the duration
    assert run.t[-1] == 1.25 and len(run.t) == 126


def test_guard_checks_state_constraints_and_kinematics():
    scenario = load_scenario("paper")
    guard = RunGuard(_plant_model(scenario), scenario)
    plant = guard.model.plant
    fine = plant.CreateDefaultContext()  # mid-stroke, level, chains closed
    assert guard.check(fine, [0.6, 0.6, 0.6]) is None
    assert "forward kinematics of the measured lengths failed" in guard.check(fine, [0.5, 0.5, 1.5])
    opened = plant.CreateDefaultContext()
    guard.model.z_joint.set_translation(opened, 0.7005)  # home is 0.7 m: lifted off the legs
    assert "open by 5.000e-04 m" in guard.check(opened, [0.6, 0.6, 0.6])
    broken = plant.CreateDefaultContext()
    state = broken.get_mutable_discrete_state_vector()
    values = state.CopyToVector()
    values[0] = np.nan
    state.SetFromVector(values)
    assert guard.check(broken, [0.6, 0.6, 0.6]) == "the plant state is not finite"


def _plant_model(scenario):
    from pydrake.systems.framework import DiagramBuilder

    from hpm.plant.multibody import add_rig_plant

    return add_rig_plant(DiagramBuilder(), scenario.rig, scenario.simulation.time_step_s)
