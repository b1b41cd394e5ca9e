"""Gain tuning: reproducible, its numbers those of plain runs, its bounds kept."""

import json
import math

import numpy as np
import pytest

from hpm.analysis.design import tuning
from hpm.analysis.design.tuning_report import write_tuning
from hpm.analysis.cli.main import main
from hpm.analysis.run.metrics import run_metrics
from hpm.analysis.run.simulation import simulate
from hpm.plant.scenario import load_scenario
from hpm.systems.motions import resolve_path

# The module's tests share its tunings: one worker makes them once.
pytestmark = pytest.mark.xdist_group(name="tune")

SMALL = dict(population=2, generations=0, margin_poses=2, check_poses=2, seed=7)


@pytest.fixture(scope="module")
def paper():
    return load_scenario("paper")


@pytest.fixture(scope="module")
def tuned(paper):
    return tuning.tune("ccpm", 1, paper, duration=1.0, settings=tuning.TuneSettings(**SMALL),
                     held_out=[])


def test_tuning_is_reproducible_from_its_seed(paper, tuned):
    again = tuning.tune("ccpm", 1, paper, duration=1.0, settings=tuning.TuneSettings(**SMALL),
                      held_out=[])
    assert [ev.gains for ev in again.history] == [ev.gains for ev in tuned.history]
    assert again.best.gains == tuned.best.gains
    assert [ev.objective for ev in again.history] == [ev.objective for ev in tuned.history]


@pytest.fixture(scope="module")
def tuned_velocity(paper):
    return tuning.tune("velocity", 1, paper, duration=1.0,
                     settings=tuning.TuneSettings(**{**SMALL, "population": 4}), held_out=[])


def test_candidates_keep_the_bounds_and_report_plain_runs(paper, tuned, tuned_velocity):
    assert tuned.default.gains == tuning.gains_of(paper, "ccpm") and tuned.default.simulated
    for result in (tuned, tuned_velocity):
        s, b = result.settings, result.bounds
        for ev in result.history:
            screened = (ev.gain_margin_db >= b.gain_margin_db
                        and ev.phase_margin_deg >= b.phase_margin_deg and ev.stable)
            # Only the defaults are run without passing the linear screen.
            assert ev.simulated == (screened or ev is result.default)
            if ev.feasible:
                assert screened and ev.saturated_share <= s.max_saturated_share
    # The best feasible candidate's numbers are those of a plain run.
    tuned = tuned_velocity
    best = tuned.best
    assert best.feasible and best.objective <= min(ev.objective for ev in tuned.history
                                                   if ev.feasible)
    log = simulate("velocity", 1, tuning.with_gains(paper, best.gains), 1.0)
    metrics = run_metrics(log)
    expected = np.mean(metrics["iae_mm_s"]) + metrics["contour_iae_mm_s"]
    assert best.objective == pytest.approx(expected, rel=1e-12)


def test_pareto_front_keeps_the_undominated():
    def ev(t, c, e):
        return tuning.GainEvaluation({}, 10.0, 50.0, True, True, t, c, e, 0.0, t + c, True)

    points = [ev(1, 5, 1), ev(2, 2, 2), ev(5, 1, 1), ev(3, 3, 3), ev(2, 2, 1.5)]
    front = tuning.pareto_front(points)
    assert [(p.tracking_iae_mm_s, p.contour_iae_mm_s, p.valve_effort_V) for p in front] == [
        (1, 5, 1), (5, 1, 1), (2, 2, 1.5)]


def test_write_tuning_gives_a_loadable_scenario(paper, tuned, tmp_path):
    content = write_tuning(tuned, tmp_path)
    scenario = load_scenario(tmp_path / "tuned.yaml")
    assert scenario.controller.ccpm.kv_per_s == pytest.approx(tuned.best.gains["kv_per_s"])
    assert scenario.controller.kp_per_s == pytest.approx(tuned.best.gains["kp_per_s"])
    assert json.loads((tmp_path / "tuning.json").read_text())["tuned"] == content["tuned"]
    report = (tmp_path / "report.md").read_text()
    assert "| default |" in report
    # The small search's integral limit does not bind in 1 s: it goes back.
    assert [r["gain"] for r in content["reverted"]] == [g for g, _ in tuned.reverted] == [
        "integral_limit_m_s"]
    assert content["searched"]["gains"] == tuned.searched.gains
    assert "| searched |" in report and "went back to their defaults" in report
    assert (tmp_path / "pareto.png").stat().st_size > 0


