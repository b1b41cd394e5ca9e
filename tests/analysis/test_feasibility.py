"""hpm feasibility: what a motion asks of each leg, from the motion alone,
against the rig's limits. Each figure is checked against a computation written
here: the controllers' own inverse dynamics on the paper's rig, an independent
Newton-Euler formulation of the hexapod (tests/plant/independent_hexapod.py),
the hexapod's valve constants from its rating by hand, and where a heave
leaves the stroke by the geometry's own triangle."""

from __future__ import annotations

import importlib.util
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from hpm.analysis.cli.main import main
from hpm.analysis.run.feasibility import first_binding, required_motion, trajectory_warnings
from hpm.analysis.run.feasibility_report import feasibility_figure, required_columns
from hpm.diagrams.variants import build_controller
from hpm.plant.dynamics import RigDynamicsModel, inverse_dynamics
from hpm.plant.kinematics import inverse_kinematics
from hpm.plant.parameters import GRAVITY
from hpm.plant.scenario import load_scenario
from hpm.systems.motions import motion_from_document, resolve_path
from hpm.systems.trajectories import PaperTrajectory

PAPER = load_scenario("paper")
HEXAPOD = load_scenario("hexapod")
HOME = np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
# The hexapod's hydraulics by hand (scenarios/hexapod.yaml): 50 mm bore on
# 100 bar, 40 l/min at 70 bar, +-10 V; the chord's k1 = A u_max / Q_0, k2 = u_max / (A P_s).
AREA = math.pi * 0.05**2 / 4
SUPPLY = 1.0e7
NO_LOAD_FLOW = 40.0 / 60_000 * math.sqrt(100.0 / 70.0)
K1, K2 = AREA * 10.0 / NO_LOAD_FLOW, 10.0 / (AREA * SUPPLY)


def _reference():
    """The independent hexapod, imported from its file (it is no package)."""
    path = Path(__file__).resolve().parents[1] / "plant" / "independent_hexapod.py"
    name = "independent_hexapod"
    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, path)
        sys.modules[name] = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(sys.modules[name])
    return sys.modules[name]


def _run(tmp_path, capsys, *argv):
    """``hpm feasibility ARGV --out DIR``: (exit status, stderr, header, rows, summary)."""
    out = tmp_path / "out"
    code = main(["feasibility", *argv, "--out", str(out)])
    err = capsys.readouterr().err
    if not out.exists():
        return code, err, None, None, None
    text = (out / "required.csv").read_text().splitlines()
    rows = np.array([[float(v) for v in line.split(",")] for line in text[1:]])
    return code, err, text[0].split(","), rows, json.loads((out / "feasibility.json").read_text())


def _columns(header, rows, pattern, legs):
    return rows[:, [header.index(pattern.format(i=i)) for i in range(1, legs + 1)]]


