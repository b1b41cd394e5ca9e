"""Identification from measured logs, on a synthetic rig: three candidate
parameters moved from the paper's rig, velocity control (a) on both
trajectories for 2 s, stroke noise of 0.05 mm in the loop, the reduced
plant. Fitted on the (a) logs' samples; the (b) logs are held out. The
determined parameters must come back within 5 %, the (b) logs' IAE within
10 % and inside their 90 % intervals. Bad log files are refused in one line
naming the file and the column or field."""

import math
import textwrap

import numpy as np
import pytest
import yaml

from hpm.analysis.errors import TargetsError
from hpm.analysis.fit.candidates import load_candidates
from hpm.analysis.fit.logs import noisy_iae, noisy_iae_sd, reading_iae
from hpm.analysis.fit.problem import FitProblem, FitSettings
from hpm.analysis.fit.report import write_fit
from hpm.analysis.fit.search import fit
from hpm.analysis.fit.synthetic import write_synthetic_logs
from hpm.analysis.fit.targets import load_targets

pytestmark = pytest.mark.xdist_group(name="both_cores")

CANDIDATES = """\
    name: synthetic_logs
    scenario: paper
    set:
      simulation.plant: !ReducedPlant {}
    controller:
      calibration: {duration_s: 0.15, window_start_s: 0.05}
      counterbalance_force_N: 352.5
    parameters:
      rig.support.counterbalance_force_N:
        {low: 300.0, high: 560.0, scale: linear, reason: a support force about the model's}
      rig.valve.k1_V_per_mm_s[0]:
        {low: 0.0103, high: 0.0412, scale: log, reason: the first valve's velocity constant}
      rig.friction.viscous_N_s_per_m[1]:
        {low: 0.0, high: 300.0, scale: linear, reason: the second cylinder's seal friction}
"""
TRUTH = {"rig.support.counterbalance_force_N": 430.0, "rig.valve.k1_V_per_mm_s[0]": 0.025,
         "rig.friction.viscous_N_s_per_m[1]": 120.0}
RUNS = [("a", 1), ("a", 2), ("b", 1), ("b", 2)]
NOISE_MM = 0.05
DURATION_S = 2.0


@pytest.fixture(scope="module")
def logs(tmp_path_factory, executor):
    folder = tmp_path_factory.mktemp("logs")
    (folder / "candidates.yaml").write_text(textwrap.dedent(CANDIDATES))
    candidates = load_candidates(folder / "candidates.yaml")
    targets = write_synthetic_logs(candidates, TRUTH, RUNS, DURATION_S, NOISE_MM, folder,
                                   executor=executor, seed=11, ensemble=30)
    return folder, targets


@pytest.fixture(scope="module")
def fitted(logs, executor):
    folder, targets = logs
    problem = FitProblem(load_targets(targets), load_candidates(folder / "candidates.yaml"), "a")
    settings = FitSettings(budget=24, seed=0, ensemble=30, chain_steps=600, recheck=1)
    result = fit(problem, executor, settings, out=folder / "fit")
    return result, write_fit(result, folder / "fit"), folder


def test_the_synthetic_logs_are_a_rigs_logs(logs):
    """Each log holds a rig computer's columns at the sample period, from
    t = 0 to the run length, its header naming rig, controller and
    trajectory; the held-out (b) errors are well above the noise's floor."""
    folder, path = logs
    targets = load_targets(path)
    assert [log.label for log in targets.logs] == ["a1", "a2", "b1", "b2"]
    text = (folder / "logs" / "a_1.csv").read_text().splitlines()
    assert text[:3] == ["# rig: paper", "# controller: a", "# trajectory: 1"]
    for log in targets.logs:
        assert len(log.t) == round(DURATION_S / 0.01) + 1
        assert np.allclose(np.diff(log.t), 0.01, atol=1e-9) and log.t[0] == 0.0
        # the IAE noise alone gives: E|n| per sample, N samples
        floor = NOISE_MM * math.sqrt(2 / math.pi) * (len(log.t) - 2) * 0.01
        assert np.all(log.iae_mm_s() >= 5 * floor), (log.label, log.iae_mm_s(), floor)


