"""``hpm fit`` on the model itself: targets made by a synthetic rig with
three parameters changed, recovered within 5 %; bounds kept; a fit stopped
after a generation and resumed ends where an uninterrupted one does; the
fitted scenario runs the fitted values again. Short runs (1-1.5 s), short
calibration runs, small budgets."""

import dataclasses as dc
import json
import multiprocessing
import os
import pickle
import signal
import textwrap
import threading
import time

import numpy as np
import pytest
import yaml

from hpm.analysis.run.calibration import run_calibration
from hpm.analysis.cli.main import main
from hpm.analysis.fit.search import CHECKPOINT, EVALUATIONS, fit
from hpm.analysis.fit.evaluation import EvaluationStore, Evaluator
from hpm.analysis.fit.store import read_store
from hpm.analysis.fit.problem import FitProblem, FitSettings
from hpm.analysis.fit.report import fitted_yaml, write_fit
from hpm.analysis.run.metrics import iae_mm_s
from hpm.analysis.run.simulation import simulate
from hpm.analysis.fit.candidates import load_candidates
from hpm.analysis.fit.targets import load_targets
from hpm.diagrams.variants import build_controller
from hpm.plant.scenario import load_scenario
from hpm.systems.trajectories import PaperTrajectory

# Starts worker processes on both cores: never beside another test that does.
pytestmark = pytest.mark.xdist_group(name="both_cores")

CANDIDATES = """\
    name: synthetic
    scenario: paper
    controller:
      calibration: {duration_s: 0.15, window_start_s: 0.05}
      counterbalance_force_N: 352.5
    parameters:
      rig.support.counterbalance_force_N:
        {low: 360.0, high: 560.0, scale: linear, reason: a support force above the model's}
      rig.valve.k1_V_per_mm_s[1]:
        {low: 0.015, high: 0.025, scale: log, reason: the second valve's flow gain}
      simulation.duration_s:
        {low: 1.0, high: 1.5, scale: linear, step: 0.01, reason: whole samples of a short run}
"""
TRUTH = {"rig.support.counterbalance_force_N": 420.0, "rig.valve.k1_V_per_mm_s[1]": 0.021,
         "simulation.duration_s": 1.35}


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory, executor):
    """The candidates file and a targets file written from the synthetic rig's runs."""
    folder = tmp_path_factory.mktemp("synthetic")
    candidates_path = folder / "candidates.yaml"
    candidates_path.write_text(textwrap.dedent(CANDIDATES))
    candidates = load_candidates(candidates_path)
    paper = load_targets("paper_table3")
    problem = FitProblem(paper, candidates, "a:1,b:1,calibration")
    (truth,) = Evaluator(problem, executor)([TRUTH])
    assert not truth.failures
    doc = {"name": "synthetic",
           "iae": [{"trajectory": int(t), "controller": c, "cylinder": i + 1, "iae_mm_s": v}
                   for (c, t), values in sorted(truth.iae.items())
                   for i, v in enumerate(values)],
           "calibration": truth.constants}
    targets_path = folder / "targets.yaml"
    targets_path.write_text(yaml.safe_dump(doc))
    return candidates_path, targets_path, truth


@pytest.fixture(scope="module")
def run_length(synthetic):
    """Candidates of the synthetic rig but for its run length: one parameter
    the calibration does not depend on, so each fit calibrates once."""
    candidates_path, targets_path, _ = synthetic
    path = candidates_path.parent / "run_length.yaml"
    path.write_text(textwrap.dedent("""\
        scenario: paper
        set:
          rig.support.counterbalance_force_N: 420.0
          rig.valve.k1_V_per_mm_s[1]: 0.021
        controller:
          calibration: {duration_s: 0.15, window_start_s: 0.05}
          counterbalance_force_N: 352.5
        parameters:
          simulation.duration_s:
            {low: 1.0, high: 1.5, scale: linear, step: 0.01, reason: whole samples of a run}
        """))
    return path, targets_path