def _motion_file(tmp_path, name, **sines):
    """A motion file of 10 s: ``z_m=(0.25, 0.1)`` is ``0.25 sin(2 pi 0.1 t)``."""
    lines = ["duration_s: 10.0", "motion:"] + [
        f"  {key}: [{{amplitude: {a}, frequency_hz: {f}}}]" for key, (a, f) in sines.items()]
    path = tmp_path / f"{name}.yaml"
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.mark.parametrize("number", [1, 2])
def test_on_the_paper_the_forces_are_the_controllers_inverse_dynamics(tmp_path, capsys, number):
    code, err, header, rows, _ = _run(tmp_path, capsys, "--trajectory", str(number))
    assert rows.shape == (1001, 1 + 6 * 3)
    np.testing.assert_allclose(rows[:, 0], np.arange(1001) * 0.01, rtol=0, atol=1e-12)
    loop = build_controller("velocity_force", PaperTrajectory(number), PAPER, duration=10.0)
    computed = loop.blocks["inverse_dynamics"].table("computed_force")[:1001]
    np.testing.assert_allclose(_columns(header, rows, "f{i}_N", 3), computed, rtol=1e-9, atol=0)
    # Eq. 23 with the paper's constants, the rates by central differences.
    t, h = rows[:, 0], 1e-6
    path = PaperTrajectory(number)
    rates = (inverse_kinematics(path.evaluate(t + h)[0], PAPER.rig)
             - inverse_kinematics(path.evaluate(t - h)[0], PAPER.rig)) / (2 * h)
    np.testing.assert_allclose(_columns(header, rows, "ldot{i}_m_s", 3), rates, rtol=0, atol=1e-8)
    u = (np.array([20.6, 19.1, 20.2]) * rates
         + np.array([0.0470, 0.0314, 0.0314]) * _columns(header, rows, "f{i}_N", 3))
    np.testing.assert_allclose(_columns(header, rows, "u{i}_V", 3), u, rtol=0, atol=1e-6)
    over = (np.abs(u) > 10.0).mean(axis=0)
    warnings = trajectory_warnings(PaperTrajectory(number), PAPER, 10.0)
    if number == 1:
        assert code == 0 and err == "" and not over.any() and warnings == []
        return
    # Trajectory 2 asks beyond 10 V of cylinder 1 only, from its first sample,
    # in the share of samples the pre-run warning gives.
    assert over[0] > 0.05 and over[1] == over[2] == 0.0
    (line,) = warnings
    assert f"on cylinder 1 ({over[0]:.0%} of samples)" in line
    assert code == 3 and err == ("hpm feasibility: trajectory '2' on 'paper' does not hold at "
                                 f"t = 0.00 s: the valve's command range (10 V) on leg 1: "
                                 f"{u[0, 0]:.5g} V\n")


@pytest.mark.parametrize("name, terms", [
    ("heave", {2: (0.05, 0.5)}),
    ("roll_yaw", {3: (0.05, 0.7), 5: (0.08, 0.3)}),
    ("sway", {0: (0.08, 0.4), 4: (0.04, 0.4)}),
])
def test_the_hexapod_motions_hold_with_the_mechanics_own_figures(tmp_path, capsys, name, terms):
    code, err, header, rows, summary = _run(tmp_path, capsys, "--scenario", "hexapod",
                                            "--trajectory", name)
    assert code == 0 and err == "" and summary["first_binding"] is None
    assert header == required_columns(6) and header[:7] == [
        "t_s", "l1_m", "ldot1_m_s", "f1_N", "q1_m3_s", "p1_Pa", "u1_V"]
    assert rows.shape == (1001, 1 + 6 * 6)
    t = rows[:, 0]
    lengths, forces = _columns(header, rows, "l{i}_m", 6), _columns(header, rows, "f{i}_N", 6)
    # The mechanics' own kinematics and inverse dynamics, to the bit.
    q, q_dot, q_ddot = resolve_path(name, HEXAPOD).evaluate(t)
    assert np.array_equal(lengths, inverse_kinematics(q, HEXAPOD.rig))
    assert np.array_equal(forces, inverse_dynamics(RigDynamicsModel.from_rig(HEXAPOD.rig),
                                                   q, q_dot, q_ddot))
    # The independent formulation, on the motion's sines written here.
    ref = _reference()
    rig = ref.reference_rig()
    pose, rate, acceleration = np.tile(HOME, (len(t), 1)), np.zeros((len(t), 6)), np.zeros(
        (len(t), 6))
    for j, (amplitude, frequency) in terms.items():
        w = 2 * math.pi * frequency
        pose[:, j] += amplitude * np.sin(w * t)
        rate[:, j] = amplitude * w * np.cos(w * t)
        acceleration[:, j] = -amplitude * w * w * np.sin(w * t)
    np.testing.assert_allclose(lengths, [ref.inverse_kinematics(p, rig) for p in pose],
                               rtol=1e-6, atol=0)
    np.testing.assert_allclose(forces, [ref.inverse_dynamics(p, v, a, rig) for p, v, a in
                                        zip(pose, rate, acceleration)], rtol=1e-6, atol=0)
    # Sized: the feedforward within 80 % of 10 V, the load pressure within 80 %
    # of the supply, each by hand from the rates and forces.
    rates = _columns(header, rows, "ldot{i}_m_s", 6)
    command = K1 * rates + K2 * forces
    np.testing.assert_allclose(_columns(header, rows, "u{i}_V", 6), command, rtol=1e-12,
                               atol=1e-12)
    np.testing.assert_allclose(_columns(header, rows, "p{i}_Pa", 6), forces / AREA, rtol=1e-12)
    np.testing.assert_allclose(_columns(header, rows, "q{i}_m3_s", 6), rates * AREA, rtol=1e-12)
    assert np.abs(command).max() <= 0.8 * 10.0 and np.abs(forces / AREA).max() <= 0.8 * SUPPLY
    for i, leg in enumerate(summary["legs"]):
        share = np.abs(command[:, i]).max() / 10.0
        assert leg["command_V"]["share"] == pytest.approx(share, rel=1e-12)
        assert leg["command_V"]["margin"] == pytest.approx(1.0 - share, rel=1e-12)
        assert leg["pressure_Pa"]["share"] == pytest.approx(
            np.abs(forces[:, i]).max() / AREA / SUPPLY, rel=1e-12)


