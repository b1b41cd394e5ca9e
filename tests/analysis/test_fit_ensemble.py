"""A fit's ensemble, its store and its readings, on a synthetic rig: three
candidate parameters moved from the paper's rig, a 7 Hz stroke filter (so
the readings lag the true stroke), runs of 1-1.5 s, short calibration runs,
the reduced plant (it matches the MultibodyPlant's IAE within 6e-5 relative
on the stored runs; here it makes each evaluation about ten times cheaper).

Fitted on velocity control (a) on both trajectories; computed force (b) and
the duration-free ratios are held out. The ensemble's 90 % intervals must
hold the synthetic rig's true values, its members must run again to their
stored values, the report's tables must follow from ``evaluations.parquet``
alone, and Dask must give the same ensemble as local processes."""

import json
import math
import textwrap

import numpy as np
import pandas as pd
import pytest
import yaml

from hpm.analysis.execution.executors import open_executor
from hpm.analysis.fit.candidates import load_candidates
from hpm.analysis.fit.evaluation import Evaluator, derived_values
from hpm.analysis.fit.problem import FitProblem, FitSettings
from hpm.analysis.fit.report import write_fit
from hpm.analysis.fit.search import EVALUATIONS, build_ensemble, fit
from hpm.analysis.fit.store import EvaluationStore, read_store
from hpm.analysis.fit.tables import store_tables
from hpm.analysis.fit.targets import load_targets
from hpm.analysis.errors import FitError, TargetsError
from hpm.analysis.run.calibration import run_calibration
from hpm.analysis.run.metrics import iae_mm_s
from hpm.analysis.run.simulation import simulate
from hpm.plant.scenario import apply_overrides, scenario_from_document
from hpm.systems.trajectories import PaperTrajectory

pytestmark = pytest.mark.xdist_group(name="both_cores")

CANDIDATES = """\
    name: synthetic_filtered
    scenario: paper
    set:
      simulation.plant: !ReducedPlant {}
      rig.sensors.filter_hz: 7.0
    controller:
      calibration: {duration_s: 0.15, window_start_s: 0.05}
      counterbalance_force_N: 352.5
    parameters:
      rig.support.counterbalance_force_N:
        {low: 360.0, high: 560.0, scale: linear, reason: a support force above the model's}
      rig.valve.k2_V_per_N[0]:
        {low: 0.03, high: 0.07, scale: log, reason: the first valve's force constant}
      simulation.duration_s:
        {low: 1.0, high: 1.5, scale: linear, step: 0.01, reason: whole samples of a short run}
"""
TRUTH = {"rig.support.counterbalance_force_N": 430.0, "rig.valve.k2_V_per_N[0]": 0.052,
         "simulation.duration_s": 1.27}
SETTINGS = FitSettings(budget=30, seed=0, polish_share=0.5, ensemble=40, chain_steps=600,
                       recheck=2)


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory, executor):
    folder = tmp_path_factory.mktemp("ensemble")
    (folder / "candidates.yaml").write_text(textwrap.dedent(CANDIDATES))
    candidates = load_candidates(folder / "candidates.yaml")
    problem = FitProblem(load_targets("paper_table3"), candidates, "a:1,a:2,b:1,b:2")
    (truth,) = Evaluator(problem, executor)([TRUTH])
    assert not truth.failures
    doc = {"name": "synthetic", "measurement_error": {"log_sd": 0.1, "ensemble": 40},
           "iae": [{"trajectory": int(t), "controller": c, "cylinder": i + 1, "iae_mm_s": v}
                   for (c, t), values in sorted(truth.iae.items())
                   for i, v in enumerate(values)]}
    (folder / "targets.yaml").write_text(yaml.safe_dump(doc))
    return folder, truth


@pytest.fixture(scope="module")
def fitted(synthetic, executor):
    folder, truth = synthetic
    problem = FitProblem(load_targets(folder / "targets.yaml"),
                         load_candidates(folder / "candidates.yaml"), "a")
    out = folder / "fit"
    result = fit(problem, executor, SETTINGS, out=out)
    summary = write_fit(result, out)
    return result, summary, out, truth