@pytest.fixture(scope="module")
def recovered(synthetic, executor, tmp_path_factory):
    candidates_path, targets_path, _ = synthetic
    problem = FitProblem(load_targets(targets_path), load_candidates(candidates_path), "all")
    out = tmp_path_factory.mktemp("recovered")
    settings = FitSettings(budget=30, seed=0, polish_share=0.6, analysis=False)
    return fit(problem, executor, settings, out=out), out


def test_the_fit_recovers_the_synthetic_rig(recovered):
    result, _ = recovered
    values = result.problem.values(result.best_unit)
    for key, truth in TRUTH.items():
        assert values[key] == pytest.approx(truth, rel=0.05), key
    assert result.objective < 1e-3
    # every residual small: 0.01 in log is 1 %
    assert np.max(np.abs(result.problem.residuals(result.best))) < 0.01


def test_bounds_are_respected(recovered):
    result, _ = recovered
    assert len(result.history) >= result.settings.budget - 5
    for p, column in zip(result.problem.parameters, np.array([h[2] for h in result.history]).T):
        assert np.all((column >= 0.0) & (column <= 1.0)), p.key
        assert all(p.low <= p.from_unit(u) <= p.high for u in column)
    # the search did move off its start within the bounds
    assert len({tuple(h[2]) for h in result.history}) > 20


def test_the_controller_is_derived_from_the_calibration_of_the_fitted_rig(recovered, synthetic):
    result, _ = recovered
    scenario = load_scenario("paper", result.problem.values(result.best_unit))
    calibration = run_calibration(scenario, duration=0.15, window_start=0.05)
    np.testing.assert_allclose(result.derived["controller.k1_V_per_mm_s"],
                               calibration.k1_V_per_mm_s, rtol=1e-12)
    np.testing.assert_allclose(result.derived["controller.k2_V_per_N"],
                               calibration.k2_V_per_N, rtol=1e-12)
    rig_support = result.problem.values(result.best_unit)["rig.support.counterbalance_force_N"]
    assert result.derived["controller.counterbalance_error_N"] == pytest.approx(
        352.5 - rig_support, abs=1e-9)


def test_fitted_yaml_reproduces_the_fitted_values(recovered, tmp_path):
    result, out = recovered
    summary = write_fit(result, out)
    text = (out / "fitted.yaml").read_text()
    assert text == fitted_yaml(result)
    assert "# fitted[1]: " in text and "# derived: eq. 30 calibration" in text
    assert "# derived: the authors' support model, 352.5 N" in text
    scenario = load_scenario(out / "fitted.yaml")
    assert scenario.simulation.duration_s == result.problem.values(
        result.best_unit)["simulation.duration_s"]
    log = simulate("velocity_force", 1, scenario)
    rows = {r["label"]: r for r in summary["targets_table"]}
    np.testing.assert_allclose(iae_mm_s(log), [rows[f"b1.{i}"]["model"] for i in (1, 2, 3)],
                               rtol=1e-12)
    report = (out / "report.md").read_text()
    assert "## Fitted parameters" in report and "## Targets" in report
    assert json.loads((out / "fit.json").read_text())["evaluations"] == result.evaluations


