"""Motions as data: the sum of sines about a rig's home, its exact
derivatives against the formula and against finite differences, the files
shipped for the hexapod, and waypoint files naming a free platform's
coordinates."""

import math

import numpy as np
import pytest

from hpm.plant.scenario import load_scenario
from hpm.systems.motions import MOTION_DIR, motion_from_document, read_motion, resolve_path
from hpm.systems.trajectories import TrajectoryError, load_waypoints, resolve_trajectory

HEXAPOD = load_scenario("hexapod")
PAPER = load_scenario("paper")
T = np.linspace(0.0, 10.0, 1001)


def _sine(amplitude, frequency, phase=0.0):
    w = 2 * math.pi * frequency
    return (amplitude * np.sin(w * T + phase), amplitude * w * np.cos(w * T + phase),
            -amplitude * w * w * np.sin(w * T + phase))


@pytest.mark.parametrize("name, terms", [
    ("heave", {2: [(0.05, 0.5)]}),
    ("roll_yaw", {3: [(0.05, 0.7)], 5: [(0.08, 0.3)]}),
    ("sway", {0: [(0.08, 0.4)], 4: [(0.04, 0.4)]}),
])
def test_the_hexapod_motions_are_their_sines_about_home(name, terms):
    motion = resolve_path(name, HEXAPOD)
    assert motion.duration_s == 10.0 and motion.coordinates == HEXAPOD.rig.coordinates
    q, qd, qdd = motion.evaluate(T)
    home = np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
    for j in range(6):
        expected = [np.full_like(T, home[j]), np.zeros_like(T), np.zeros_like(T)]
        for amplitude, frequency in terms.get(j, []):
            for k, part in enumerate(_sine(amplitude, frequency)):
                expected[k] = expected[k] + part
        for got, want in zip((q, qd, qdd), expected):
            np.testing.assert_allclose(got[:, j], want, rtol=0, atol=1e-14)


def test_rates_and_accelerations_are_the_derivatives_of_the_pose():
    motion = motion_from_document({"duration_s": 5.0, "motion": {
        "z_m": [{"amplitude": 0.01, "frequency_hz": 1.3, "phase_rad": 0.4},
                {"amplitude": 0.003, "frequency_hz": 4.1}],
        "alpha_rad": [{"amplitude": 0.05, "frequency_hz": 0.7, "phase_rad": -1.0}]}},
        "t", "mixed").on(PAPER)
    t = np.linspace(0.1, 4.9, 97)
    h = 1e-5
    q, qd, qdd = motion.evaluate(t)
    plus, minus = motion.evaluate(t + h), motion.evaluate(t - h)
    np.testing.assert_allclose(qd, (plus[0] - minus[0]) / (2 * h), rtol=0, atol=1e-9)
    np.testing.assert_allclose(qdd, (plus[1] - minus[1]) / (2 * h), rtol=0, atol=1e-7)
    np.testing.assert_allclose(q[:, 0], 0.6 + 0.01 * np.sin(2 * math.pi * 1.3 * t + 0.4)
                               + 0.003 * np.sin(2 * math.pi * 4.1 * t), rtol=0, atol=1e-15)
    assert np.all(q[:, 2] == 0.0)  # beta stays at home


def test_past_its_duration_a_motion_holds_its_last_pose_at_rest():
    motion = resolve_path("heave", PAPER)
    q_end, _, _ = motion.evaluate(10.0)
    q, qd, qdd = motion.evaluate(np.array([10.5, 20.0]))
    np.testing.assert_array_equal(q, [q_end, q_end])
    assert not qd.any() and not qdd.any()
    np.testing.assert_allclose(q_end[0], 0.6 + 0.05 * math.sin(2 * math.pi * 0.5 * 10.0),
                               atol=1e-15)


def test_a_motion_file_reads_back_what_it_documents(tmp_path):
    motion = read_motion(MOTION_DIR / "roll_yaw.yaml")
    path = tmp_path / "again.yaml"
    import yaml

    path.write_text(yaml.safe_dump(motion.document()))
    again = resolve_path(str(path), HEXAPOD)
    np.testing.assert_array_equal(again.evaluate(T)[0], motion.on(HEXAPOD).evaluate(T)[0])


def test_a_motion_needs_its_rig_and_a_waypoint_file_names_its_coordinates(tmp_path):
    with pytest.raises(TrajectoryError, match="scenario"):
        resolve_path("heave")
    path = tmp_path / "six.yaml"
    path.write_text("waypoints:\n"
                    "  - {t_s: 0, x_m: 0, y_m: 0, z_m: 1.0, roll_rad: 0, pitch_rad: 0, yaw_rad: 0}\n"
                    "  - {t_s: 2, x_m: 0.05, y_m: 0, z_m: 1.02, roll_rad: 0, pitch_rad: 0.02, "
                    "yaw_rad: 0}\n")
    path_6 = load_waypoints(path)
    assert path_6.coordinates == HEXAPOD.rig.coordinates
    q, qd, _ = path_6.evaluate(np.array([0.0, 1.0, 2.0]))
    # A clamped cubic through two points: half-way is half-way, at rest at the ends.
    np.testing.assert_allclose(q[1], [0.025, 0.0, 1.01, 0.0, 0.01, 0.0], atol=1e-15)
    assert not qd[[0, 2]].any()
    assert resolve_trajectory(path).document() == path_6.document()
    assert resolve_path(str(path), HEXAPOD).coordinates == path_6.coordinates


