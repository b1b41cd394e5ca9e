"""Fitting the model's rig to measured targets (a digital twin): ``hpm fit``.

A candidate rig is the candidates file's base scenario with its parameters
set (:mod:`hpm.analysis.targets`). For each candidate, the rig computer gets
what the paper's authors had, derived, never fitted: ``k1`` and ``k2`` from
the eq. 30 calibration run on that rig (:func:`hpm.analysis.calibration.run_calibration`),
the CAD masses of Table 1 and the authors' support model (about 100 N per
cylinder), so computed-force runs (b) are predicted from a rig fitted on
velocity control (a). The residual of each measured value is
``log(model / measured)``.

CMA-ES (``cma``) searches the unit cube of the scaled parameters (bounds
respected by its boundary transformation), then SciPy's bounded least
squares polishes the best point with finite-difference Jacobians; every
evaluation runs on a :mod:`hpm.analysis.sweep_engines` executor (local
processes or Dask), a candidate's calibration and runs in one task, the
runs through the sweep engine's :func:`~hpm.analysis.sweep.run_batch`. The
search is checkpointed after each generation (``checkpoint.pkl``: the
CMA-ES state with its random generator) and every evaluation is kept as it
ends (``evaluations.jsonl``), so a fit resumed after a kill replays what it
had and gives the optimum an uninterrupted one gives. At the optimum: every
target's model value (held-out ones included), the relations, and the
identifiability of the parameters from the log-residual Jacobian.
"""

from __future__ import annotations

import dataclasses as dc
import hashlib
import json
import math
import pickle
import time
from pathlib import Path

import numpy as np

from hpm.plant.overrides import apply_overrides
from hpm.plant.scenario import ScenarioError, scenario_from_document

from . import calibration, sweep  # noqa: F401  (imported here, inherited by forked workers)
from .targets import Candidates, Targets, TargetsError, select_targets

__all__ = [
    "FitSettings",
    "FitError",
    "FitProblem",
    "Evaluation",
    "Evaluator",
    "EvaluationCache",
    "FitResult",
    "Identifiability",
    "evaluate_candidate",
    "derived_values",
    "jacobian",
    "identifiability",
    "linearised_profile",
    "search_reach",
    "REACH_BAND",
    "fit",
    "CHECKPOINT",
    "EVALUATIONS",
    "PENALTY",
]

CHECKPOINT = "checkpoint.pkl"
EVALUATIONS = "evaluations.jsonl"
# Residual of a value that a candidate could not give (a run or the
# calibration failed): a model a thousand times off.
PENALTY = math.log(1e3)
# A direction whose singular value is below this share of the largest is one
# the data cannot tell apart from no change.
NULL_SHARE = 1e-2


class FitError(ValueError):
    """A fit that cannot start or resume: says why."""


@dc.dataclass
class FitSettings:
    """How the search runs.

    ``budget`` counts the optimiser's evaluations: CMA-ES runs the whole
    generations that fit in ``1 - polish_share`` of it (at least one), the
    polish the rest. The analysis at the optimum adds at most ``2 n + profile_points
    + 2`` evaluations for ``n`` parameters.
    """

    budget: int = 300
    seed: int = 0
    # CMA-ES: candidates per generation (default 4 + 3 ln n) and the
    # initial step in the unit cube.
    popsize: int | None = None
    sigma0: float = 0.25
    # Share of the budget kept for the least-squares polish.
    polish_share: float = 0.5
    # Finite-difference steps in the unit cube: polish (forward) and the
    # identifiability Jacobian (central).
    polish_step: float = 0.01
    jacobian_step: float = 0.02
    profile_points: int = 7
    analysis: bool = True

    def check(self) -> None:
        checks = [("budget", isinstance(self.budget, int) and self.budget >= 2, ">= 2"),
                  ("seed", isinstance(self.seed, int) and 0 <= self.seed < 2**32,
                   "in [0, 2**32)"),
                  ("popsize", self.popsize is None or self.popsize >= 2, ">= 2"),
                  ("sigma0", 0 < self.sigma0 <= 1, "in (0, 1]"),
                  ("polish_share", 0 <= self.polish_share < 1, "in [0, 1)"),
                  ("polish_step", 0 < self.polish_step < 0.5, "in (0, 0.5)"),
                  ("jacobian_step", 0 < self.jacobian_step < 0.5, "in (0, 0.5)"),
                  ("profile_points", self.profile_points >= 2, ">= 2")]
        for name, ok, allowed in checks:
            if not ok:
                raise FitError(f"fit setting {name} = {getattr(self, name)!r}: must be {allowed}")


