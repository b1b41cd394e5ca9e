"""Evaluating candidate rigs: each one's calibration and runs in a worker,
through a cache of what has been done, so a resumed fit runs nothing twice.

For each candidate the rig computer gets what the paper's authors had,
derived, never fitted: ``k1`` and ``k2`` from the eq. 30 calibration run on
that rig (:func:`hpm.analysis.run.calibration.run_calibration`), the CAD
masses of Table 1 and the authors' support model.
"""

from __future__ import annotations

import dataclasses as dc
import json
import math
import time
from pathlib import Path

from hpm.plant.errors import ScenarioError
from hpm.plant.parameters import MultibodyPlant
from hpm.plant.scenario import apply_overrides, scenario_from_document

from .problem import FitProblem, canonical, digest

__all__ = ["derived_values", "evaluate_candidate", "CandidateEvaluation", "EvaluationCache",
           "Evaluator"]


def derived_values(constants: dict, rig_counterbalance_N: float, support_model_N: float,
                   mass_estimate_factor: float) -> dict:
    """What the rig computer has for a candidate rig, as scenario overrides:
    the calibrated ``k1``, ``k2`` (``constants``), the authors' support
    model ``support_model_N`` [N] (as ``controller.counterbalance_error_N``,
    against the rig's own ``rig_counterbalance_N``) and the Table 1 masses."""
    return {
        "controller.k1_V_per_mm_s": [float(v) for v in constants["k1_V_per_mm_s"]],
        "controller.k2_V_per_N": [float(v) for v in constants["k2_V_per_N"]],
        "controller.counterbalance_error_N": float(support_model_N - rig_counterbalance_N),
        "controller.mass_estimate_factor": float(mass_estimate_factor),
    }


def evaluate_candidate(job: dict) -> dict:
    """One candidate rig, in a worker: its calibration (unless ``job``
    brings the constants), then its runs through
    :func:`hpm.analysis.sweep.engine.run_batch`. Plain data in and out.

    ``job``: ``document``, ``scenario_name``, ``values`` (candidate key ->
    value), ``constants`` (or None), ``calibration`` (duration, window start
    [s]), ``controller`` (support force [N], mass factor), ``runs``
    ((controller, trajectory label) pairs) and ``trajectories``."""
    from ..run.calibration import run_calibration
    from ..sweep.engine import run_batch

    source = f"{job['name']} candidate"
    document = apply_overrides(job["document"], job["values"].items(), source)
    scenario = scenario_from_document(document, source, job["scenario_name"])
    out = {"calibration": None, "rows": []}
    constants = job["constants"]
    if constants is None:
        start = time.perf_counter()
        duration, window = job["calibration"]
        try:
            result = run_calibration(scenario, duration=duration, window_start=window)
            constants = {"k1_V_per_mm_s": result.k1_V_per_mm_s.tolist(),
                         "k2_V_per_N": result.k2_V_per_N.tolist()}
            status, message = "ok", ""
        except Exception as err:  # kept as the candidate's failure: the search goes on
            status, message = "error", f"calibration failed: {type(err).__name__}: {err}"
        out["calibration"] = {"status": status, "message": message, "constants": constants,
                              "wall_time_s": time.perf_counter() - start}
        if constants is None:
            return out
    derived = derived_values(constants, scenario.rig.support.counterbalance_force_N,
                             *job["controller"])
    values = {**job["values"], **derived}
    runs = [(k, 0, 0, controller, label, values) for k, (controller, label)
            in enumerate(job["runs"])]
    out["rows"] = run_batch({"name": job["name"], "document": job["document"],
                             "scenario_name": job["scenario_name"],
                             "duration_s": scenario.simulation.duration_s,
                             "trajectories": job["trajectories"], "runs": runs})
    return out


@dc.dataclass
class CandidateEvaluation:
    """One candidate rig's results.

    ``iae`` maps (controller, trajectory) to the three IAEs [mm s] of each
    run that ended ``ok``; ``failures`` maps what failed (``calibration``
    or a run) to its message."""

    values: dict
    constants: dict | None = None
    iae: dict = dc.field(default_factory=dict)
    metrics: dict = dc.field(default_factory=dict)
    failures: dict = dc.field(default_factory=dict)

    def model_value(self, target) -> float:
        """The model's value of ``target`` (nan where its run or the calibration failed)."""
        if target.kind == "iae":
            iae = self.iae.get(target.run)
            return math.nan if iae is None else float(iae[target.cylinder - 1])
        if self.constants is None:
            return math.nan
        key = "k1_V_per_mm_s" if target.kind == "k1" else "k2_V_per_N"
        return float(self.constants[key][target.cylinder - 1])

    def ratio(self, relation) -> float:
        try:
            return float(relation.ratio(self.iae))
        except (KeyError, ZeroDivisionError):
            return math.nan


