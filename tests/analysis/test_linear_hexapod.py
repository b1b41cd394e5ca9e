"""The linear model of the reference hexapod (six legs, a free platform)
against its nonlinear rig, its reduced plant and its own linear.json."""

import json
import math

import control
import numpy as np
import pytest

from hpm.analysis.cli.main import main
from hpm.analysis.design.margins import continuous_poles, loop_at_input, loop_margins
from hpm.analysis.design.plant_model import controller_model, rig_linear_model
from hpm.plant.dynamics import RigDynamicsModel
from hpm.plant.kinematics import mechanism
from hpm.plant.reduced import reduced_rig, step
from hpm.plant.scenario import load_scenario
from sine import open_loop_sine_run, sine_fit

LEGS = 6


@pytest.fixture(scope="module")
def hexapod():
    return load_scenario("hexapod")


@pytest.fixture(scope="module")
def home(hexapod):
    return mechanism(hexapod.rig).home


@pytest.fixture(scope="module")
def model(hexapod, home):
    return rig_linear_model(hexapod, home)


# At home the rig is the same seen from every leg pair (threefold symmetry,
# mirrored legs): leg 1 stands for all. 0.05 V on its 0.27 V holding command
# moves it 1.3 mm at most (at 0.5 Hz, 0.1 % of its length): far inside the
# linear range, far above the plant's rounding.
@pytest.mark.parametrize("frequency, duration", [(0.5, 4.0), (2.0, 1.5), (10.0, 0.5)])
def test_sine_response_matches_the_nonlinear_rig(hexapod, home, model, frequency, duration):
    amplitude = 0.05  # [V]
    t, lengths = open_loop_sine_run(hexapod, home, 0, frequency, amplitude, duration)
    poles = continuous_poles(model.valve.poles(), model.plant.time_step)
    # The slow drift: gravity on the free platform under constant forces.
    drift = [p.real for p in poles if abs(p.imag) < 1e-9 and p.real > 1e-3]
    assert len(drift) == LEGS
    start = duration - 2.0 / frequency
    expected = np.asarray(model.valve(np.exp(2j * math.pi * frequency * model.plant.time_step)))
    measured = np.array([sine_fit(t, lengths[:, i], frequency, start, drift) / amplitude
                         for i in range(LEGS)])
    predicted = expected[:, 0]
    assert abs(measured[0]) == pytest.approx(abs(predicted[0]), rel=0.05)
    assert abs(math.degrees(np.angle(measured[0] / predicted[0]))) < 5.0
    # The other legs move 0.2-20 % as much: each to 1 % of the driven leg's motion.
    assert np.max(np.abs(measured[1:] - predicted[1:])) < 0.01 * abs(predicted[0])


def _reduced_step_eigenvalues(scenario, pose, force, damping):
    """Eigenvalues [rad/s] of the reduced plant's step (rigid constraints,
    the rig's coordinates) at rest at ``pose`` under ``force``, by central
    differences."""
    rig = reduced_rig(RigDynamicsModel.from_rig(scenario.rig))
    dt = scenario.simulation.time_step_s
    k = len(pose)
    x0 = np.concatenate([pose, np.zeros(k)])

    def f(x):
        return np.concatenate(step(rig, x[:k], x[k:], force, damping, dt))

    h = 1e-7
    a = np.column_stack([(f(x0 + h * e) - f(x0 - h * e)) / (2 * h) for e in np.eye(2 * k)])
    return np.log(np.linalg.eigvals(a).astype(complex)) / dt


def test_the_kept_modes_are_the_reduced_plants(hexapod, home, model):
    """The twelve modes kept of the MultibodyPlant's 48 are the rig's own:
    the reduced plant's step has them, to SAP's constraint compliance
    (1.1 % on the fastest, the platform's heave, -759 against -767 rad/s)."""
    plant = model.plant
    kept = np.sort_complex(continuous_poles(np.linalg.eigvals(plant.system.A), plant.time_step))
    reduced = np.sort_complex(_reduced_step_eigenvalues(hexapod, home, plant.equilibrium_force,
                                                        plant.implicit_damping))
    assert plant.system.nstates == 2 * LEGS and len(plant.fast_eigenvalues) == 36
    np.testing.assert_allclose(kept.real, reduced.real, rtol=0.015, atol=1e-3)
    # Three lie beyond -500 rad/s, beside SAP's constraint modes (-693 rad/s):
    # a split by speed alone would lose them.
    assert np.sum(kept.real < -500.0) == 3


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    """``hpm linearize`` on the hexapod at a tilted pose, the CCPM's contour
    error about roll_yaw's tangent at 1 s (every leg's share differs)."""
    out = tmp_path_factory.mktemp("hexapod_linear")
    assert main(["linearize", "--scenario", "hexapod", "--pose", "0.01,-0.02,1.02,0.03,0.0,-0.04",
                 "--trajectory", "roll_yaw", "--path-time", "1.0", "--out", str(out)]) == 0
    return json.loads((out / "linear.json").read_text()), out