def _leaving_offset() -> float:
    """The heave offset at which the hexapod's legs reach their 1.3 m: each
    leg's horizontal span is the 0.80 m and 0.50 m radii 35 degrees apart."""
    span2 = 0.80**2 + 0.50**2 - 2 * 0.80 * 0.50 * math.cos(math.radians(35.0))
    return math.sqrt(1.3**2 - span2) - 1.0


def test_a_heave_beyond_the_stroke_names_the_upper_stroke_of_every_leg(tmp_path, capsys):
    path = _motion_file(tmp_path, "big_heave", z_m=(0.25, 0.1))
    code, err, _, _, summary = _run(tmp_path, capsys, "--scenario", "hexapod",
                                    "--trajectory", str(path))
    offset = _leaving_offset()
    assert offset == pytest.approx(0.206, abs=5e-4)
    leaves = math.asin(offset / 0.25) / (2 * math.pi * 0.1)
    first = math.ceil(leaves / 0.01) * 0.01  # the first controller sample beyond
    assert first == pytest.approx(1.55, abs=1e-12)
    binding = summary["first_binding"]
    assert code == 3 and binding["t_s"] == pytest.approx(first, abs=1e-12)
    (limit,) = binding["limits"]
    assert limit["limit"] == "stroke_upper" and limit["legs"] == [1, 2, 3, 4, 5, 6]
    length = math.sqrt(0.80**2 + 0.50**2 - 2 * 0.80 * 0.50 * math.cos(math.radians(35.0))
                       + (1.0 + 0.25 * math.sin(2 * math.pi * 0.1 * first))**2)
    np.testing.assert_allclose(limit["values"], length, rtol=1e-12)
    assert limit["bound"] == [1.3] * 6
    worst = int(np.argmax(limit["values"])) + 1  # equal to rounding
    assert err == ("hpm feasibility: trajectory 'big_heave' on 'hexapod' does not hold at "
                   f"t = 1.55 s: the upper stroke (1.3 m) on legs 1-6: {length:.5g} m on leg "
                   f"{worst}\n")