def test_the_fit_recovers_the_determined_parameters(fitted):
    result, summary, _ = fitted
    ident = summary["identifiability"]
    assert ident["determined"], ident["determined_share"]
    fitted_values = {p["key"]: p["value"] for p in summary["parameters"]}
    for key in ident["determined"]:
        assert abs(fitted_values[key] / TRUTH[key] - 1) < 0.05, (key, fitted_values[key])
    undetermined = set(TRUTH) - set(ident["determined"])
    report = (fitted[2] / "fit" / "report.md").read_text()
    assert "Determined (the linearised posterior sd" in report
    for key in undetermined:
        assert f"`{key}`" in report.split("; not determined: ")[1]
    # the model matches the logs to their noise (in-loop noise adds a little)
    for row in summary["logs"]:
        assert all(0.8 < z < 1.4 for z in row["rms_reading_sd"]), row
        assert row["ref_error_mm"] < 1e-3


def test_the_held_out_logs_iae_is_predicted_inside_its_interval(fitted):
    result, summary, _ = fitted
    predictions = {r["label"]: r for r in summary["predictions_table"]}
    held = [label for label in predictions if label.startswith("b") and "/" not in label]
    assert len(held) == 6
    for label in held:
        r = predictions[label]
        assert abs(r["value"] / r["measured"] - 1) <= 0.10, r
        assert r["predictive_low"] <= r["measured"] <= r["predictive_high"], r
        assert r["inside"] is True
    assert summary["ensemble"]["effective_size"] >= 5, summary["ensemble"]
    # the residual figure is drawn
    assert (fitted[2] / "fit" / "log_residuals.png").stat().st_size > 10_000


def test_a_log_fits_folder_holds_only_what_a_fit_writes(fitted):
    """`hpm fit --resume` accepts a folder of a fit's own files only."""
    from hpm.analysis.fit.report import FIT_FILES

    names = {p.name for p in (fitted[2] / "fit").iterdir()}
    assert "log_residuals.png" in names and names <= set(FIT_FILES), names - set(FIT_FILES)


def test_noisy_iae_is_the_mean_over_noise_draws():
    """The expected IAE of noisy readings (closed form) against 4000 draws."""
    rng = np.random.default_rng(3)
    t = np.arange(0, 1.01, 0.01)
    ref = np.column_stack([0.6 + 0.01 * np.sin(3 * t), 0.6 + 0.0 * t])
    reading = ref + np.column_stack([2e-4 * np.cos(5 * t), 1e-5 * np.sin(7 * t)])
    sd = 5e-5
    draws = np.array([reading_iae(ref, reading + sd * rng.standard_normal(reading.shape), 0.01)
                      for _ in range(4000)])
    expected = noisy_iae(ref, reading, 0.01, sd)
    spread = noisy_iae_sd(ref, reading, 0.01, sd)
    assert np.allclose(draws.mean(axis=0), expected, rtol=0, atol=4 * spread / math.sqrt(4000))
    assert np.allclose(draws.std(axis=0), spread, rtol=0.06)
    # far above the noise the expectation is the noise-free IAE
    assert math.isclose(noisy_iae(ref, reading, 0.01, 1e-9)[0],
                        reading_iae(ref, reading, 0.01)[0], rel_tol=1e-9)


def _targets(folder, log_file, **entry):
    doc = {"name": "bad", "logs": {"noise": {"stroke_mm": 0.05},
                                   "runs": [{"file": log_file, **entry}]}}
    path = folder / "targets.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def _rewrite(source, target, edit):
    lines = source.read_text().splitlines()
    target.write_text("\n".join(edit(lines)) + "\n")


def _head(lines):
    """The header line's index (after the '# key: value' lines)."""
    return next(k for k, line in enumerate(lines) if not line.startswith("#"))


