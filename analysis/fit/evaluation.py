"""Evaluating candidate rigs: each one's calibration and runs in a worker,
through a cache of what has been done, so a resumed fit runs nothing twice.

For each candidate the rig computer gets what the paper's authors had,
derived, never fitted: ``k1`` and ``k2`` from the eq. 30 calibration run on
that rig (:func:`hpm.analysis.run.calibration.run_calibration`), the CAD
masses of Table 1 and the authors' support model.
"""

from __future__ import annotations

import dataclasses as dc
import math
import time

import numpy as np

from hpm.plant.errors import ScenarioError
from hpm.plant.parameters import MultibodyPlant
from hpm.plant.scenario import apply_overrides, scenario_from_document

from .problem import FitProblem, canonical, digest
from .store import EvaluationStore
from .candidates import support_force
from .logs import noisy_iae, reading_iae
from .targets import TRUE_STROKE

__all__ = ["derived_values", "evaluate_candidate", "CandidateEvaluation", "EvaluationStore",
           "Evaluator", "reading_iae_mm_s", "run_target", "pack", "unpack"]


def reading_iae_mm_s(log, rows: int) -> np.ndarray:
    """eq. 31 on the rig's own readings over the first ``rows`` rows of
    ``log`` (t_0 .. t_N): ``sum_{k=1..N} |l_ref(t_k) - y_k| T_s`` [mm s] per
    cylinder, ``y_k`` the reading taken at t_k, which row k + 1 holds (a
    row's reading is the one held from the sample before), so ``log``
    needs a row more."""
    ref = log.per_leg("l{i}_ref_m")
    reading = log.per_leg("l{i}_meas_m")
    if len(ref) < rows + 1:
        raise ValueError(f"the reading at t_{rows - 1} is in row {rows}, beyond the log's "
                         f"{len(ref)} rows")
    return reading_iae(ref[:rows + 1], reading[:rows + 1], float(np.median(np.diff(log.t))))


def pack(array) -> bytes:
    """A series as the store keeps it: float64 bytes, rows then legs."""
    a = np.ascontiguousarray(array, dtype="<f8")
    return np.array(a.shape, dtype="<i8").tobytes() + a.tobytes()


def unpack(data: bytes) -> np.ndarray:
    shape = tuple(np.frombuffer(data[:16], dtype="<i8"))
    return np.frombuffer(data[16:], dtype="<f8").reshape(shape).copy()


def run_target(controller: str, trajectory, scenario, measured_ref=None,
               commands: bool = False) -> dict:
    """One run as a target reads it: simulated a sample beyond the scenario's
    run length (for the last reading), judged on its run length; the IAE on
    the readings (``iae_mm_s``) and on the true stroke
    (``true_stroke_iae_mm_s``), with the run's other metrics. With
    ``measured_ref`` (a measured log's desired lengths, rows t_0 .. t_N) the
    run is that log's model: its rows t_0 .. t_N of readings and commands
    (``series``, packed; commands with ``commands``) and the largest
    difference of its desired lengths from the log's (``ref_error_m``)."""
    from ..run.metrics import run_metrics
    from ..run.simulation import simulate

    duration = scenario.simulation.duration_s
    period = scenario.rig.sensors.sample_period_s
    # Half a sample more than the last reading needs: duration + period in
    # floating point can fall short of the sample time it stands for (6.14 + 0.01).
    log = simulate(controller, trajectory, scenario, duration + 1.5 * period)
    # Samples t_0 .. t_N, t_N = the run length (a sample time floating point
    # puts a hair past it counts: a run of exactly that length would not log it).
    rows = int(np.count_nonzero(log.t <= duration + 1e-9))
    metrics = run_metrics(dc.replace(log, data=log.data[:rows], duration_s=duration))
    metrics["true_stroke_iae_mm_s"] = metrics.pop("iae_mm_s")
    metrics["iae_mm_s"] = reading_iae_mm_s(log, rows).tolist()
    if measured_ref is not None:
        n = len(measured_ref)
        if rows < n:
            raise ValueError(f"the model logged {rows} rows of the log's {n}")
        ref = log.per_leg("l{i}_ref_m")[:n]
        metrics["series"] = {"reading": pack(log.per_leg("l{i}_meas_m")[:n]),
                             "command": pack(log.per_leg("u{i}_cmd_V")[:n]) if commands
                             else None}
        metrics["ref_error_m"] = float(np.max(np.abs(ref - np.asarray(measured_ref))))
    return metrics