class EvaluationCache:
    """Calibrations and runs already done, kept in ``evaluations.jsonl`` (one
    JSON line as each ends), so a resumed fit does not run them again."""

    def __init__(self, path: Path | None = None):
        self.path = path
        self.calibrations: dict = {}
        self.runs: dict = {}
        if path is not None and path.exists():
            for line in path.read_text().splitlines():
                try:
                    item = json.loads(line)
                except json.JSONDecodeError:  # the line a kill cut short
                    continue
                (self.calibrations if item["kind"] == "calibration" else self.runs)[
                    item["key"]] = item

    def add(self, kind: str, key: str, item: dict) -> None:
        item = {"kind": kind, "key": key, **item}
        (self.calibrations if kind == "calibration" else self.runs)[key] = item
        if self.path is not None:
            with open(self.path, "a") as f:
                f.write(json.dumps(item, allow_nan=True) + "\n")
                f.flush()


_RUN_METRICS = ("saturated_share", "end_stop_contact", "max_abs_command_V")


def _worker_failure(err, calibrated: bool, pending) -> dict:
    from ..execution.executors import failure_message

    message = failure_message(err)
    if not calibrated:
        return {"calibration": {"status": "error", "message": message, "constants": None,
                                "wall_time_s": 0.0}, "rows": []}
    return {"calibration": None, "rows": [{"controller": c, "trajectory": t, "status": "error",
                                           "message": message} for c, t in pending]}