def _bad_cases():
    def column(name):
        def edit(lines):
            h = _head(lines)
            k = lines[h].split(",").index(name)
            return lines[:h] + [",".join(c for j, c in enumerate(row.split(",")) if j != k)
                                for row in lines[h:]]
        return edit

    def value(row, name, text):
        def edit(lines):
            h = _head(lines)
            k = lines[h].split(",").index(name)
            cells = lines[h + row].split(",")
            cells[k] = text
            return lines[:h + row] + [",".join(cells)] + lines[h + 1 + row:]
        return edit

    def every_other(lines):
        h = _head(lines)
        return lines[:h + 1] + lines[h + 1::2]

    def header(key, text):
        return lambda lines: [f"# {key}: {text}" if line.startswith(f"# {key}:") else line
                              for line in lines]

    return [
        ("missing column", column("l2_meas_m"), "column l2_meas_m", "missing"),
        ("non-finite value", value(5, "l1_meas_m", "nan"), "column l1_meas_m, row 5",
         "finite"),
        ("non-finite time", value(2, "t_s", "inf"), "column t_s, row 2", "finite"),
        ("wrong sample period", every_other, "column t_s", "wrong sample period"),
        ("unknown rig", header("rig", "no_such_rig"), "rig", "no such rig"),
        ("unknown controller", header("controller", "pid"), "controller",
         "unknown controller"),
        ("unknown trajectory", header("trajectory", "7"), "trajectory", "unknown trajectory"),
        ("a word for a number", value(3, "l1_ref_m", "abc"), "row 3, l1_ref_m",
         "must be a number"),
    ]


@pytest.mark.parametrize("case", _bad_cases(), ids=lambda c: c[0])
def test_a_bad_log_file_gets_one_line_naming_file_and_column(logs, tmp_path, case):
    name, edit, field, words = case
    folder, _ = logs
    bad = tmp_path / "bad.csv"
    _rewrite(folder / "logs" / "a_1.csv", bad, edit)
    with pytest.raises(TargetsError) as err:
        load_targets(_targets(tmp_path, "bad.csv"))
    message = str(err.value)
    assert "\n" not in message and str(bad) in message, message
    assert field in message and words in message, message


def test_a_log_without_a_header_or_file_is_refused(logs, tmp_path):
    folder, _ = logs
    plain = tmp_path / "plain.csv"
    _rewrite(folder / "logs" / "a_1.csv", plain, lambda lines: lines[_head(lines):])
    with pytest.raises(TargetsError, match=r"plain.csv: field 'header '# rig'' = None: missing"):
        load_targets(_targets(tmp_path, "plain.csv"))
    # the entry may name what the header does not
    targets = load_targets(_targets(tmp_path, "plain.csv", rig="paper", controller="a",
                                    trajectory=1))
    assert targets.logs[0].label == "a1"
    with pytest.raises(TargetsError, match="no such log file"):
        load_targets(_targets(tmp_path, "absent.csv"))


def test_a_log_of_another_rig_or_with_the_run_length_fitted_is_refused(logs, tmp_path):
    folder, path = logs
    _rewrite(folder / "logs" / "a_1.csv", tmp_path / "a.csv",
             lambda lines: ["# rig: realistic"] + lines[1:])
    other = load_targets(_targets(tmp_path, "a.csv"))
    with pytest.raises(TargetsError, match="field 'rig' = 'realistic'"):
        FitProblem(other, load_candidates(folder / "candidates.yaml"), "all")
    candidates = textwrap.dedent(CANDIDATES) + textwrap.indent(
        "simulation.duration_s: {low: 1.0, high: 3.0, scale: linear, step: 0.01, "
        "reason: the length of the runs}\n", "  ")
    (tmp_path / "candidates.yaml").write_text(candidates)
    with pytest.raises(TargetsError, match="a log sets the run.s length and sampling"):
        FitProblem(load_targets(path), load_candidates(tmp_path / "candidates.yaml"), "a")