def test_the_readings_lag_the_true_stroke_and_the_fit_scores_the_readings(fitted):
    """With a 7 Hz filter the IAE on the readings differs from that on the
    true stroke; the targets (written from the readings) are matched on the
    readings."""
    result, summary, _, truth = fitted
    for run in truth.iae:
        assert np.all(np.abs(np.array(truth.iae[run]) / np.array(truth.true_iae[run]) - 1)
                      > 1e-3), run
    rows = {r["label"]: r for r in summary["targets_table"]}
    assert all(r["metric"] == "reading" for r in rows.values())
    assert abs(rows["a1.1"]["model"] / rows["a1.1"]["model_true_stroke"] - 1) > 1e-3


def test_the_ensembles_intervals_hold_the_true_held_out_values(fitted):
    result, summary, _, truth = fitted
    ens = summary["ensemble"]
    assert ens["size"] == 40 and ens["effective_size"] >= 4.0, ens
    predictions = {r["label"]: r for r in summary["predictions_table"]}
    true_values = {f"{'a' if c == 'velocity' else 'b'}{t}.{i + 1}": v
                   for (c, t), values in truth.iae.items() for i, v in enumerate(values)}
    for r in summary["ratios_table"]:
        num, den = r["label"].split("/")
        true_values[r["label"]] = true_values[num] / true_values[den]
    held = [label for label, r in predictions.items() if not r["fitted"]]
    assert len(held) == 6 + 6 + 3  # b on both trajectories; b/a on both; b2/b1
    for label, r in predictions.items():
        assert r["predictive_low"] <= true_values[label] <= r["predictive_high"], (label, r)
        # an interval that could not fail is no result: the fitted ones are about the
        # measurement error's (exp(+-1.645 * 0.1) = 1.39x), the held-out ones bounded
        assert r["width"] < (2.0 if r["fitted"] else 20.0), (label, r)
        assert r["inside"] is True
    assert "Held out: 15 of 15 measured values inside their interval." in (
        (fitted[2] / "report.md").read_text())


def _reading_iae(log, rows):
    """eq. 31 on the readings by hand: the reading taken at t_k is row k + 1's."""
    total = np.zeros(3)
    for k in range(1, rows):
        for i in range(3):
            total[i] += abs(log.data[k, log.names.index(f"l{i + 1}_ref_m")]
                            - log.data[k + 1, log.names.index(f"l{i + 1}_meas_m")])
    return total * 0.01 * 1e3


def test_ensemble_members_run_again_to_their_reported_values(fitted):
    """The members the report names, run here in this process from their
    parameters (calibration, then each run a sample long, eq. 31 by hand):
    within 1e-9 relative of the stored values; the fit's own recheck too."""
    result, summary, out, _ = fitted
    assert summary["ensemble"]["recheck"]["max_relative_difference"] <= 1e-9
    rows, _ = read_store(out / EVALUATIONS)
    members = {r["key"]: r for r in rows if r["kind"] == "evaluation"
               and r["phase"] == "ensemble"}
    predictions = {r["label"]: r for r in summary["predictions_table"]}
    for label in ("b1.1", "b2.3"):
        p = predictions[label]
        row = members[f"ensemble:{p['member']:05d}"]
        assert row[f"value:{label}"] == p["value"]
        values = {k[2:]: v for k, v in row.items() if k.startswith("p:") and v is not None}
        c = result.problem.candidates

        def scenario_of(changes):
            return scenario_from_document(apply_overrides(c.document, changes.items(), "test"),
                                          "test", c.scenario_name)

        scenario = scenario_of(values)
        cal = run_calibration(scenario, duration=0.15, window_start=0.05)
        derived = derived_values({"k1_V_per_mm_s": cal.k1_V_per_mm_s,
                                  "k2_V_per_N": cal.k2_V_per_N},
                                 values["rig.support.counterbalance_force_N"], 352.5, 1.0)
        scenario = scenario_of({**values, **derived})
        duration = scenario.simulation.duration_s
        trajectory = int(label[1])
        log = simulate("velocity_force", PaperTrajectory(trajectory), scenario, duration + 0.015)
        rows_n = int(np.count_nonzero(log.t <= duration + 1e-9))
        np.testing.assert_allclose(_reading_iae(log, rows_n)[int(label[3]) - 1], p["value"],
                                   rtol=1e-9)
        # the true-stroke IAE of the same run cut at its run length is that of a run that
        # long (half a sample more: the sample at the run length in floating point)
        short = simulate("velocity_force", PaperTrajectory(trajectory), scenario,
                         duration + 0.005)
        np.testing.assert_allclose(iae_mm_s(short), [row[f"true:b{trajectory}.{i}"]
                                                     for i in (1, 2, 3)], rtol=1e-9)