def test_the_search_reach_counts_what_the_searched_candidates_gave(recovered):
    """The reach, recomputed from the evaluations file by hand: every
    candidate's error on each fitted value, the count within 20 %, and the
    least objective among those (the optimum's, on a fit that reproduces
    every value)."""
    result, out = recovered
    problem = result.problem
    cache = Evaluator(problem, None, EvaluationStore(out / EVALUATIONS)).cached
    targets = [t for t in problem.fitted if t.kind == "iae"]
    evaluations = [cache(problem.values(h[2])) for h in result.history]
    reach = {r["label"]: r for r in result.reach}
    assert set(reach) == {t.label for t in targets}
    for t in targets:
        run, i = t.run, t.cylinder - 1
        errors = [ev.iae[run][i] / t.value - 1.0 for ev in evaluations if run in ev.iae]
        within = [problem.objective(ev) for ev in evaluations
                  if run in ev.iae and abs(ev.iae[run][i] / t.value - 1.0) <= 0.2]
        r = reach[t.label]
        assert (r["searched"], r["within"]) == (len(errors), len(within))
        assert r["min_error"] == pytest.approx(min(errors), rel=1e-12)
        assert r["max_error"] == pytest.approx(max(errors), rel=1e-12)
        assert r["best_objective_within"] == pytest.approx(min(within), rel=1e-12)
        assert r["best_objective_within"] == pytest.approx(result.objective, rel=1e-12)
        assert r["others_within_there"] == len(targets) - 1


class _Killed(KeyboardInterrupt):
    pass


# Three generations of four candidates of the run length, no polish.
THREE_GENERATIONS = FitSettings(budget=12, seed=3, popsize=4, polish_share=0.0, analysis=False)


@pytest.fixture(scope="module")
def run_length_problem(run_length):
    candidates_path, targets_path = run_length
    return FitProblem(load_targets(targets_path), load_candidates(candidates_path), "a:1")


@pytest.fixture(scope="module")
def three_generations(run_length_problem, executor, tmp_path_factory):
    """The fit of three generations, uninterrupted."""
    return fit(run_length_problem, executor, THREE_GENERATIONS,
               out=tmp_path_factory.mktemp("whole"))


def test_a_fit_resumed_after_a_kill_ends_where_an_uninterrupted_one_does(
        run_length_problem, three_generations, executor, tmp_path):
    problem, settings, whole = run_length_problem, THREE_GENERATIONS, three_generations

    def kill_after_first(phase, generation, evaluations, best):
        if generation == 1:
            raise _Killed

    with pytest.raises(_Killed):
        fit(problem, executor, settings, out=tmp_path / "cut", on_generation=kill_after_first)
    assert (tmp_path / "cut" / CHECKPOINT).exists()
    assert not (tmp_path / "cut" / "fitted.yaml").exists()
    rows, meta = read_store(tmp_path / "cut" / EVALUATIONS)
    kinds = [r["kind"] for r in rows]
    # one calibration, one run and one evaluation per candidate of a generation
    assert (kinds.count("calibration"), kinds.count("run"), kinds.count("evaluation")) == (1, 4, 4)
    assert meta["state"] == "searching"  # a store that does not look whole
    cut_wall = pickle.loads((tmp_path / "cut" / CHECKPOINT).read_bytes())["wall_s"]
    resumed = fit(problem, executor, settings, out=tmp_path / "cut", resume=True)
    assert resumed.wall_s > cut_wall > 0  # the killed session's time counts
    assert resumed.generations == whole.generations == 3  # 12 evaluations of 4
    np.testing.assert_array_equal(resumed.best_unit, whole.best_unit)
    assert resumed.objective == whole.objective
    assert [h[2] for h in resumed.history] == [h[2] for h in whole.history]
    # the first generation came from the checkpoint and the evaluations, not run again
    assert resumed.computed == whole.computed - 4