def test_a_run_folders_log_is_a_target(tmp_path):
    """``hpm simulate``'s run folder: its metrics.json names the run."""
    from hpm.analysis.run.folder import write_run
    from hpm.analysis.run.simulation import simulate
    from hpm.plant.scenario import load_scenario

    log = simulate("a", 2, load_scenario("paper"), 0.3)
    write_run(log, tmp_path / "run")
    targets = load_targets(_targets(tmp_path, "run/log.csv"))
    (measured,) = targets.logs
    assert (measured.label, measured.rig, len(measured.t)) == ("a2", "paper", 31)
    iae = {t.cylinder: t.value for t in targets.values}
    assert np.allclose([iae[1], iae[2], iae[3]], reading_iae(
        log.per_leg("l{i}_ref_m"), log.per_leg("l{i}_meas_m"), 0.01))


HEXAPOD = """\
    name: hexapod_logs
    scenario: hexapod
    set:
      simulation.plant: !ReducedPlant {}
    controller:
      calibration: {duration_s: 0.15, window_start_s: 0.05}
    parameters:
      rig.valve.rated_flow_l_min:
        {low: 20.0, high: 80.0, scale: log, reason: the valves' rated flow at 70 bar}
      rig.friction.viscous_N_s_per_m[3]:
        {low: 0.0, high: 3000.0, scale: linear, reason: the fourth leg's seal friction}
"""


def test_the_hexapods_logs_on_a_motion_are_targets(tmp_path, executor):
    """Six legs, a motion for a trajectory, no support: the truth's model
    misses its own noisy logs by the noise (in-loop noise adds a little),
    the start by far more; every leg's IAE is a target."""
    from hpm.analysis.fit.evaluation import Evaluator

    (tmp_path / "candidates.yaml").write_text(textwrap.dedent(HEXAPOD))
    candidates = load_candidates(tmp_path / "candidates.yaml")
    truth = {"rig.valve.rated_flow_l_min": 32.0, "rig.friction.viscous_N_s_per_m[3]": 800.0}
    path = write_synthetic_logs(candidates, truth, [("a", "heave"), ("b", "heave")], 1.0,
                                NOISE_MM, tmp_path, executor=executor, seed=3)
    targets = load_targets(path)
    assert [(log.label, log.legs) for log in targets.logs] == [("aheave", 6), ("bheave", 6)]
    assert len(targets.values) == 12
    problem = FitProblem(targets, candidates, "a")
    at_truth, at_start = Evaluator(problem, executor)(
        [truth, {p.key: p.start for p in candidates.parameters}])
    samples = problem.sample_residuals
    assert samples == 6 * 100
    rms = math.sqrt(problem.objective(at_truth) / samples) / targets.log_sd
    assert 0.9 < rms < 1.3, rms
    assert problem.objective(at_start) > 3 * problem.objective(at_truth)


def test_the_shipped_example_is_what_its_recipe_makes(tmp_path, executor):
    """targets/example_logs.yaml loads by name and fits with the shipped
    candidates_logs; its first log is the recipe's rig (made on the
    MultibodyPlant) within 5 um, made again here on the reduced plant."""
    import runpy

    from hpm.analysis.fit.reading import TARGETS_DIR

    targets = load_targets("example_logs")
    assert [(log.label, len(log.t), log.legs) for log in targets.logs] == [
        ("a1", 1001, 3), ("a2", 1001, 3), ("b1", 1001, 3), ("b2", 1001, 3)]
    problem = FitProblem(targets, load_candidates("candidates_logs"), "a")
    assert problem.sample_residuals == 2 * 1000 * 3
    example = runpy.run_path(str(TARGETS_DIR.parent / "examples" / "example_logs.py"))
    recipe = example["recipe"]()
    assert set(recipe["truth"]) == set(problem.names)
    recipe.update(runs=recipe["runs"][:1], plant="ReducedPlant")
    again = load_targets(example["write"](tmp_path, executor, recipe, ensemble=0))
    shipped, made = targets.logs[0], again.logs[0]
    assert np.array_equal(shipped.ref, made.ref)
    assert np.max(np.abs(shipped.reading - made.reading)) < 5e-6


