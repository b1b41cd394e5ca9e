"""The robust tuning: mean + 1 std over a sweep's samples, those of plain runs."""

import dataclasses as dc
import json

import numpy as np
import pytest

from hpm.analysis.design import tuning
from hpm.analysis.design.tuning_report import write_tuning
from hpm.analysis.cli.main import main
from hpm.analysis.run.metrics import run_metrics
from hpm.analysis.run.simulation import simulate
from hpm.analysis.execution.executors import ProcessExecutor
from hpm.analysis.sweep.spec import Parameter, load_sweep
from hpm.analysis.errors import SweepError
from hpm.plant.scenario import apply_overrides
from hpm.plant.scenario import load_scenario, scenario_from_document

SETTINGS = dict(population=2, generations=0, margin_poses=1, check_poses=1, seed=5)


@pytest.fixture(scope="module")
def paper():
    return load_scenario("paper")


@pytest.fixture(scope="module")
def spec():
    return load_sweep("monte_carlo").with_options(samples=4, duration_s=1.0)


# Its tunings run on two worker processes: never beside another test that starts some.
TWO_WORKERS = pytest.mark.xdist_group(name="both_cores")


@pytest.fixture(scope="module")
def tunings(paper, spec, tmp_path_factory):
    """The same tiny robust tuning twice, each written to its own folder."""
    out = []
    with ProcessExecutor(2) as executor:
        for k in range(2):
            result = tuning.tune("velocity", 1, paper, settings=tuning.TuneSettings(**SETTINGS),
                               robust=spec, executor=executor, held_out=[])
            folder = tmp_path_factory.mktemp(f"robust{k}")
            write_tuning(result, folder)
            out.append((result, folder))
    return out


def _plain_objectives(spec, gains):
    """Each sample's objective from a simulate() of its own, outside the sweep engine."""
    objectives = []
    for sample in range(spec.samples):
        values = {**spec.sample_values(sample), "controller.kp_per_s": gains["kp_per_s"]}
        document = apply_overrides(spec.scenario_document, values.items(), "test")
        scenario = scenario_from_document(document, "test", spec.scenario_name)
        metrics = run_metrics(simulate("velocity", 1, scenario, spec.duration_s))
        objectives.append(np.mean(metrics["iae_mm_s"]) + metrics["contour_iae_mm_s"])
    return np.array(objectives)


@TWO_WORKERS
def test_robust_objective_is_mean_plus_std_of_plain_runs(spec, tunings):
    result, _ = tunings[0]
    best = result.best
    assert best.feasible and best is not result.default
    for ev in (result.default, best):
        objectives = _plain_objectives(spec, ev.gains)
        expected = np.mean(objectives) + np.std(objectives, ddof=1)
        assert ev.objective == pytest.approx(expected, rel=1e-12, abs=0.0)
        np.testing.assert_allclose(ev.sample_objectives, objectives, rtol=1e-12, atol=0.0)
    assert best.objective <= min(ev.objective for ev in result.history if ev.feasible)


@TWO_WORKERS
def test_robust_tuning_is_reproducible_from_its_seed(tunings):
    (a, folder_a), (b, folder_b) = tunings
    assert (folder_a / "tuned.yaml").read_bytes() == (folder_b / "tuned.yaml").read_bytes()
    assert [ev.sample_objectives for ev in a.history] == [ev.sample_objectives for ev in b.history]
    report = (folder_a / "report.md").read_text()
    assert "mean + 1 standard deviation" in report and "nominal rig 'paper'" in report


def test_a_sweep_that_varies_a_tuned_gain_is_refused(spec):
    varied = dc.replace(spec, parameters=spec.parameters + (
        Parameter("controller.kp_per_s", "uniform", 20.0, low=10.0, high=30.0),))
    with pytest.raises(SweepError, match="controller.kp_per_s"):
        tuning.robust_spec(varied, "velocity", 1)
    # CCPM gains are the velocity tuning's business only when it tunes them.
    tuning.robust_spec(dc.replace(spec, parameters=spec.parameters + (
        Parameter("controller.ccpm.kv_per_s", "uniform", 40.0, low=10.0, high=60.0),)),
        "velocity", 1)


def test_cli_refuses_engine_options_without_robust(tmp_path, capsys):
    assert main(["tune", "--controller", "a", "--trajectory", "1", "--jobs", "2",
                 "--out", str(tmp_path / "t")]) == 2
    assert "--robust" in capsys.readouterr().err
    assert main(["tune", "--controller", "a", "--trajectory", "1", "--robust", "no_such_sweep",
                 "--out", str(tmp_path / "t")]) == 2
    assert "no_such_sweep" in capsys.readouterr().err
    assert not (tmp_path / "t").exists()


def test_cli_robust_tuning_writes_a_whole_tuning(tmp_path):
    out = tmp_path / "tuned"
    assert main(["tune", "--controller", "a", "--trajectory", "1", "--duration", "0.5",
                 "--population", "2", "--generations", "0", "--robust", "monte_carlo",
                 "--samples", "2", "--jobs", "1", "--check-poses", "1", "--out", str(out)]) == 0
    content = json.loads((out / "tuning.json").read_text())
    assert content["robust"]["samples"] == 2 and content["duration_s"] == 0.5
    assert len(content["tuned"]["sample_objectives"]) == 2
    tuned = load_scenario(out / "tuned.yaml")
    assert tuned.controller.kp_per_s == pytest.approx(content["tuned"]["gains"]["kp_per_s"])