def _target_runs(job: dict, values: dict) -> list[dict]:
    """Each of ``job["runs"]`` of the candidate ``values``, one row each; a
    failure is kept in its row."""
    from hpm.plant.errors import KinematicsError
    from hpm.systems.trajectories import TrajectoryError, resolve_trajectory

    from ..errors import SimulationError

    rows = []
    for controller, label in job["runs"]:
        source = f"{job['name']} candidate"
        row = {"controller": controller, "trajectory": label}
        start = time.perf_counter()
        try:
            document = apply_overrides(job["document"], values.items(), source)
            scenario = scenario_from_document(document, source, job["scenario_name"])
            measured = job.get("logs", {}).get(f"{controller}|{label}")
            if measured is not None:  # the log's own length
                scenario = dc.replace(scenario, simulation=dc.replace(
                    scenario.simulation, duration_s=measured["duration_s"]))
            row.update(run_target(controller, resolve_trajectory(job["trajectories"][label]),
                                  scenario, None if measured is None else measured["ref"],
                                  measured is not None and measured["commands"]))
            row["status"], row["message"] = "ok", ""
        except (ScenarioError, TrajectoryError, KinematicsError) as err:
            row["status"], row["message"] = "invalid", str(err)
        except SimulationError as err:
            row["status"], row["message"] = "guard", str(err)
        except Exception as err:  # kept as the candidate's failure: the search goes on
            row["status"], row["message"] = "error", f"{type(err).__name__}: {err}"
        row["wall_time_s"] = time.perf_counter() - start
        rows.append(row)
    return rows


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
    derived = derived_values(constants, support_force(scenario),
                             *job["controller"])
    out["rows"] = _target_runs(job, {**job["values"], **derived})
    return out


@dc.dataclass
class CandidateEvaluation:
    """One candidate rig's results.

    ``iae`` maps (controller, trajectory) to the three IAEs [mm s] on the
    rig's readings of each run that ended ``ok``, ``true_iae`` to those on
    the true stroke; ``failures`` maps what failed (``calibration`` or a
    run) to its message."""

    values: dict
    constants: dict | None = None
    iae: dict = dc.field(default_factory=dict)
    true_iae: dict = dc.field(default_factory=dict)
    metrics: dict = dc.field(default_factory=dict)
    failures: dict = dc.field(default_factory=dict)
    # A measured log's run: the model's readings and commands at its rows
    # (``reading``, ``command``: arrays (rows, legs)), the IAE per leg its log
    # would give with the log's noise (``noisy_iae``), with the log (``log``).
    series: dict = dc.field(default_factory=dict)

    def model_value(self, target) -> float:
        """The model's value of ``target`` (nan where its run or the calibration failed)."""
        if target.log:
            s = self.series.get(target.run)
            return math.nan if s is None else float(s["noisy_iae"][target.cylinder - 1])
        if target.kind == "iae":
            iae = (self.true_iae if target.metric == TRUE_STROKE else self.iae).get(target.run)
            return math.nan if iae is None else float(iae[target.cylinder - 1])
        if self.constants is None:
            return math.nan
        key = "k1_V_per_mm_s" if target.kind == "k1" else "k2_V_per_N"
        return float(self.constants[key][target.cylinder - 1])

    def true_stroke_value(self, target) -> float:
        """An IAE target's model value on the true stroke (nan where not run)."""
        iae = self.true_iae.get(target.run)
        return math.nan if iae is None else float(iae[target.cylinder - 1])

    def ratio(self, relation) -> float:
        try:
            return float(relation.ratio(self.iae))
        except (KeyError, ZeroDivisionError):
            return math.nan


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
    """Evaluates candidate rigs on an executor, batch by batch, through the
    fit's store of evaluations.

    ``count`` is the number of candidates asked for (cached or not), which
    the budget counts."""

    def __init__(self, problem: FitProblem, executor, cache: EvaluationStore | None = None):
        self.problem = problem
        self.executor = executor
        self.cache = cache or EvaluationStore()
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
        self.cache.flush()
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
                "logs": {f"{r[0]}|{r[1]}": {"duration_s": self.problem.logs[r].duration_s,
                                            "ref": self.problem.logs[r].ref,
                                            "commands": self.problem.logs[r].command is not None}
                         for r in pending if r in self.problem.logs},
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
            self.cache.add("calibration", cal_key, {**out["calibration"], "values": values})
        for row in out["rows"]:
            run = (row["controller"], row["trajectory"])
            item = {"status": row["status"], "message": row.get("message", ""),
                    "controller": run[0], "trajectory": run[1], "values": values,
                    "iae_mm_s": row.get("iae_mm_s"),
                    "true_stroke_iae_mm_s": row.get("true_stroke_iae_mm_s"),
                    "metrics": {m: row.get(m) for m in _RUN_METRICS},
                    "contour_iae_mm_s": row.get("contour_iae_mm_s"),
                    "wall_time_s": row.get("wall_time_s")}
            if "series" in row:
                item["series"] = row["series"]
                item["ref_error_m"] = row["ref_error_m"]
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
                ev.true_iae[run] = [float(v) for v in item["true_stroke_iae_mm_s"]]
                ev.metrics[run] = item["metrics"]
                log = self.problem.logs.get(run)
                if log is not None:
                    if not item.get("series"):
                        ev.failures[run] = "run without the log's series"
                        continue
                    reading = unpack(item["series"]["reading"])
                    ev.series[run] = {"log": log, "reading": reading,
                                      # the IAE a log of these readings gives with its noise
                                      "noisy_iae": noisy_iae(log.ref, reading, log.period_s,
                                                             log.stroke_sd_m),
                                      "command": None if item["series"].get("command") is None
                                      else unpack(item["series"]["command"]),
                                      "ref_error_m": item.get("ref_error_m")}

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
        derived = derived_values(cal["constants"], support_force(scenario),
                                 c.controller_counterbalance_N, c.mass_estimate_factor)
        return apply_overrides(document, derived.items(), c.source), derived