def test_cli_linearize_writes_the_analysis(tmp_path, capsys):
    assert main(["linearize", "--pose", "0.65,0.0,0.05", "--format", "mat", "--out",
                 str(tmp_path)]) == 0
    result = json.loads((tmp_path / "linear.json").read_text())
    import scipy.io

    matrices = scipy.io.loadmat(tmp_path / "linear.mat")
    np.testing.assert_array_equal(matrices["plant_A"], np.asarray(result["matrices"]["plant"]["A"]))
    assert not (tmp_path / "linear.npz").exists()
    assert sum(p[0] > 1e-6 for p in result["open_loop_poles_rad_s"]) == 2
    for variant in ("velocity", "velocity_force", "ccpm", "ccpm_force"):
        v = result["variants"][variant]
        assert v["stable"] and all(p[0] < 0 for p in v["closed_loop_poles_rad_s"])
        assert len(v["gain_margin_db"]) == len(v["phase_margin_deg"]) == len(v["bandwidth_hz"]) == 3
        assert all(math.isfinite(g) for g in v["gain_margin_db"])
    assert main(["linearize", "--pose", "0.65,0.0", "--out", str(tmp_path)]) == 2
    assert "--pose" in capsys.readouterr().err


def test_ccpm_search_coordinates_map_back_to_the_gains(paper):
    gains = tuning.gains_of(paper, "ccpm")
    x = tuning._to_search(gains, True)
    # K_p + K_v = 60, K_v / g = 2/3, K_iv = rho g^2 / 4 = 100.
    np.testing.assert_allclose(x[:3], [60.0, 2.0 / 3.0, 100.0 / 900.0], rtol=1e-12)
    back = tuning._to_gains(x, True)
    assert back.keys() == gains.keys()
    np.testing.assert_allclose(list(back.values()), list(gains.values()), rtol=1e-12)


def test_bounds_the_defaults_miss_fall_to_their_own_worst_margin(paper, tuned):
    """The CCPM's defaults miss 40 deg: the bound becomes their worst phase
    margin over the check's poses, recomputed here: the mid-points and each
    cylinder's full-gain point, found from finite differences of the
    inverse kinematics along the path."""
    from hpm.analysis.design.linear import loop_summary
    from hpm.analysis.design.plant_model import controller_model, rig_linear_model
    from hpm.plant.kinematics import inverse_kinematics
    from hpm.systems.trajectories import PaperTrajectory

    path, geometry = PaperTrajectory(1), paper.rig

    def rates(t, h=1e-6):
        ahead, behind = path.evaluate(np.array([t + h, t - h]))[0]
        return (inverse_kinematics(ahead, geometry) - inverse_kinematics(behind, geometry)) / (2 * h)

    grid = np.arange(1, 100) * 0.01
    shares = np.array([np.abs(d) / np.linalg.norm(d) for d in map(rates, grid)])
    times = {0.25, 0.75} | {float(grid[np.argmin(shares[:, i])]) for i in range(3)}
    margins = []
    for t in sorted(times):
        tangent = rates(t) / np.linalg.norm(rates(t))
        model = rig_linear_model(paper, path.evaluate(np.array([t]))[0][0])
        summary = loop_summary(model, controller_model(paper, ccpm=True,
                                                                     tangent=tangent))
        margins.append((min(summary["gain_margin_db"]), min(summary["phase_margin_deg"])))
    worst_gm, worst_pm = np.min(margins, axis=0)
    assert worst_pm < 40.0
    assert tuned.bounds.phase_margin_deg == pytest.approx(worst_pm, abs=1e-6)
    assert tuned.bounds.gain_margin_db == pytest.approx(min(6.0, worst_gm), abs=1e-6)
    assert "defaults' own worst" in tuned.bounds.reason
    assert tuned.best.feasible and tuned.default.feasible
    # Asked for absolute bounds, or with an unstable default, the asked ones stand.
    asked = tuning.TuneSettings(relative_margins=False)
    assert tuning.margin_bounds(asked, (3.0, 20.0, True)) == tuning.MarginBounds(6.0, 40.0)
    assert tuning.margin_bounds(tuning.TuneSettings(), (3.0, 20.0, False)) == tuning.MarginBounds(6.0, 40.0)
    assert tuning.margin_bounds(tuning.TuneSettings(), (8.0, 45.0, True)) == tuning.MarginBounds(6.0, 40.0)