def _system(document):
    return control.ss(*(np.asarray(document[k], float) for k in "ABCD"), document["dt"])


def test_linear_json_holds_poles_and_margins_per_leg(written):
    result, out = written
    open_loop = np.array([complex(*p) for p in result["open_loop_poles_rad_s"]])
    # Twelve rig modes and six spools (60 Hz: -377 rad/s).
    assert len(open_loop) == 3 * LEGS
    assert np.sum(np.abs(open_loop + 2 * math.pi * 60.0) < 1e-6) == LEGS
    matrices = result["matrices"]
    plant = _system(matrices["plant"])
    assert (plant.ninputs, plant.noutputs) == (LEGS, LEGS)
    for name, variant in result["variants"].items():
        assert variant["stable"]
        assert max(p[0] for p in variant["closed_loop_poles_rad_s"]) < 0.0
        for key in ("gain_margin_db", "phase_margin_deg", "bandwidth_hz", "cylinders"):
            assert len(variant[key]) == LEGS, (name, key)
        # Rebuilt from linear.json's plant and controller alone.
        controller = _system(matrices["controllers"][name])
        loop = control.series(plant, controller)
        closed = control.feedback(control.series(controller, plant), np.eye(LEGS))
        np.testing.assert_allclose(
            np.sort_complex(continuous_poles(closed.poles(), result["sample_period_s"])),
            np.sort_complex([complex(*p) for p in variant["closed_loop_poles_rad_s"]]),
            rtol=1e-7, atol=1e-6)
        for i in range(LEGS):
            margins = loop_margins(loop_at_input(loop, i))
            assert margins["gain_margin_db"] == pytest.approx(variant["gain_margin_db"][i],
                                                              abs=1e-6), (name, i)
            assert margins["phase_margin_deg"] == pytest.approx(variant["phase_margin_deg"][i],
                                                                abs=1e-6), (name, i)
    # The CCPM integrates the contour error in the plane normal to the path: N - 1 states.
    assert _system(matrices["controllers"]["ccpm"]).nstates == LEGS - 1
    assert len(set(np.round(result["variants"]["ccpm"]["phase_margin_deg"], 3))) > 1
    for name in ("bode_loop.png", "bode_closed_loop.png"):
        assert (out / name).stat().st_size > 0


def test_the_ccpm_controller_acts_across_the_path_only(hexapod):
    """Its gain along the tangent is ``K_p``, across it ``K_p + K_v``; its
    integral sees nothing along it."""
    tangent = np.array([1.0, -2.0, 0.5, 0.0, 3.0, -1.0])
    c = hexapod.controller
    controller = controller_model(hexapod, ccpm=True, tangent=tangent)
    t = tangent / np.linalg.norm(tangent)
    k1 = np.asarray(c.k1_V_per_mm_s) * 1e3
    np.testing.assert_allclose(controller.D @ t, k1 * c.kp_per_s * t, rtol=1e-12)
    across = np.array([2.0, 1.0, 0.0, 0.0, 0.0, 0.0])  # normal to the tangent
    np.testing.assert_allclose(controller.D @ across, k1 * (c.kp_per_s + c.ccpm.kv_per_s) * across,
                               rtol=0, atol=1e-12 * np.max(k1) * c.ccpm.kv_per_s)
    np.testing.assert_allclose(controller.B @ t, 0.0, atol=1e-15)


def test_a_pose_of_the_wrong_length_names_the_rigs_coordinates(tmp_path, capsys):
    assert main(["linearize", "--scenario", "hexapod", "--pose", "1.0,0.0,0.0",
                 "--trajectory", "heave", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "--pose" in err and "x,y,z,roll,pitch,yaw (m, m, m, rad, rad, rad)" in err


def test_without_a_trajectory_the_hexapod_is_linearised_about_heave():
    """The default path on a free platform is the heave, whose link-space
    tangent at its start moves every leg alike: (1, ..., 1) / sqrt(6)."""
    from hpm.analysis.cli.study_commands import default_linear_path
    from hpm.analysis.cli.arguments import load_trajectory
    from hpm.analysis.design.plant_model import path_tangent
    from hpm.plant.scenario import load_scenario

    hexapod, paper = load_scenario("hexapod"), load_scenario("paper")
    assert default_linear_path(paper) == "1"
    assert default_linear_path(hexapod) == "heave"
    tangent = path_tangent(load_trajectory("heave", hexapod), hexapod.rig, 0.0)
    np.testing.assert_allclose(tangent, np.full(LEGS, 1.0 / math.sqrt(LEGS)), atol=1e-12)