def test_a_heave_faster_than_the_valve_names_the_valve_at_its_first_instant(tmp_path, capsys):
    path = _motion_file(tmp_path, "fast_heave", z_m=(0.05, 3.0))
    code, err, header, rows, summary = _run(tmp_path, capsys, "--scenario", "hexapod",
                                            "--trajectory", str(path))
    assert code == 3
    assert _columns(header, rows, "l{i}_m", 6).max() < 1.3  # within the stroke
    # At t = 0 the heave is fastest, z = 1 m: each leg moves at z / l times it.
    home = math.sqrt(0.80**2 + 0.50**2 - 2 * 0.80 * 0.50 * math.cos(math.radians(35.0)) + 1.0)
    rate = 0.05 * 2 * math.pi * 3.0 / home
    binding = summary["first_binding"]
    assert binding["t_s"] == 0.0
    limits = {item["limit"]: item for item in binding["limits"]}
    assert set(limits) == {"flow", "command"}
    for item in limits.values():
        assert item["legs"] == [1, 2, 3, 4, 5, 6]
    np.testing.assert_allclose(limits["flow"]["values"], AREA * rate, rtol=1e-12)
    np.testing.assert_allclose(limits["flow"]["bound"], NO_LOAD_FLOW, rtol=1e-12)
    force = _columns(header, rows, "f{i}_N", 6)[0]
    np.testing.assert_allclose(limits["command"]["values"], K1 * rate + K2 * force, rtol=1e-12)
    assert err.startswith("hpm feasibility: trajectory 'fast_heave' on 'hexapod' does not hold "
                          "at t = 0.00 s: the valve's flow at full command (47.81 l/min) on "
                          f"legs 1-6: {AREA * rate * 6e4:.5g} l/min on leg ")
    assert "; the valve's command range (10 V) on legs 1-6: " in err
    assert len(err.splitlines()) == 1


def test_the_figure_draws_each_quantity_against_its_limit():
    motion = resolve_path("heave", HEXAPOD)
    req = required_motion(motion, HEXAPOD)
    binding = first_binding(req)
    fig = feasibility_figure(req, binding)
    try:
        axes = fig.axes
        labels = [ax.get_ylabel() for ax in axes]
        assert labels == ["length [m]", "force [kN]", "flow [l/min]", "load pressure [bar]",
                          "valve command [V]", "condition number"]
        stall = AREA * SUPPLY
        expected = {"length [m]": (req.lengths, {0.8, 1.3}),
                    "force [kN]": (req.forces * 1e-3, {-stall * 1e-3, stall * 1e-3}),
                    "flow [l/min]": (req.flows * 6e4, {-NO_LOAD_FLOW * 6e4, NO_LOAD_FLOW * 6e4}),
                    "load pressure [bar]": (req.pressures * 1e-5, {-100.0, 100.0}),
                    "valve command [V]": (req.commands, {-10.0, 10.0})}
        for ax in axes[:5]:
            values, bounds = expected[ax.get_ylabel()]
            lines = {line.get_gid(): line for line in ax.get_lines()}
            for i in range(6):
                np.testing.assert_array_equal(lines[f"leg {i + 1}"].get_ydata(), values[:, i])
            drawn = sorted(line.get_ydata()[0] for line in ax.get_lines()
                           if line.get_gid() == "limit")
            np.testing.assert_allclose(drawn, sorted(bounds), rtol=1e-12)
        limit = [line for line in axes[5].get_lines() if line.get_gid() == "limit"]
        assert [line.get_ydata()[0] for line in limit] == [HEXAPOD.rig.geometry.max_condition_number]
        assert binding is None and not [line for ax in axes for line in ax.get_lines()
                                        if line.get_gid() == "first binding"]
    finally:
        import matplotlib.pyplot as plt

        plt.close(fig)