class _Additive:
    """An objective whose every gain change has a known price: 10 minus the
    saving of each gain that differs from the defaults; with kp set back
    while kv is not, the candidate is infeasible (as a saturated run is)."""

    names = list(tuning.GAINS)
    saving = {"kp_per_s": 0.03, "kv_per_s": 0.06, "kiv_per_s2": 4.0, "integral_limit_m_s": 0.0}

    def __init__(self, default):
        self.default, self.evaluated = default, []

    def evaluate(self, gains):
        self.evaluated.append(dict(gains))
        changed = [n for n in self.names if gains[n] != self.default[n]]
        ev = tuning.GainEvaluation(dict(gains), 10.0, 50.0, True, simulated=True)
        ev.objective = 10.0 + sum(self.saving.values()) - sum(self.saving[n] for n in changed)
        ev.feasible = not ("kv_per_s" in changed and "kp_per_s" not in changed)
        return ev


def test_gain_changes_the_objective_does_not_pay_for_go_back():
    default = {"kp_per_s": 20.0, "kv_per_s": 40.0, "kiv_per_s2": 100.0, "integral_limit_m_s": 0.005}
    searched = {"kp_per_s": 11.0, "kv_per_s": 41.0, "kiv_per_s2": 0.5, "integral_limit_m_s": 0.018}
    objective = _Additive(default)
    best = objective.evaluate(searched)
    assert best.objective == pytest.approx(10.0)
    default_ev = tuning.GainEvaluation(dict(default), 10.0, 50.0, True, simulated=True)
    # 1 % of 10 allows 0.1: the limit (free) goes back first; kp alone is
    # infeasible, so kv (0.06) follows, then kp (0.03 more, 0.09 in all);
    # kiv (4.0) stays.
    tuned, steps = tuning.revert_unsupported(objective, default_ev, best, None, 0.01)
    assert [name for name, _ in steps] == ["integral_limit_m_s", "kv_per_s", "kp_per_s"]
    np.testing.assert_allclose([v for _, v in steps], [10.0, 10.06, 10.09], rtol=1e-12)
    assert tuned.gains == {**default, "kiv_per_s2": 0.5}
    # Half a per cent allows 0.05: only the limit goes back (kv costs 0.06).
    tuned, steps = tuning.revert_unsupported(_Additive(default), default_ev, best, None, 0.005)
    assert steps == [("integral_limit_m_s", pytest.approx(10.0))]
    assert tuned.gains == {**searched, "integral_limit_m_s": 0.005}