class Evaluator:
    """Evaluates candidate rigs on an executor, batch by batch, through a cache.

    ``count`` is the number of candidates asked for (cached or not), which
    the budget counts."""

    def __init__(self, problem: FitProblem, executor, cache: EvaluationCache | None = None):
        self.problem = problem
        self.executor = executor
        self.cache = cache or EvaluationCache()
        self.count = 0
        self.wall_s = 0.0
        self.computed = 0
        # on_progress(done): evaluations done, each time one of a batch ends.
        self.on_progress = None

    def _calibration_key(self, scenario) -> str:
        c = self.problem.candidates
        key = {"rig": dc.asdict(scenario.rig),
               "actuator": type(scenario.rig.actuator).__name__,
               "time_step_s": scenario.simulation.time_step_s,
               "prior": [scenario.controller.k1_V_per_mm_s, scenario.controller.k2_V_per_N],
               "settings": [c.calibration_duration_s, c.calibration_window_start_s]}
        plant = scenario.simulation.plant
        if not isinstance(plant, MultibodyPlant):  # the MultibodyPlant's keys as they were
            key["plant"] = dc.asdict(plant) | {"model": type(plant).__name__}
        return digest(key)

    @staticmethod
    def _run_key(values: dict, run) -> str:
        return digest({"values": values, "run": list(run)})

    def __call__(self, candidates: list[dict], runs=None) -> list[CandidateEvaluation]:
        """Evaluate each candidate (key -> value) on ``runs`` (default the
        fitted runs); the calibration is always done, once per rig."""
        problem = self.problem
        c = problem.candidates
        runs = problem.fit_runs if runs is None else sorted(runs)
        before = self.count
        self.count += len(candidates)
        evaluations, keys = [], []
        for values in candidates:
            ev = CandidateEvaluation(dict(values))
            evaluations.append(ev)
            try:
                document = apply_overrides(c.document, values.items(), f"{c.source} candidate")
                scenario = scenario_from_document(document, f"{c.source} candidate",
                                                  c.scenario_name)
            except ScenarioError as err:
                ev.failures["scenario"] = str(err)
                continue
            keys.append((self._calibration_key(scenario), ev.values))
        # Waves: candidates of a rig not yet calibrated wait for the one that calibrates it.
        finished = 0

        def one_done():
            nonlocal finished
            finished += 1
            self._progress(min(before + finished, self.count - 1))

        while True:
            jobs = self._jobs(keys, runs)
            if not jobs:
                break
            self._run(jobs, one_done)
        for ev in evaluations:
            if "scenario" not in ev.failures:
                self._fill(ev, runs)
        self._progress(self.count)
        return evaluations

    def _progress(self, done: int) -> None:
        if self.on_progress is not None:
            self.on_progress(done)

    def _jobs(self, keys, runs) -> dict:
        c = self.problem.candidates
        jobs, calibrating = {}, set()
        for cal_key, values in keys:
            cached = self.cache.calibrations.get(cal_key)
            pending = [r for r in runs if self._run_key(values, r) not in self.cache.runs]
            if cached is not None and (cached["status"] != "ok" or not pending):
                continue
            if cached is None:
                if cal_key in calibrating:
                    continue
                calibrating.add(cal_key)
            job_key = canonical(values)
            if job_key in jobs:
                continue
            jobs[job_key] = (cal_key, values, pending, {
                "name": c.name, "document": c.document, "scenario_name": c.scenario_name,
                "values": dict(values),
                "constants": None if cached is None else cached["constants"],
                "calibration": (c.calibration_duration_s, c.calibration_window_start_s),
                "controller": (c.controller_counterbalance_N, c.mass_estimate_factor),
                "runs": pending,
                "trajectories": {label: self.problem.trajectories[label]
                                 for _, label in pending},
            })
        return jobs

    def _run(self, jobs: dict, one_done) -> None:
        """Each job on the executor; one whose worker dies (killed, out of
        memory) runs once more on a fresh worker, since a worker's death is
        no property of the candidate, and only a second one is kept as the
        candidate's failure: a fit that loses a worker ends where it would
        have."""
        import concurrent.futures as cf

        start = time.perf_counter()
        futures = {self.executor.submit(evaluate_candidate, job): (key, False)
                   for key, (_, _, _, job) in jobs.items()}
        try:
            while futures:
                done, _ = cf.wait(futures, return_when=cf.FIRST_COMPLETED)
                for future in done:
                    key, again = futures.pop(future)
                    cal_key, values, pending, job = jobs[key]
                    try:
                        out = future.result()
                    except Exception as err:  # its worker died
                        if not again:
                            futures[self.executor.submit(evaluate_candidate, job)] = (key, True)
                            continue
                        out = _worker_failure(err, cal_key in self.cache.calibrations, pending)
                    self._keep(cal_key, values, out)
                    self.computed += 1
                    one_done()
        except BaseException:
            for future in futures:
                future.cancel()
            raise
        finally:
            self.wall_s += time.perf_counter() - start

    def _keep(self, cal_key: str, values: dict, out: dict) -> None:
        if out["calibration"] is not None:
            self.cache.add("calibration", cal_key, out["calibration"])
        for row in out["rows"]:
            run = (row["controller"], row["trajectory"])
            item = {"status": row["status"], "message": row.get("message", ""),
                    "iae_mm_s": [row.get(f"iae_mm_s_{i}") for i in (1, 2, 3)],
                    "metrics": {m: [row.get(f"{m}_{i}") for i in (1, 2, 3)]
                                for m in _RUN_METRICS},
                    "contour_iae_mm_s": row.get("contour_iae_mm_s"),
                    "wall_time_s": row.get("wall_time_s")}
            self.cache.add("run", self._run_key(values, run), item)

    def _fill(self, ev: CandidateEvaluation, runs) -> None:
        c = self.problem.candidates
        document = apply_overrides(c.document, ev.values.items(), c.source)
        scenario = scenario_from_document(document, c.source, c.scenario_name)
        cal = self.cache.calibrations.get(self._calibration_key(scenario))
        if cal is None or cal["status"] != "ok":
            ev.failures["calibration"] = cal["message"] if cal else "not run"
            return
        ev.constants = cal["constants"]
        for run in runs:
            item = self.cache.runs.get(self._run_key(ev.values, run))
            if item is None:
                ev.failures[run] = "not run"
            elif item["status"] != "ok":
                ev.failures[run] = f"{item['status']}: {item['message']}"
            else:
                ev.iae[run] = [float(v) for v in item["iae_mm_s"]]
                ev.metrics[run] = item["metrics"]

    def cached(self, values: dict, runs=None) -> CandidateEvaluation:
        """The candidate ``values`` from the cache alone (nothing is run, the
        budget is not counted): what is not there is a failure ``not run``."""
        ev = CandidateEvaluation(dict(values))
        self._fill(ev, self.problem.all_runs if runs is None else sorted(runs))
        return ev

    def rig_scenario(self, values: dict):
        """The candidate rig's scenario with what its rig computer derives
        (the calibration must have been run)."""
        c = self.problem.candidates
        document = apply_overrides(c.document, values.items(), c.source)
        scenario = scenario_from_document(document, c.source, c.scenario_name)
        cal = self.cache.calibrations[self._calibration_key(scenario)]
        derived = derived_values(cal["constants"], scenario.rig.support.counterbalance_force_N,
                                 c.controller_counterbalance_N, c.mass_estimate_factor)
        return apply_overrides(document, derived.items(), c.source), derived