def test_the_reports_tables_follow_from_the_store_alone(fitted):
    """store_tables(evaluations.parquet) is what fit.json holds, and its
    numbers, recomputed here from the table with pandas, agree."""
    result, summary, out, _ = fitted
    tables = store_tables(out / EVALUATIONS)
    saved = json.loads((out / "fit.json").read_text())
    for key in ("targets_table", "ratios_table", "predictions_table", "saturation_table",
                "reach", "ensemble_parameters"):
        assert tables[key] == saved[key], key
    frame = pd.read_parquet(out / EVALUATIONS)
    evals = frame[frame.kind == "evaluation"].set_index("key")
    optimum = evals.loc["optimum"]
    for r in tables["targets_table"]:
        assert r["model"] == optimum[f"value:{r['label']}"]
        assert r["error"] == pytest.approx(r["model"] / r["measured"] - 1, rel=1e-12)
    # the optimum is the search's least objective
    search = evals[evals.phase.isin(["cma", "polish"])]
    assert optimum["objective"] == pytest.approx(search.objective.min(), rel=1e-12)
    members = evals[evals.phase == "ensemble"].sort_index()
    w = members.weight.to_numpy()
    assert w.sum() == pytest.approx(1.0, rel=1e-12)
    for r in tables["predictions_table"]:
        v = members[f"value:{r['label']}" if "/" not in r["label"]
                    else f"ratio:{r['label']}"].to_numpy()
        # the reported value is a member's, and the weight below the rigs' 5 %
        # bound is 5 % to within the largest weight
        assert r["value"] == v[r["member"]]
        assert abs(w[v < r["low"]].sum() - 0.05) <= w.max() + 1e-12, r
        assert abs(w[v > r["high"]].sum() - 0.05) <= w.max() + 1e-12, r
    runs = frame[(frame.kind == "run")]
    params = [c for c in frame.columns if c.startswith("p:")]
    mine = runs[np.all([runs[c] == optimum[c] for c in params], axis=0)]
    for r in tables["saturation_table"]:
        row = mine[(mine.controller == r["controller"]) & (mine.trajectory == r["trajectory"])]
        assert len(row) == 1
        assert r["saturated_share"] == row[f"saturated_share_{r['cylinder']}"].item()
        assert r["end_stop_contact"] == bool(row[f"end_stop_contact_{r['cylinder']}"].item())


def test_a_store_of_a_fit_that_did_not_end_gives_no_tables(fitted, tmp_path):
    import pyarrow.parquet as pq

    _, _, out, _ = fitted
    table = pq.read_table(out / EVALUATIONS)
    meta = json.loads(table.schema.metadata[b"hpm_fit"])
    meta["state"] = "searching"
    pq.write_table(table.replace_schema_metadata({b"hpm_fit": json.dumps(meta).encode()}),
                   tmp_path / EVALUATIONS)
    with pytest.raises(FitError, match="did not end"):
        store_tables(tmp_path / EVALUATIONS)