def test_a_tuning_reverts_what_its_plain_runs_do_not_pay_for(paper):
    """A short tuning of (d) on trajectory 2 whose search sets back three gains:
    every step's objective is that of a plain run of its gains, each step
    stays within the tolerance of the lowest met so far, and setting back
    the gain left costs more than the tolerance in a plain run too."""
    settings = tuning.TuneSettings(**SMALL)
    result = tuning.tune("ccpm_force", 2, paper, duration=1.0, settings=settings, held_out=[])

    def plain(gains):
        metrics = run_metrics(simulate("ccpm_force", 2, tuning.with_gains(paper, gains), 1.0))
        return np.mean(metrics["iae_mm_s"]) + metrics["contour_iae_mm_s"]

    default = result.default.gains
    assert result.searched is not result.best and len(result.reverted) >= 1
    gains, lowest = dict(result.searched.gains), result.searched.objective
    assert lowest == pytest.approx(plain(gains), rel=1e-12)
    for name, value in result.reverted:
        gains[name] = default[name]
        assert value == pytest.approx(plain(gains), rel=1e-12)
        assert value <= lowest * (1.0 + settings.revert_tolerance)
        lowest = min(lowest, value)
    assert result.best.gains == gains and result.best.feasible
    left = [name for name in gains if gains[name] != default[name]]
    assert left  # the defaults do not stand
    for name in left:
        assert plain({**gains, name: default[name]}) > lowest * (1.0 + settings.revert_tolerance)
    assert result.checked["tuned"]["phase_margin_deg"] >= result.bounds.phase_margin_deg
    # Asked not to, the tuning keeps the search's best.
    kept = tuning.tune("ccpm_force", 2, paper, duration=1.0, held_out=[],
                     settings=tuning.TuneSettings(**SMALL, revert_tolerance=0.0))
    assert kept.best.gains == result.searched.gains and kept.reverted == []


@pytest.fixture(scope="module")
def hexapod():
    return load_scenario("hexapod")


def test_a_hexapod_tuning_re_simulates_and_keeps_its_bounds_on_every_leg(hexapod, tmp_path):
    """The CCPM on the six-legged rig's heave: the tuned.yaml it writes, run
    as a plain simulation, gives the objective it reported; each leg's worst
    margin over the poses is reported and meets the bounds."""
    settings = tuning.TuneSettings(population=2, generations=0, margin_poses=2, check_poses=0,
                                   revert_tolerance=0.0, seed=7)
    result = tuning.tune("ccpm", "heave", hexapod, duration=1.0, settings=settings, held_out=[])
    assert result.best is not result.default and result.best.feasible
    write_tuning(result, tmp_path)
    tuned = load_scenario(tmp_path / "tuned.yaml")
    metrics = run_metrics(simulate("ccpm", resolve_path("heave", tuned), tuned, 1.0))
    assert len(metrics["iae_mm_s"]) == 6
    expected = np.mean(metrics["iae_mm_s"]) + metrics["contour_iae_mm_s"]
    assert result.best.objective == pytest.approx(expected, rel=1e-12)
    for label, checked in result.checked.items():
        for kind in ("gain_margin_db", "phase_margin_deg"):
            assert len(checked[f"{kind}_per_leg"]) == 6
            assert min(checked[f"{kind}_per_leg"]) == checked[kind]
    tuned_margins = result.checked["tuned"]
    assert tuned_margins["gain_margin_db"] >= result.bounds.gain_margin_db
    assert tuned_margins["phase_margin_deg"] >= result.bounds.phase_margin_deg
    assert "Each cylinder's worst margins" in (tmp_path / "report.md").read_text()


def test_the_ccpm_screen_leaves_out_where_the_path_stands_still(hexapod):
    """Heave's z = 0.05 sin(pi t) stands still at 0.5 s, the middle one of
    three equal stretches of 1 s: the contour error has no tangent there."""
    heave = resolve_path("heave", hexapod)
    screen = tuning.MarginScreen(hexapod, heave, 1.0, 3, ccpm=True)
    full_gain = tuning.full_gain_times(heave, hexapod.rig, 1.0, 0.01)
    assert screen.times == pytest.approx(sorted(full_gain + [1.0 / 6.0, 5.0 / 6.0]), abs=1e-12)
    velocity = tuning.MarginScreen(hexapod, heave, 1.0, 3, ccpm=False)
    assert velocity.times == pytest.approx([1.0 / 6.0, 0.5, 5.0 / 6.0], abs=1e-12)


def test_a_hexapod_tuning_holds_out_the_other_reference_motions(hexapod):
    heave = resolve_path("heave", hexapod)
    assert [p.name for p in tuning._held_out_paths(heave, None, hexapod)] == ["roll_yaw", "sway"]