def _starts_at_rest_at(motion, scenario, controller, pose):
    """The loop's default context: the platform at ``pose`` (the motion's
    first), at rest."""
    from hpm.diagrams.variants import build_controller
    from hpm.plant.multibody import platform_state

    np.testing.assert_allclose(motion.evaluate(0.0)[0], pose, rtol=0, atol=1e-15)
    loop = build_controller(controller, motion, scenario, duration=0.5)
    context = loop.diagram.CreateDefaultContext()
    q, q_dot = platform_state(loop.rig.model, loop.rig.model.plant.GetMyContextFromRoot(context))
    np.testing.assert_array_equal(q, motion.evaluate(0.0)[0])
    np.testing.assert_array_equal(q_dot, np.zeros(len(pose)))


def test_a_run_on_a_motion_starts_at_rest_at_its_first_pose(tmp_path):
    """As on the paper's paths: the platform at rest at q(0), which a phase
    moves off home; the run folder keeps the motion, which reads back."""
    import csv

    from hpm.analysis.cli.main import main

    path = tmp_path / "tilt.yaml"
    path.write_text("duration_s: 4.0\nmotion:\n"
                    "  z_m: [{amplitude: 0.02, frequency_hz: 0.5, phase_rad: 0.5}]\n"
                    "  beta_rad: [{amplitude: 0.05, frequency_hz: 0.25, phase_rad: 1.0}]\n")
    motion = resolve_path(str(path), PAPER)
    q0 = np.array([0.6 + 0.02 * math.sin(0.5), 0.0, 0.05 * math.sin(1.0)])
    _starts_at_rest_at(motion, PAPER, "velocity", q0)
    out = tmp_path / "run"
    assert main(["simulate", "--controller", "a", "--trajectory", str(path), "--duration", "0.2",
                 "--out", str(out)]) == 0
    first = next(csv.DictReader((out / "log.csv").open()))
    # log.csv holds 10 significant digits: within half the last.
    np.testing.assert_allclose([float(first[k]) for k in ("z_m", "alpha_rad", "beta_rad")], q0,
                               rtol=5e-10, atol=1e-15)
    again = resolve_path(str(out / "trajectory.yaml"), PAPER)
    np.testing.assert_array_equal(again.evaluate(T)[0], motion.evaluate(T)[0])


@pytest.mark.parametrize("text, says", [
    ("duration_s: 10\nmotion:\n  heave_m: [{amplitude: 0.05, frequency_hz: 0.5}]\n",
     "field 'motion.heave_m' = [{'amplitude': 0.05, 'frequency_hz': 0.5}]: unknown coordinate; "
     "coordinates are z_m, alpha_rad, beta_rad, x_m, y_m, roll_rad, pitch_rad, yaw_rad"),
    ("duration_s: -1\nmotion:\n  z_m: [{amplitude: 0.05, frequency_hz: 0.5}]\n",
     "field 'duration_s' = -1: must be a finite number in (0, 3600] s"),
    ("duration_s: 10\nmotion:\n  z_m: [{amplitude: 0.05, frequency_hz: 50}]\n",
     "field 'motion.z_m[0].frequency_hz' = 50.0: must be in [0, 50) Hz: below the Nyquist rate "
     "of the controller's sampling (controller.sample_period_s = 0.01 s)"),
    ("duration_s: 10\nmotion:\n  roll_rad: [{amplitude: 0.05, frequency_hz: 0.5}]\n",
     "field 'motion.roll_rad' = [{'amplitude': 0.05, 'frequency_hz': 0.5, 'phase_rad': 0.0}]: "
     "the rig of scenario 'paper' has no coordinate 'roll_rad'; it has z_m, alpha_rad, beta_rad"),
    ("duration_s: 10\nmotion:\n  z_m: [{amplitude: 0.05, frequency: 0.5}]\n",
     "field 'motion.z_m[0]' = {'amplitude': 0.05, 'frequency': 0.5}: must have the keys "
     "amplitude and frequency_hz, and may have phase_rad"),
    ("duration_s: 10\nmotion:\n  z_m: [{amplitude: .inf, frequency_hz: 0.5}]\n",
     "field 'motion.z_m[0].amplitude' = inf: must be a finite number in [-10, 10] m"),
])
def test_a_bad_motion_file_is_one_line_naming_the_field(tmp_path, text, says):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(TrajectoryError) as caught:
        resolve_path(str(path), PAPER)
    assert str(caught.value) == f"{path}: {says}"


def test_a_hexapod_run_on_a_shipped_motion_starts_at_rest_at_its_first_pose(tmp_path):
    """``hpm simulate --scenario hexapod --trajectory heave``: the motion by its
    name, the platform at rest at home (the heave's first pose)."""
    import csv

    from hpm.analysis.cli.main import main

    _starts_at_rest_at(resolve_path("heave", HEXAPOD), HEXAPOD, "velocity_force",
                       [0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
    out = tmp_path / "run"
    assert main(["simulate", "--controller", "b", "--scenario", "hexapod", "--trajectory",
                 "heave", "--duration", "0.2", "--out", str(out)]) == 0
    rows = list(csv.DictReader((out / "log.csv").open()))
    assert len(rows) == 21
    keys = ("x_m", "y_m", "z_m", "roll_rad", "pitch_rad", "yaw_rad")
    np.testing.assert_array_equal([float(rows[0][k]) for k in keys], [0.0, 0.0, 1.0, 0, 0, 0])
    # The desired heave 0.2 s in, within half of log.csv's 10th digit.
    np.testing.assert_allclose(float(rows[-1]["z_ref_m"]), 1.0 + 0.05 * math.sin(0.2 * math.pi),
                               rtol=5e-10)