def _canonical(data) -> str:
    return json.dumps(data, sort_keys=True, separators=(",", ":"), default=repr)


def _digest(data) -> str:
    return hashlib.sha256(_canonical(data).encode()).hexdigest()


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
    :func:`hpm.analysis.sweep.run_batch`. Plain data in and out.

    ``job``: ``document``, ``scenario_name``, ``values`` (candidate key ->
    value), ``constants`` (or None), ``calibration`` (duration, window start
    [s]), ``controller`` (support force [N], mass factor), ``runs``
    ((controller, trajectory label) pairs) and ``trajectories``."""
    from .calibration import run_calibration
    from .sweep import run_batch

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
class Evaluation:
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


def _residual(model: float, measured: float) -> float:
    if not (math.isfinite(model) and model > 0):
        return PENALTY
    return math.log(model / measured)


class FitProblem:
    """The targets, the candidates and the ``--fit-on`` selection."""

    def __init__(self, targets: Targets, candidates: Candidates, fit_on: str):
        self.targets = targets
        self.candidates = candidates
        self.fit_on = fit_on
        (self.fitted, self.held_out, self.fitted_relations,
         self.held_out_relations) = select_targets(targets, fit_on)
        runs = {t.run for t in self.fitted if t.run is not None}
        for relation in self.fitted_relations:
            runs |= relation.runs
        self.fit_runs = sorted(runs)
        self.all_runs = sorted(targets.runs)
        self.parameters = candidates.parameters
        self.names = [p.key for p in self.parameters]
        self.trajectories = dict(targets.trajectories)

    @property
    def size(self) -> int:
        return len(self.parameters)

    @property
    def residual_labels(self) -> list[str]:
        return [t.label for t in self.fitted] + [r.name for r in self.fitted_relations]

    def values(self, u) -> dict:
        """Candidate key -> value at unit-cube point ``u``."""
        return {p.key: p.from_unit(x) for p, x in zip(self.parameters, u)}

    def unit(self, values: dict) -> np.ndarray:
        return np.array([p.to_unit(values[p.key]) for p in self.parameters])

    def start(self) -> np.ndarray:
        return np.array([p.to_unit(p.start) for p in self.parameters])

    def residuals(self, ev: Evaluation) -> np.ndarray:
        """Log residuals of the fitted values and relations."""
        r = [_residual(ev.model_value(t), t.value) for t in self.fitted]
        for relation in self.fitted_relations:
            ratio = ev.ratio(relation)
            r.append(relation.residual(ratio) if math.isfinite(ratio) and ratio > 0
                     else PENALTY)
        return np.array(r)

    def objective(self, ev: Evaluation) -> float:
        return float(np.sum(self.residuals(ev) ** 2))

    def check_trajectories(self) -> None:
        """Every target trajectory must stay in the workspace for the
        longest run a candidate can ask for."""
        from hpm.systems.trajectories import PaperTrajectory, TrajectoryError

        from .simulate import check_trajectory

        scenario = scenario_from_document(self.candidates.document, self.candidates.source,
                                          self.candidates.scenario_name)
        duration = scenario.simulation.duration_s
        for p in self.parameters:
            if p.key == "simulation.duration_s":
                duration = p.high
        for label, data in self.trajectories.items():
            trajectory = PaperTrajectory(data) if isinstance(data, int) else data
            try:
                check_trajectory(trajectory, scenario, duration)
            except TrajectoryError as err:
                raise TargetsError(self.candidates.source, "simulation.duration_s", duration,
                                   f"trajectory {label} cannot be run that long: {err}") from None

    def digest(self, settings: FitSettings) -> str:
        """What the search computes: targets, candidates, selection, seed and
        search settings (a larger budget resumes the same search)."""
        c = self.candidates
        return _digest({
            "targets": [dc.asdict(t) for t in self.targets.values],
            "relations": [dc.asdict(r) for r in self.targets.relations],
            "fit_on": sorted(self.residual_labels),
            "document": c.document, "scenario_name": c.scenario_name,
            "parameters": [dc.asdict(p) for p in self.parameters],
            "controller": [c.calibration_duration_s, c.calibration_window_start_s,
                           c.controller_counterbalance_N, c.mass_estimate_factor],
            "trajectories": {k: (v if isinstance(v, int) else _digest(pickle.dumps(v).hex()))
                             for k, v in self.trajectories.items()},
            "seed": settings.seed, "popsize": settings.popsize, "sigma0": settings.sigma0,
            "polish": [settings.polish_share, settings.polish_step],
        })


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
    message = f"worker failed: {type(err).__name__}: {err}"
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

    def _calibration_key(self, scenario) -> str:
        c = self.problem.candidates
        return _digest({"rig": dc.asdict(scenario.rig),
                        "actuator": type(scenario.rig.actuator).__name__,
                        "time_step_s": scenario.simulation.time_step_s,
                        "prior": [scenario.controller.k1_V_per_mm_s,
                                  scenario.controller.k2_V_per_N],
                        "settings": [c.calibration_duration_s, c.calibration_window_start_s]})

    @staticmethod
    def _run_key(values: dict, run) -> str:
        return _digest({"values": values, "run": list(run)})

    def __call__(self, candidates: list[dict], runs=None) -> list[Evaluation]:
        """Evaluate each candidate (key -> value) on ``runs`` (default the
        fitted runs); the calibration is always done, once per rig."""
        problem = self.problem
        c = problem.candidates
        runs = problem.fit_runs if runs is None else sorted(runs)
        self.count += len(candidates)
        evaluations, keys = [], []
        for values in candidates:
            ev = Evaluation(dict(values))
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
        while True:
            jobs = self._jobs(keys, runs)
            if not jobs:
                break
            self._run(jobs)
        for ev in evaluations:
            if "scenario" not in ev.failures:
                self._fill(ev, runs)
        return evaluations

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
            job_key = _canonical(values)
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

    def _run(self, jobs: dict) -> None:
        import concurrent.futures as cf

        start = time.perf_counter()
        futures = {self.executor.submit(evaluate_candidate, job): key
                   for key, (_, _, _, job) in jobs.items()}
        try:
            for future in cf.as_completed(futures):
                cal_key, values, pending, _ = jobs[futures[future]]
                try:
                    out = future.result()
                except Exception as err:  # the worker died: the candidate failed
                    out = _worker_failure(err, cal_key in self.cache.calibrations, pending)
                self._keep(cal_key, values, out)
                self.computed += 1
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

    def _fill(self, ev: Evaluation, runs) -> None:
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

    def cached(self, values: dict, runs=None) -> Evaluation:
        """The candidate ``values`` from the cache alone (nothing is run, the
        budget is not counted): what is not there is a failure ``not run``."""
        ev = Evaluation(dict(values))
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


# --- identifiability --------------------------------------------------------------------


def jacobian(residuals, u0, steps, *, central: bool = True):
    """Finite-difference Jacobian of ``residuals`` at ``u0``.

    Parameters
    ----------
    residuals : callable
        ``residuals(list of points) -> list of residual vectors``, one batch
        (so that the points run in parallel).
    u0 : array (n,)
        The point, in the unit cube.
    steps : array (n,)
        Step per coordinate; a step that would leave [0, 1] is taken the
        other way (one-sided there).
    central : bool
        Central differences (``2 n`` points) or forward ones (``n``).

    Returns
    -------
    (J (m, n), r0 (m,))
    """
    u0 = np.asarray(u0, float)
    n = len(u0)
    points, plan = [u0], []
    for j in range(n):
        h = float(steps[j])
        up, down = u0[j] + h <= 1.0 + 1e-12, u0[j] - h >= -1e-12
        if central and up and down:
            plan.append((len(points), len(points) + 1, 2 * h))
            points += [_moved(u0, j, h), _moved(u0, j, -h)]
        elif up:
            plan.append((len(points), 0, h))
            points.append(_moved(u0, j, h))
        else:
            plan.append((0, len(points), h))
            points.append(_moved(u0, j, -h))
    values = [np.asarray(r, float) for r in residuals(points)]
    r0 = values[0]
    J = np.column_stack([(values[a] - values[b]) / h for a, b, h in plan])
    return J, r0


def _moved(u, j, h):
    v = np.array(u, float)
    v[j] = min(max(v[j] + h, 0.0), 1.0)
    return v


@dc.dataclass
class Identifiability:
    """What the log-residual Jacobian at the optimum says of the parameters."""

    names: list
    jacobian: np.ndarray          # (m, n), d log-residual / d unit coordinate
    singular_values: np.ndarray   # (n,), zeros where n > m
    directions: np.ndarray        # (n, n), column k the k-th right singular vector
    null: list                    # indices k of the directions the data cannot tell apart
    spread: np.ndarray            # (n,) linearised spread per unit coordinate
    worst: int                    # the worst-determined parameter

    @property
    def rank(self) -> int:
        """Directions at or above the threshold: what the data determine."""
        return len(self.names) - len(self.null)

    @property
    def sensitivity(self) -> np.ndarray:
        """Per parameter, the norm of its Jacobian column: the change of the
        log residuals over its whole range, by the linearised model."""
        return np.linalg.norm(self.jacobian, axis=0)

    @property
    def determined_share(self) -> np.ndarray:
        """Per parameter, the length of its axis's projection on the
        determined directions: 1 when the data fix it (alone or with
        others), 0 when no residual moves with it."""
        kept = [k for k in range(len(self.names)) if k not in self.null]
        return np.linalg.norm(self.directions[:, kept], axis=1)

    def combination(self, k: int, share: float = 0.25) -> list:
        """(name, component) of direction ``k``'s parameters above ``share``
        of its largest component, largest first."""
        v = self.directions[:, k]
        top = np.max(np.abs(v))
        order = np.argsort(-np.abs(v))
        return [(self.names[j], float(v[j])) for j in order if abs(v[j]) >= share * top]


def identifiability(J, names, *, null_share: float = NULL_SHARE) -> Identifiability:
    """Singular values and directions of ``J`` (residuals against unit
    coordinates), the directions below ``null_share`` of the largest
    singular value (and every direction beyond the number of residuals),
    and the worst-determined parameter: the largest
    ``sqrt(((J^T J + eps I)^-1)_jj)``, ``eps = (null_share s_max)^2``."""
    J = np.asarray(J, float)
    m, n = J.shape
    _, s, vt = np.linalg.svd(J, full_matrices=True)
    singular = np.zeros(n)
    singular[:len(s)] = s
    top = singular[0] if singular[0] > 0 else 1.0
    null = [k for k in range(n) if singular[k] < null_share * top]
    eps = (null_share * top) ** 2
    spread = np.sqrt(np.diag(np.linalg.inv(J.T @ J + eps * np.eye(n))))
    return Identifiability(list(names), J, singular, vt.T, null, spread, int(np.argmax(spread)))


def linearised_profile(J, r0, u0, j: int, grid, *, damping: float = 1e-3):
    """Points along parameter ``j`` (its unit coordinate on ``grid``) with
    the other coordinates re-fitted, by the linearised residuals, to undo
    what moving ``j`` does (``min |J_o du_o + J_j du_j|``: bounded least
    squares inside the unit cube, damped by ``damping`` times the largest
    singular value so that what the data do not determine stays put), and
    the objective ``|r0 + J (u - u0)|^2`` the linear model predicts there.
    The re-fit compensates; it does not also descend from an unconverged
    ``u0``: with more parameters than residuals that would zero the linear
    model far outside where it holds."""
    from scipy.optimize import lsq_linear

    J, r0, u0 = np.asarray(J, float), np.asarray(r0, float), np.asarray(u0, float)
    others = [k for k in range(len(u0)) if k != j]
    top = np.linalg.norm(J, 2) if J.size else 0.0
    lam = damping * (top if top > 0 else 1.0)
    A = np.vstack([J[:, others], lam * np.eye(len(others))]) if others else None
    points, predicted = [], []
    for x in grid:
        point = u0.copy()
        point[j] = x
        if others:
            b = np.concatenate([-J[:, j] * (x - u0[j]), np.zeros(len(others))])
            rest = lsq_linear(A, b, bounds=(-u0[others], 1.0 - u0[others]), method="bvls")
            point[others] = np.clip(u0[others] + rest.x, 0.0, 1.0)  # rounding only
        points.append(point)
        predicted.append(float(np.sum((r0 + J @ (point - u0)) ** 2)))
    return points, predicted


# --- the search -------------------------------------------------------------------------


class _BudgetSpent(Exception):
    pass


@dc.dataclass
class FitResult:
    problem: FitProblem
    settings: FitSettings
    best: Evaluation
    best_unit: np.ndarray
    objective: float
    history: list              # (phase, generation, unit point, objective) per evaluation
    generations: int
    evaluations: int           # optimiser evaluations
    computed: int              # candidates actually simulated (not from the cache)
    wall_s: float
    stopped: str = ""                    # why CMA-ES stopped
    start: Evaluation | None = None
    full: Evaluation | None = None       # the optimum on every run the targets read
    rig_document: dict | None = None     # the fitted scenario with the derived values
    derived: dict | None = None
    identifiability: Identifiability | None = None
    profile: dict | None = None
    analysis_evaluations: int = 0
    reach: list | None = None            # search_reach() over the history


def _cma_options(problem: FitProblem, settings: FitSettings, budget: int) -> dict:
    rng = np.random.RandomState(settings.seed)
    options = {"bounds": [0.0, 1.0], "randn": rng.randn, "seed": math.nan, "verbose": -9,
               "maxfevals": budget, "tolfun": 1e-12, "tolx": 1e-6, "tolflatfitness": 3}
    if settings.popsize is not None:
        options["popsize"] = settings.popsize
    if problem.size == 1:
        # cma 4.6 cannot clamp the step of a one-dimensional search to a
        # third of the bounds (its sigma_vec is not set up for N = 1).
        options["maxstd"] = math.inf
    return options


def _write_checkpoint(path: Path, state: dict) -> None:
    from .io import atomic_write_bytes

    atomic_write_bytes(path, pickle.dumps(state, protocol=pickle.HIGHEST_PROTOCOL))


def _read_checkpoint(path: Path, digest: str):
    if not path.exists():
        return None
    try:
        state = pickle.loads(path.read_bytes())
    except Exception as err:  # pickle raises several kinds for a damaged file
        raise FitError(f"{path}: cannot be read to resume ({type(err).__name__}); remove it "
                       "or run without --resume") from None
    if state.get("digest") != digest:
        raise FitError(f"{path}: made by another fit (its targets, candidates, --fit-on, seed "
                       "or search settings differ); use another --out or run without --resume")
    return state


def fit(problem: FitProblem, executor, settings: FitSettings | None = None, *, out=None,
        resume: bool = False, on_generation=None) -> FitResult:
    """Fit the candidates to the selected targets.

    Parameters
    ----------
    problem : FitProblem
    executor : concurrent.futures.Executor
        Where candidates are evaluated (:func:`hpm.analysis.sweep_engines.open_executor`).
    settings : FitSettings
    out : path, optional
        Folder for ``checkpoint.pkl`` and ``evaluations.jsonl``.
    resume : bool
        Continue from the checkpoint and evaluations in ``out``.
    on_generation : callable, optional
        ``on_generation(phase, generation, evaluations, best_objective)``
        after each generation's checkpoint (and each polish step).

    Returns
    -------
    FitResult
    """
    import cma

    settings = settings or FitSettings()
    settings.check()
    out = Path(out) if out is not None else None
    digest = problem.digest(settings)
    state = None
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        if resume:
            state = _read_checkpoint(out / CHECKPOINT, digest)
        else:
            (out / CHECKPOINT).unlink(missing_ok=True)
            (out / EVALUATIONS).unlink(missing_ok=True)
    cache = EvaluationCache(out / EVALUATIONS if out is not None else None)
    evaluator = Evaluator(problem, executor, cache)
    polish_budget = int(settings.budget * settings.polish_share)
    cma_budget = settings.budget - polish_budget
    start_time = time.perf_counter()

    if state is None:
        es = cma.CMAEvolutionStrategy(problem.start(), settings.sigma0,
                                      _cma_options(problem, settings, cma_budget))
        state = {"digest": digest, "es": es, "generation": 0, "history": [], "count": 0}
    es, history = state["es"], state["history"]
    # Wall time over every session of this fit, a resumed one included.
    earlier_wall = state.get("wall_s", 0.0)

    def elapsed() -> float:
        return earlier_wall + time.perf_counter() - start_time

    def checkpoint(searched: int | None = None) -> None:
        """Save the search; after the CMA-ES phase only its ``searched``
        history, so that a resumed polish starts where this one did."""
        if out is not None:
            state["wall_s"] = elapsed()
            saved = state if searched is None else {**state, "history": history[:searched]}
            _write_checkpoint(out / CHECKPOINT, saved)

    cma_budget = max(cma_budget, es.popsize)  # at least one generation
    es.opts.set({"maxfevals": cma_budget})  # a resumed fit may be given a larger budget
    evaluator.count = state["count"]
    best = {"objective": math.inf, "unit": None, "evaluation": None}

    def consider(phase, generation, points, evaluations):
        for u, ev in zip(points, evaluations):
            f = problem.objective(ev)
            history.append((phase, generation, np.asarray(u, float).tolist(), f))
            if f < best["objective"]:
                best.update(objective=f, unit=np.asarray(u, float), evaluation=ev)

    # Replay the best of what the checkpoint holds from the cache (no runs).
    if history:
        phase, generation, u, f = min(history, key=lambda h: h[3])
        best.update(objective=f, unit=np.asarray(u),
                    evaluation=evaluator([problem.values(u)])[0])
        evaluator.count = state["count"]

    # Whole generations within the CMA-ES share of the budget; the rest is the polish's.
    while not es.stop() and es.countevals + es.popsize <= cma_budget:
        points = es.ask()
        evaluations = evaluator([problem.values(u) for u in points])
        fitness = [problem.objective(ev) for ev in evaluations]
        es.tell(points, fitness)
        state["generation"] += 1
        consider("cma", state["generation"], points, evaluations)
        state["count"] = evaluator.count
        checkpoint()
        if on_generation is not None:
            on_generation("cma", state["generation"], evaluator.count, best["objective"])
    generations = state["generation"]
    searched = len(history)
    stopped = ", ".join(sorted(es.stop())) or "its share of the budget"

    # The polish: bounded least squares from the best point, on the
    # coordinates without a coarse grid. Deterministic, so a resumed fit
    # replays it from the cache.
    free = [j for j, p in enumerate(problem.parameters) if p.polished]
    limit = settings.budget
    polish_budget = limit - evaluator.count
    if polish_budget > len(free) + 1 and free and best["unit"] is not None:
        from scipy.optimize import least_squares

        base = best["unit"].copy()
        step = [0]

        def full_point(x):
            u = base.copy()
            u[free] = x
            return u

        def residual_batch(points):
            if evaluator.count + len(points) > limit:
                raise _BudgetSpent
            us = [full_point(x) for x in points]
            evs = evaluator([problem.values(u) for u in us])
            step[0] += 1
            consider("polish", step[0], us, evs)
            checkpoint(searched)  # the polish replays from the cache; this keeps its time
            if on_generation is not None:
                on_generation("polish", step[0], evaluator.count, best["objective"])
            return [problem.residuals(ev) for ev in evs]

        def fun(x):
            return residual_batch([x])[0]

        steps = np.array([problem.parameters[j].difference_step(settings.polish_step)
                          for j in free])

        def jac(x, *args):
            return jacobian(residual_batch, x, steps, central=False)[0]

        try:
            least_squares(fun, base[free], jac=jac, bounds=(0.0, 1.0), method="trf",
                          x_scale=1.0, max_nfev=polish_budget)
        except _BudgetSpent:
            pass
    result = FitResult(problem, settings, best["evaluation"], best["unit"], best["objective"],
                       history, generations, evaluator.count, evaluator.computed,
                       elapsed(), stopped=stopped)
    _finish(result, evaluator)
    result.wall_s = elapsed()
    checkpoint(searched)
    return result


# The band a value counts as reproduced within (the fit on all twelve values asks +-20 %).
REACH_BAND = 0.2


def search_reach(problem: FitProblem, history, cached, band: float = REACH_BAND) -> list:
    """For each fitted IAE value, what the search's candidates made of it:
    the range of their errors ``model / measured - 1``, how many put it
    within ``band``, and the least objective among those, with how many
    other fitted values were within ``band`` there. A value the optimum misses
    that no searched candidate reached, or reached only at a far worse
    objective, is one the candidate families cannot give with the others.
    ``cached(values) -> Evaluation`` reads a candidate's runs (no runs are
    made); ``history``: the fit's ``(phase, generation, unit, objective)``."""
    targets = [t for t in problem.fitted if t.kind == "iae"]
    errors, objectives = [], []
    for _, _, u, f in history:
        ev = cached(problem.values(u))
        errors.append([ev.model_value(t) / t.value - 1.0 for t in targets])
        objectives.append(f)
    errors = np.array(errors, float).reshape(len(history), len(targets))
    objectives = np.array(objectives, float)
    inside = np.abs(errors) <= band  # nan (a failed run) is never inside
    reach = []
    for j, t in enumerate(targets):
        column = errors[:, j]
        finite = np.isfinite(column)
        rows = np.flatnonzero(inside[:, j])
        entry = {"label": t.label, "band": band, "searched": int(finite.sum()),
                 "min_error": float(column[finite].min()) if finite.any() else None,
                 "max_error": float(column[finite].max()) if finite.any() else None,
                 "within": int(rows.size), "best_objective_within": None,
                 "others_within_there": None}
        if rows.size:
            k = rows[np.argmin(objectives[rows])]
            entry["best_objective_within"] = float(objectives[k])
            entry["others_within_there"] = int(inside[k].sum() - 1)
        reach.append(entry)
    return reach