def test_a_rig_at_rest_at_home_asks_its_holding_force(tmp_path, capsys):
    """The paper's rig held at home: each leg carries a third of the platform
    and payload, less a third of the counterbalance, plus its rod."""
    path = tmp_path / "hold.yaml"
    path.write_text("waypoints:\n  - {t_s: 0, z_m: 0.6, alpha_rad: 0, beta_rad: 0}\n"
                    "  - {t_s: 10, z_m: 0.6, alpha_rad: 0, beta_rad: 0}\n")
    code, _, header, rows, summary = _run(tmp_path, capsys, "--trajectory", str(path))
    rig = PAPER.rig
    hand = ((rig.platform.mass_kg + rig.payload.mass_kg) * GRAVITY / 3
            + rig.leg.piston_mass_kg * GRAVITY - rig.support.counterbalance_force_N / 3)
    assert code == 0
    np.testing.assert_allclose(_columns(header, rows, "f{i}_N", 3), hand, rtol=1e-12)
    np.testing.assert_allclose(_columns(header, rows, "l{i}_m", 3), 0.6, rtol=1e-15)
    assert not _columns(header, rows, "ldot{i}_m_s", 3).any()
    area = math.pi * 0.025**2 / 4
    np.testing.assert_allclose(_columns(header, rows, "p{i}_Pa", 3), hand / area, rtol=1e-12)
    for leg in summary["legs"]:
        assert leg["length_m"]["margin_lower"] == pytest.approx(0.1, abs=1e-15)
        assert leg["length_m"]["margin_upper"] == pytest.approx(0.3, abs=1e-15)
        assert leg["force_N"]["share"] == pytest.approx(hand / (area * 1e6), rel=1e-12)


def test_the_pre_run_warnings_name_each_limit_a_path_exceeds():
    """A heave of the paper's rig: its legs stay vertical, each at z, so the
    rate is z_dot and eq. 23 asks k1 z_dot + k2 F; at 2 Hz the flow and the
    command both exceed the valves'."""
    motion = motion_from_document({"duration_s": 10.0, "motion": {
        "z_m": [{"amplitude": 0.05, "frequency_hz": 2.0}]}}, "fast", "fast").on(PAPER)
    t = np.arange(1001) * 0.01
    z_dot = 0.05 * 2 * math.pi * 2.0 * np.cos(2 * math.pi * 2.0 * t)
    k1 = np.array([20.6, 19.1, 20.2])
    flow_share = (np.abs(z_dot)[:, None] > 10.0 / k1).mean(axis=0)
    lines = trajectory_warnings(motion, PAPER, 10.0)
    assert len(lines) == 2 and "more than the valve's 10 V" in lines[0]
    assert lines[1] == ("trajectory 'fast' on 'paper' needs more flow than the valve passes at "
                        "full command on cylinders 1, 2, 3 (" + ", ".join(
                            f"{s:.0%}" for s in flow_share) + " of samples): the run will lag "
                        "there")


@pytest.mark.parametrize("text, field", [
    ("duration_s: 10\nmotion:\n  heave_m: [{amplitude: 0.05, frequency_hz: 0.5}]\n",
     "field 'motion.heave_m'"),
    ("duration_s: -2\nmotion:\n  z_m: [{amplitude: 0.05, frequency_hz: 0.5}]\n",
     "field 'duration_s' = -2: must be a finite number in (0, 3600] s"),
    ("duration_s: 10\nmotion:\n  z_m: [{amplitude: 0.01, frequency_hz: 60}]\n",
     "field 'motion.z_m[0].frequency_hz' = 60.0: must be in [0, 50) Hz"),
    ("duration_s: 10\nmotion:\n  yaw_rad: [{amplitude: 0.05, frequency_hz: 0.5}]\n",
     "field 'motion.yaw_rad' = [{'amplitude': 0.05, 'frequency_hz': 0.5, 'phase_rad': 0.0}]: "
     "the rig of scenario 'paper' has no coordinate 'yaw_rad'; it has z_m, alpha_rad, beta_rad"),
])
def test_a_bad_motion_file_is_one_line_before_anything_is_written(tmp_path, capsys, text, field):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    code, err, *_ = _run(tmp_path, capsys, "--trajectory", str(path))
    assert code == 2 and err.startswith(f"hpm feasibility: error: {path}: {field}")
    assert len(err.splitlines()) == 1
    assert not (tmp_path / "out").exists()