def test_the_commands_are_residuals_when_their_noise_is_given(logs, tmp_path, executor):
    """With ``noise.command_V`` each log's commands are residuals too: twice
    the samples; at the truth the commands' residuals are of the size the
    readings' noise gives them through the controller (K_p k1 0.05 mm, about
    0.02 V), far from what another rig's are (1.25 and 102 sds here)."""
    from hpm.analysis.fit.evaluation import Evaluator

    folder, path = logs
    doc = yaml.safe_load(path.read_text())
    doc["logs"]["noise"]["command_V"] = 0.02
    doc["logs"]["runs"] = [{"file": str(folder / r["file"])} for r in doc["logs"]["runs"]]
    (tmp_path / "targets.yaml").write_text(yaml.safe_dump(doc))
    candidates = load_candidates(folder / "candidates.yaml")
    plain = FitProblem(load_targets(path), candidates, "a")
    both = FitProblem(load_targets(tmp_path / "targets.yaml"), candidates, "a")
    assert both.sample_residuals == 2 * plain.sample_residuals
    other = dict(TRUTH, **{"rig.valve.k1_V_per_mm_s[0]": 0.03})
    at_truth, at_other = Evaluator(both, executor)([TRUTH, other])

    def command_rms(ev):
        """Each log's block is its readings' residuals, then its commands'."""
        r, parts, at = both.residuals(ev) / both.targets.log_sd, [], 0
        for log in both.fitted_logs:
            n = log.residual_count
            parts.append(r[at + n // 2:at + n])
            at += n
        return float(np.sqrt(np.mean(np.concatenate(parts) ** 2)))

    assert 0.5 < command_rms(at_truth) < 2.0, command_rms(at_truth)
    assert command_rms(at_other) > 10 * command_rms(at_truth)


def test_a_log_whose_times_lag_a_hair_runs_its_whole_length(logs, tmp_path, executor):
    """Times 3e-7 s short of k T (float32 clocks, rounded digits) are the rig's
    samples: the model runs the log's rows, so the truth scores at its noise;
    a clock that drifts past 1e-6 s is refused at its row."""
    from hpm.analysis.fit.evaluation import Evaluator

    folder, _ = logs

    def shifted(lines, by):
        h = _head(lines)
        out = lines[:h + 1]
        for k, line in enumerate(lines[h + 1:]):
            t, rest = line.split(",", 1)
            out.append(f"{k * 0.01 + by(k):.9f},{rest}")
        return out

    _rewrite(folder / "logs" / "a_1.csv", tmp_path / "short.csv",
             lambda lines: shifted(lines, lambda k: -3e-7 if k else 0.0))
    targets = load_targets(_targets(tmp_path, "short.csv"))
    problem = FitProblem(targets, load_candidates(folder / "candidates.yaml"), "all")
    (truth,) = Evaluator(problem, executor)([TRUTH])
    assert not truth.failures
    rms = math.sqrt(problem.objective(truth) / problem.sample_residuals) / targets.log_sd
    assert 0.8 < rms < 1.4, rms
    _rewrite(folder / "logs" / "a_1.csv", tmp_path / "drift.csv",
             lambda lines: shifted(lines, lambda k: 2e-8 * k))
    with pytest.raises(TargetsError, match=r"drift.csv: field 'column t_s, row 5[12]'"):
        load_targets(_targets(tmp_path, "drift.csv"))


def test_a_failed_log_run_scores_worse_than_any_rig_that_runs(logs, executor):
    """A run that fails (here: the calibration of a rig outside the box is
    no failure, so a rig whose trajectory cannot start is used) weighs more
    than the worst rig inside the candidates' bounds."""
    from hpm.analysis.fit.evaluation import CandidateEvaluation, Evaluator

    folder, path = logs
    problem = FitProblem(load_targets(path), load_candidates(folder / "candidates.yaml"), "a")
    corners = [{p.key: (p.low if k & (1 << j) else p.high) for j, p in
                enumerate(problem.parameters)} for k in range(8)]
    worst = max(problem.objective(ev) for ev in Evaluator(problem, executor)(corners))
    failed = CandidateEvaluation(dict(TRUTH), failures={log.run: "error" for log in
                                                       problem.fitted_logs})
    assert problem.objective(failed) > 10 * worst


def test_logs_with_like_named_paths_keep_their_own(tmp_path):
    """Two logs' waypoint files of one name are two trajectories."""
    for name, z in (("x", 0.62), ("y", 0.58)):
        (tmp_path / name).mkdir()
        (tmp_path / name / "path.yaml").write_text(yaml.safe_dump({"waypoints": [
            {"t_s": 0.0, "z_m": 0.6, "alpha_rad": 0.0, "beta_rad": 0.0},
            {"t_s": 1.0, "z_m": z, "alpha_rad": 0.0, "beta_rad": 0.0}]}))
    rows = ["t_s,l1_ref_m,l2_ref_m,l3_ref_m,l1_meas_m,l2_meas_m,l3_meas_m"]
    rows += [f"{k * 0.01:.2f},0.6,0.6,0.6,0.6,0.6,0.6" for k in range(5)]
    for name, controller in (("x", "a"), ("y", "b")):
        (tmp_path / name / "log.csv").write_text(
            f"# rig: paper\n# controller: {controller}\n# trajectory: path.yaml\n"
            + "\n".join(rows) + "\n")
    doc = {"logs": {"noise": {"stroke_mm": 0.05},
                    "runs": [{"file": "x/log.csv"}, {"file": "y/log.csv"}]}}
    (tmp_path / "t.yaml").write_text(yaml.safe_dump(doc))
    targets = load_targets(tmp_path / "t.yaml")
    import pickle

    from hpm.systems.trajectories import load_waypoints

    labels = [log.trajectory for log in targets.logs]
    assert labels[0] != labels[1] and len(targets.trajectories) == 2
    for label, name in zip(labels, "xy"):
        assert pickle.dumps(targets.trajectories[label]) == pickle.dumps(
            load_waypoints(tmp_path / name / "path.yaml"))


def test_a_log_and_candidates_that_disagree_on_sampling_are_refused(logs, tmp_path):
    folder, path = logs
    text = textwrap.dedent(CANDIDATES).replace(
        "  simulation.plant: !ReducedPlant {}\n",
        "  simulation.plant: !ReducedPlant {}\n  rig.sensors.sample_period_s: 0.005\n"
        "  controller.sample_period_s: 0.005\n")
    (tmp_path / "candidates.yaml").write_text(text)
    with pytest.raises(TargetsError, match=r"rig.sensors.sample_period_s' = 0.005: the logs "
                                           r"are sampled every 0.01 s"):
        FitProblem(load_targets(path), load_candidates(tmp_path / "candidates.yaml"), "a")


def test_a_log_may_name_its_rig_by_a_file_beside_it(logs, tmp_path):
    from hpm import data_path

    folder, _ = logs
    (tmp_path / "my_rig.yaml").write_text((data_path("scenarios") / "paper.yaml").read_text())
    _rewrite(folder / "logs" / "a_1.csv", tmp_path / "a.csv",
             lambda lines: ["# rig: my_rig.yaml"] + lines[1:])
    (measured,) = load_targets(_targets(tmp_path, "a.csv")).logs
    assert measured.rig == "paper"  # the scenario's own name, as candidates name theirs
    (tmp_path / "my_rig.yaml").unlink()
    with pytest.raises(TargetsError, match="a.csv: field 'rig' = 'my_rig.yaml': no such rig"):
        load_targets(_targets(tmp_path, "a.csv"))


@pytest.mark.parametrize("edit, field, words", [
    (lambda lines: lines[:_head(lines)] + [lines[_head(lines)] + ",l1_meas_m"]
     + [row + ",0.6" for row in lines[_head(lines) + 1:]], "column l1_meas_m", "each column once"),
    (lambda lines: ["# rig: paper"] + lines, "line 2", "a second time"),
], ids=["repeated column", "repeated header key"])
def test_a_log_that_says_a_thing_twice_is_refused(logs, tmp_path, edit, field, words):
    folder, _ = logs
    _rewrite(folder / "logs" / "a_1.csv", tmp_path / "twice.csv", edit)
    with pytest.raises(TargetsError) as err:
        load_targets(_targets(tmp_path, "twice.csv"))
    assert field in str(err.value) and words in str(err.value), str(err.value)