def _finish(result: FitResult, evaluator: Evaluator) -> None:
    """The optimum on every run, the derived scenario, identifiability."""
    problem, settings = result.problem, result.settings
    count = evaluator.count
    values = problem.values(result.best_unit)
    result.full, result.start = evaluator([values, problem.values(problem.start())],
                                          problem.all_runs)
    if result.full.constants is not None:
        result.rig_document, result.derived = evaluator.rig_scenario(values)
    if settings.analysis and problem.size:
        def residual_batch(points):
            evs = evaluator([problem.values(u) for u in points])
            return [problem.residuals(ev) for ev in evs]

        steps = np.array([p.difference_step(settings.jacobian_step)
                          for p in problem.parameters])
        J, r0 = jacobian(residual_batch, result.best_unit, steps)
        ident = identifiability(J, problem.names)
        result.identifiability = ident
        grid = np.linspace(0.0, 1.0, settings.profile_points)
        points, predicted = linearised_profile(J, r0, result.best_unit, ident.worst, grid)
        evs = evaluator([problem.values(u) for u in points])
        result.profile = {
            "parameter": problem.names[ident.worst],
            "unit": grid.tolist(),
            "values": [problem.parameters[ident.worst].from_unit(x) for x in grid],
            "objective": [problem.objective(ev) for ev in evs],
            "predicted": predicted,
            "points": [np.asarray(p).tolist() for p in points],
        }
    result.analysis_evaluations = evaluator.count - count
    result.reach = search_reach(problem, result.history, evaluator.cached)