def test_a_fit_whose_worker_is_killed_mid_generation_ends_at_the_same_optimum(
        run_length_problem, three_generations, executor, tmp_path):
    """After the first generation, the first worker seen is SIGKILLed while it
    evaluates its candidate: the candidate runs again on a fresh worker, and
    the fit goes on as an undisturbed one does. Two generations: the search
    is seeded, so they are the first two of the three-generation fit's."""
    killed = []

    def kill_one():
        deadline = time.monotonic() + 120
        while not killed and time.monotonic() < deadline:
            for child in multiprocessing.active_children():  # the executor's workers
                os.kill(child.pid, signal.SIGKILL)
                killed.append(child.pid)
                break
            time.sleep(0.005)

    def arm(phase, generation, evaluations, best):
        if generation == 1:
            threading.Thread(target=kill_one, daemon=True).start()

    two = dc.replace(THREE_GENERATIONS, budget=8)
    result = fit(run_length_problem, executor, two, out=tmp_path, on_generation=arm)
    assert len(killed) == 1 and result.generations == 2
    undisturbed = three_generations.history[:8]
    assert [h[2:] for h in result.history] == [h[2:] for h in undisturbed]
    assert result.objective == min(h[3] for h in undisturbed)
    # the kill was no candidate's result: one run per candidate rig (two may share one)
    rigs = {tuple(sorted(run_length_problem.values(h[2]).items())) for h in undisturbed}
    assert result.computed == len(rigs)
    assert not any("worker" in (r.get("message") or "") for r in read_store(
        tmp_path / EVALUATIONS)[0])


def test_a_fit_killed_in_its_polish_resumes_to_the_same_optimum(run_length, executor, tmp_path):
    candidates_path, targets_path = run_length
    problem = FitProblem(load_targets(targets_path), load_candidates(candidates_path), "a:1")
    settings = FitSettings(budget=12, seed=3, popsize=4, polish_share=0.5, analysis=False)
    whole = fit(problem, executor, settings, out=tmp_path / "whole")

    def kill_in_polish(phase, generation, evaluations, best):
        if phase == "polish" and generation == 2:
            raise _Killed

    with pytest.raises(_Killed):
        fit(problem, executor, settings, out=tmp_path / "cut", on_generation=kill_in_polish)
    resumed = fit(problem, executor, settings, out=tmp_path / "cut", resume=True)
    assert any(h[0] == "polish" for h in whole.history)
    np.testing.assert_array_equal(resumed.best_unit, whole.best_unit)
    assert resumed.objective == whole.objective
    assert [h[2] for h in resumed.history] == [h[2] for h in whole.history]


def test_resume_refuses_another_fits_checkpoint(run_length, executor, tmp_path):
    from hpm.analysis.errors import FitError

    candidates_path, targets_path = run_length
    problem = FitProblem(load_targets(targets_path), load_candidates(candidates_path), "a:1")
    # a budget below one generation still runs one
    settings = FitSettings(budget=2, seed=0, popsize=4, polish_share=0.0, analysis=False)
    assert fit(problem, executor, settings, out=tmp_path).evaluations == 4
    with pytest.raises(FitError, match="made by another fit"):
        fit(problem, executor, FitSettings(budget=2, seed=1, popsize=4, polish_share=0.0,
                                           analysis=False), out=tmp_path, resume=True)


def test_the_command_line_fit_writes_a_report_and_a_runnable_scenario(run_length, tmp_path,
                                                                      capsys):
    one, targets_path = run_length
    out = tmp_path / "fit"
    assert main(["fit", "--targets", str(targets_path), "--candidates", str(one), "--fit-on",
                 "a:1", "--budget", "8", "--jobs", "2", "--progress", "--out", str(out)]) == 0
    captured = capsys.readouterr()
    # --progress: the fit's lines though stderr is no terminal, one line each
    lines = captured.err.splitlines()
    assert lines and all(line.startswith("fit: ") and "\r" not in line for line in lines), lines
    summary = json.loads((out / "fit.json").read_text())
    total = summary["evaluations"] + summary["analysis_evaluations"]
    # 8 in the search; at the optimum: the optimum and the start on all runs, the
    # Jacobian's centre and two points for the one parameter, the 7 profile points
    assert (summary["evaluations"], summary["analysis_evaluations"]) == (8, 2 + 3 + 7)
    members = (summary.get("ensemble") or {}).get("evaluations", 0)
    assert (f"; {total + members} evaluations (8 in the search, 12 at the optimum, {members} in "
            "the ensemble)" in captured.out and "wrote" in captured.out)
    for name in ("fitted.yaml", "report.md", "fit.json", "bars.png", "parameters.png",
                 "singular_values.png", "profile.png"):
        assert (out / name).stat().st_size > 0, name
    # one parameter, three residuals: one singular value, nothing left undetermined
    ident = summary["identifiability"]
    assert len(ident["singular_values"]) == 1 and ident["null"] == []
    # eight evaluations move the run length from its start towards the synthetic 1.35 s
    assert abs(summary["parameters"][0]["value"] - 1.35) < abs(1.0 - 1.35)
    start = sum(np.log(r["start"] / r["measured"]) ** 2 for r in summary["targets_table"]
                if r["fitted"])
    assert summary["objective"] < start
    held = [r for r in summary["targets_table"] if not r["fitted"]]
    assert {r["label"] for r in held} >= {"b1.1", "k1.2"}
    assert "Identifiability" in (out / "report.md").read_text()