def test_dask_gives_the_same_ensemble_for_the_same_seed(fitted):
    """The ensemble built again on Dask from the local fit's search (a store
    without the members' calibrations and runs, so each member runs there)."""
    result, _, _, _ = fitted
    local = result.store
    members = [{k[2:]: v for k, v in row.items() if k.startswith("p:") and v is not None}
               for key, row in local.evaluations.items() if key.startswith("ensemble:")]
    assert len(members) == SETTINGS.ensemble
    store = EvaluationStore()
    store.meta = dict(local.meta)
    for key, row in local.evaluations.items():
        if not key.startswith("ensemble:"):
            store.evaluations[key] = dict(row)
    for kind, items in (("calibration", local.calibrations), ("run", local.runs)):
        for key, item in items.items():
            if item["values"] not in members:
                store.add(kind, key, {k: v for k, v in item.items() if k not in ("kind", "key")})
    with open_executor(dask_local=2) as executor:
        evaluator = Evaluator(result.problem, executor, store)
        on_dask = build_ensemble(result, evaluator, executor)
    assert evaluator.computed >= SETTINGS.ensemble  # the members ran on Dask
    a, b = result.ensemble, on_dask
    np.testing.assert_array_equal(a.units, b.units)
    np.testing.assert_array_equal(a.weights, b.weights)
    for key, values in a.quantities.items():
        np.testing.assert_array_equal(values, b.quantities[key], err_msg=key)


def test_a_bad_measurement_error_is_refused_naming_the_field(tmp_path):
    path = tmp_path / "t.yaml"
    for entry, field in (({"log_sd": 0.0}, "measurement_error.log_sd"),
                         ({"ensemble": -3}, "measurement_error.ensemble"),
                         ({"sd": 0.1}, "measurement_error.sd")):
        path.write_text(yaml.safe_dump({"measurement_error": entry, "iae": [
            {"trajectory": 1, "controller": "a", "cylinder": 1, "iae_mm_s": 4.0}]}))
        with pytest.raises(TargetsError, match=field.replace(".", r"\.")):
            load_targets(path)
    path.write_text(yaml.safe_dump({"iae": [{"trajectory": 1, "controller": "a",
                                             "cylinder": 1, "iae_mm_s": 4.0,
                                             "integrates": "stroke"}]}))
    with pytest.raises(TargetsError, match=r"iae\[0\]\.integrates"):
        load_targets(path)


def test_the_duration_free_ratios_of_table_3():
    from hpm.analysis.fit.targets import duration_free_ratios

    targets = load_targets("paper_table3")
    ratios = {r.label: r.value for r in duration_free_ratios(targets.values)}
    assert len(ratios) == 12
    assert ratios["b2.1/a2.1"] == pytest.approx(97.3378 / 162.8768, rel=1e-12)
    assert ratios["a2.3/a1.3"] == pytest.approx(88.6916 / 47.2582, rel=1e-12)
    assert math.isclose(ratios["b1.3/a1.3"], 24.9348 / 47.2582, rel_tol=1e-12)


def test_a_run_length_whose_last_sample_floating_point_rounds_away_is_still_read(tmp_path):
    """1.13 + 0.01 < 114 * 0.01 in floating point (6.14 + 0.01 < 615 * 0.01
    too): a target run of that length still has its last reading, and its
    true-stroke IAE sums the samples t_1 .. t_113 = 1.13 s, those of a run
    half a sample longer (a run of exactly 1.13 s logs no sample at
    113 * 0.01 = 1.1300000000000001 s; the synthetic candidates' rig)."""
    from hpm.analysis.fit.evaluation import run_target

    duration = next(d / 100 for d in range(100, 151)
                    if (d + 1) * 0.01 > d / 100 + 0.01)
    (tmp_path / "c.yaml").write_text(textwrap.dedent(CANDIDATES))
    candidates = load_candidates(tmp_path / "c.yaml")
    document = apply_overrides(candidates.document, [("simulation.duration_s", duration)],
                               "test")
    scenario = scenario_from_document(document, "test", candidates.scenario_name)
    metrics = run_target("velocity", PaperTrajectory(1), scenario)
    log = simulate("velocity", PaperTrajectory(1), scenario, duration + 0.005)
    assert len(log.t) == round(duration / 0.01) + 1
    np.testing.assert_allclose(metrics["true_stroke_iae_mm_s"], iae_mm_s(log), rtol=1e-12)
    assert np.all(np.array(metrics["iae_mm_s"]) > 0)