def test_the_controllers_support_model_shifts_the_computed_force():
    """controller.counterbalance_error_N: the inverse dynamics' counterbalance
    is the rig's plus the error; with the legs vertical (trajectory 1 at
    t = 0: z = 0.6 m, no tilt) each cylinder's computed force drops by a
    third of it."""
    base = load_scenario("paper", {"simulation.duration_s": 0.1})
    off = load_scenario("paper", {"simulation.duration_s": 0.1,
                                  "controller.counterbalance_error_N": 60.0})
    forces = [build_controller("velocity_force", PaperTrajectory(1), s, duration=0.1)
              .block("inverse_dynamics").table("computed_force")[0] for s in (base, off)]
    np.testing.assert_allclose(forces[0] - forces[1], [20.0, 20.0, 20.0], atol=1e-9)


def test_fit_progress_on_a_terminal_every_30_s_through_every_phase(run_length, tmp_path):
    """``hpm fit --budget 2`` on a pseudo-terminal: a line at least every 30 s
    from start to end (the first within 30 s of the command starting, Drake's
    import included), the phases named, the count reaching the whole plan."""
    import os
    import pty
    import re
    import select
    import subprocess
    import sys
    import time

    one, targets_path = run_length
    master, slave = pty.openpty()
    start = time.monotonic()
    proc = subprocess.Popen([sys.executable, "-m", "hpm.analysis.cli.main", "fit", "--targets",
                             str(targets_path), "--candidates", str(one), "--fit-on", "a:1",
                             "--budget", "2", "--jobs", "1", "--out", str(tmp_path / "fit")],
                            stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=slave,
                            start_new_session=True)
    os.close(slave)
    lines, buffer = [], b""
    try:
        while True:
            ready, _, _ = select.select([master], [], [], 1.0)
            if ready:
                try:
                    chunk = os.read(master, 4096)
                except OSError:  # the terminal's other side closed: the command ended
                    break
                if not chunk:
                    break
                buffer += chunk
                *done, buffer = buffer.split(b"\n")
                lines += [(time.monotonic() - start, d.decode().strip()) for d in done]
            elif proc.poll() is not None:
                break
            assert time.monotonic() - start < 400, lines
        proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, 9)
        os.close(master)
    end = time.monotonic() - start
    assert proc.returncode == 0, lines
    progress = [(t, text) for t, text in lines if text.startswith("fit: ")]
    times = [0.0] + [t for t, _ in progress] + [end]
    assert max(np.diff(times)) <= 30.0, (np.diff(times), progress)
    phases = " ".join(text for _, text in progress)
    for phase in ("CMA-ES generation 1", "the optimum and the start on every run",
                  "identifiability: the Jacobian", "identifiability: the profile", "done"):
        assert phase in phases, (phase, progress)
    # budget 2 runs one generation of 4; the analysis at the optimum adds 12
    assert re.search(r"fit: done, 16/16 evaluations", progress[-1][1]), progress
    assert any("left" in text for _, text in progress)
