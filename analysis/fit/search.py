"""The fit's search (``hpm fit``): CMA-ES (``cma``) over the unit cube of
the scaled parameters (bounds respected by its boundary transformation), then
SciPy's bounded least squares polishes the best point with finite-difference
Jacobians; at the optimum every target's model value (held-out ones
included), the relations, the identifiability of the parameters and what the
search reached of each value.

Every evaluation runs on an executor (:mod:`hpm.analysis.execution.executors`:
local processes or Dask), a candidate's calibration and runs in one task
(:mod:`hpm.analysis.fit.evaluation`). The search is checkpointed after each
generation (``checkpoint.pkl``: the CMA-ES state with its random generator)
and every evaluation is kept as it ends (``evaluations.parquet``,
:mod:`hpm.analysis.fit.store`), so a fit resumed after a kill replays what
it had and gives the optimum an uninterrupted one gives. After the analysis,
with ``ensemble`` members, the rigs consistent with the fitted values
(:mod:`hpm.analysis.fit.ensemble`).
"""

from __future__ import annotations

import dataclasses as dc
import math
import pickle
import time
from pathlib import Path

import numpy as np

from ..errors import FitError
from ..output.files import atomic_write_bytes
from .ensemble import (Ensemble, chi_square, fit_surrogate, importance_weights,
                       linear_surrogate, measurement_sd, sample_surrogate, summarise)
from .evaluation import CandidateEvaluation, Evaluator
from .store import COMPLETE, SEARCHING, EvaluationStore
from .tables import REACH_BAND, reach_rows
from .identifiability import Identifiability, identifiability, jacobian, linearised_profile
from .problem import FitProblem, FitSettings

__all__ = ["FitResult", "fit", "build_ensemble", "residual_sds", "search_reach", "REACH_BAND",
           "CHECKPOINT", "EVALUATIONS"]

CHECKPOINT = "checkpoint.pkl"
EVALUATIONS = "evaluations.parquet"


# A rig the analysis finds this share below the optimum's objective
# restarts the polish from it.
RESTART_GAIN = 0.01


class _BudgetSpent(Exception):
    pass


@dc.dataclass
class FitResult:
    problem: FitProblem
    settings: FitSettings
    best: CandidateEvaluation
    best_unit: np.ndarray
    objective: float
    history: list              # (phase, generation, unit point, objective) per evaluation
    generations: int
    evaluations: int           # optimiser evaluations
    computed: int              # candidates actually simulated (not from the cache)
    wall_s: float
    stopped: str = ""                    # why CMA-ES stopped
    start: CandidateEvaluation | None = None
    full: CandidateEvaluation | None = None       # the optimum on every run the targets read
    rig_document: dict | None = None     # the fitted scenario with the derived values
    derived: dict | None = None
    identifiability: Identifiability | None = None
    jacobian_centre: np.ndarray | None = None   # the residuals the Jacobian is taken about
    profile: dict | None = None
    analysis_evaluations: int = 0
    reach: list | None = None            # search_reach() over the history
    ensemble: Ensemble | None = None
    store: EvaluationStore | None = None
    restarts: int = 0                    # polishes restarted from a better rig of the analysis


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
        resume: bool = False, on_generation=None, progress=None) -> FitResult:
    """Fit the candidates to the selected targets.

    Parameters
    ----------
    problem : FitProblem
    executor : concurrent.futures.Executor
        Where candidates are evaluated
        (:func:`hpm.analysis.execution.executors.open_executor`).
    settings : FitSettings
    out : path, optional
        Folder for ``checkpoint.pkl`` and ``evaluations.parquet`` (the store).
    resume : bool
        Continue from the checkpoint and evaluations in ``out``.
    on_generation : callable, optional
        ``on_generation(phase, generation, evaluations, best_objective)``
        after each generation's checkpoint (and each polish step).
    progress : FitProgress, optional
        Told the phase, the evaluations done and the best objective as the
        fit goes (:class:`hpm.analysis.fit.progress.FitProgress`).

    Returns
    -------
    FitResult
    """
    settings = (settings or FitSettings()).resolved(problem.targets)
    settings.check()
    search = _Search(problem, executor, settings, None if out is None else Path(out), resume,
                     on_generation, progress)
    search.cma_phase()
    search.polish_phase()
    return search.finish()


class _Search:
    """One fit's search, phase by phase: the state it checkpoints, the best
    candidate so far and every evaluation's place in its history."""

    def __init__(self, problem: FitProblem, executor, settings: FitSettings, out: Path | None,
                 resume: bool, on_generation, progress=None):
        self.problem, self.settings, self.out = problem, settings, out
        self.on_generation = on_generation
        self.progress = progress
        digest = problem.digest(settings)
        state = self._prepare_out(digest, resume) if out is not None else None
        self.store = EvaluationStore(out / EVALUATIONS if out is not None else None)
        self.store.set_meta(state=SEARCHING, seed=settings.seed, error_sd=settings.error_sd,
                            **problem.description())
        self.evaluator = Evaluator(problem, executor, self.store)
        self.cma_budget = settings.budget - int(settings.budget * settings.polish_share)
        self.start_time = time.perf_counter()
        if state is None:
            import cma

            es = cma.CMAEvolutionStrategy(problem.start(), settings.sigma0,
                                          _cma_options(problem, settings, self.cma_budget))
            state = {"digest": digest, "es": es, "generation": 0, "history": [], "count": 0}
        self.state, self.es, self.history = state, state["es"], state["history"]
        # Wall time over every session of this fit, a resumed one included.
        self.earlier_wall = state.get("wall_s", 0.0)
        self.cma_budget = max(self.cma_budget, self.es.popsize)  # at least one generation
        self.es.opts.set({"maxfevals": self.cma_budget})  # a resumed fit may get a larger one
        self.evaluator.count = state["count"]
        self.best = {"objective": math.inf, "unit": None, "evaluation": None}
        self.searched = None
        self.limit = settings.budget
        self.restarts = 0
        self._replay_best()
        if progress is not None:
            # At most the budget (or one generation), then the analysis at the optimum.
            progress.update(planned=max(settings.budget, self.es.popsize)
                            + settings.analysis_evaluations(problem.size))
            self.evaluator.on_progress = lambda done: progress.update(done=done)
        self.tell("resuming" if self.history else "starting", done=self.evaluator.count)

    def _prepare_out(self, digest: str, resume: bool):
        self.out.mkdir(parents=True, exist_ok=True)
        if resume:
            return _read_checkpoint(self.out / CHECKPOINT, digest)
        (self.out / CHECKPOINT).unlink(missing_ok=True)
        (self.out / EVALUATIONS).unlink(missing_ok=True)
        (self.out / "evaluations.jsonl").unlink(missing_ok=True)  # the store of earlier fits
        return None

    def _replay_best(self) -> None:
        """The best of what the checkpoint holds, from the cache (no runs)."""
        if self.history:
            _, _, u, f = min(self.history, key=lambda h: h[3])
            self.best.update(objective=f, unit=np.asarray(u),
                             evaluation=self.evaluator([self.problem.values(u)])[0])
            self.evaluator.count = self.state["count"]

    def tell(self, phase: str | None = None, done: int | None = None) -> None:
        """Progress: the phase beginning (or None), the evaluations done, the best so far."""
        if self.progress is not None:
            self.progress.update(phase=phase, done=done, best=self.best["objective"])

    def elapsed(self) -> float:
        return self.earlier_wall + time.perf_counter() - self.start_time

    def checkpoint(self) -> None:
        """Save the search; after the CMA-ES phase only its history, so that a
        resumed polish starts where this one did."""
        if self.out is not None:
            self.store.flush()  # the evaluations the checkpoint's history names
            self.state["wall_s"] = self.elapsed()
            saved = self.state if self.searched is None else {
                **self.state, "history": self.history[:self.searched]}
            _write_checkpoint(self.out / CHECKPOINT, saved)

    def consider(self, phase: str, generation: int, points, evaluations) -> None:
        for u, ev in zip(points, evaluations):
            f = self.problem.objective(ev)
            self.history.append((phase, generation, np.asarray(u, float).tolist(), f))
            record(self.store, self.problem, f"search:{len(self.history) - 1:06d}", phase,
                   generation, u, ev, f, self.settings.seed)
            if f < self.best["objective"]:
                self.best.update(objective=f, unit=np.asarray(u, float), evaluation=ev)
        self.tell()

    def report(self, phase: str, generation: int) -> None:
        if self.on_generation is not None:
            self.on_generation(phase, generation, self.evaluator.count, self.best["objective"])

    def cma_phase(self) -> None:
        """Whole generations within the CMA-ES share of the budget."""
        es, problem, state = self.es, self.problem, self.state
        while not es.stop() and es.countevals + es.popsize <= self.cma_budget:
            self.tell(f"CMA-ES generation {state['generation'] + 1}")
            points = es.ask()
            evaluations = self.evaluator([problem.values(u) for u in points])
            es.tell(points, [problem.objective(ev) for ev in evaluations])
            state["generation"] += 1
            self.consider("cma", state["generation"], points, evaluations)
            state["count"] = self.evaluator.count
            self.checkpoint()
            self.report("cma", state["generation"])
        self.generations = state["generation"]
        self.searched = len(self.history)
        self.stopped = ", ".join(sorted(es.stop())) or "its share of the budget"

    def polish_phase(self, limit: int | None = None, start=None) -> None:
        """Bounded least squares from the best point (or ``start``), on the
        coordinates without a coarse grid, until the evaluations reach
        ``limit`` (default the budget; a restart's goes beyond it);
        deterministic, so a resumed fit replays it from the cache."""
        problem, settings = self.problem, self.settings
        free = [j for j, p in enumerate(problem.parameters) if p.polished]
        self.limit = settings.budget if limit is None else limit
        budget = self.limit - self.evaluator.count
        start = self.best["unit"] if start is None else start
        if not (budget > len(free) + 1 and free and start is not None):
            return
        from scipy.optimize import least_squares

        polish = _Polish(self, np.array(start, float), free)
        steps = np.array([problem.parameters[j].difference_step(settings.polish_step)
                          for j in free])
        try:
            least_squares(lambda x: polish([x])[0], polish.base[free],
                          jac=lambda x, *args: jacobian(polish, x, steps, central=False)[0],
                          bounds=(0.0, 1.0), method="trf", x_scale=1.0, max_nfev=budget)
        except _BudgetSpent:
            pass

    def better_than_optimum(self, result: FitResult):
        """The unit point of an evaluation of the analysis (the profile, the
        ensemble) whose objective is more than :data:`RESTART_GAIN` below the
        optimum's, the best of them; None when there is none."""
        found, best = None, result.objective * (1.0 - RESTART_GAIN)
        for row in self.store.evaluations.values():
            f = row.get("objective")
            if row.get("phase") in ("profile", "ensemble") and f is not None \
                    and math.isfinite(f) and f < best:
                found, best = np.array([row[f"u:{k}"] for k in self.problem.names], float), f
        return found

    def finish(self) -> FitResult:
        settings = self.settings
        result = self._analysed()
        for k in range(settings.restarts):
            start = self.better_than_optimum(result)
            if start is None:
                break
            # the analysis found a better rig than the search: polish from it, analyse again
            self.tell(f"restart {k + 1}: polish from a better rig the analysis found")
            self.restarts = k + 1
            self.polish_phase(self.evaluator.count
                              + settings.restart_budget * (len(self.problem.names) + 1), start)
            result = self._analysed()
        result.restarts = self.restarts
        result.wall_s = self.elapsed()
        result.store = self.store
        self.store.set_meta(state=COMPLETE, evaluations=result.evaluations,
                            analysis_evaluations=result.analysis_evaluations,
                            wall_s=result.wall_s, budget=settings.budget,
                            generations=result.generations, computed=result.computed,
                            ensemble_members=settings.ensemble, restarts=self.restarts)
        self.store.flush(force=True)
        self.checkpoint()
        self.tell("done")
        return result

    def _analysed(self) -> FitResult:
        """The best point so far as the result, with its analysis and ensemble."""
        self.tell("the optimum and the start on every run")
        result = FitResult(self.problem, self.settings, self.best["evaluation"],
                           self.best["unit"], self.best["objective"], self.history,
                           self.generations, self.evaluator.count, self.evaluator.computed,
                           self.elapsed(), stopped=self.stopped)
        _finish(result, self.evaluator, self.tell)
        if self.settings.analysis and self.problem.size and self.settings.ensemble:
            self.tell(f"ensemble of {self.settings.ensemble} rigs")
            result.ensemble = build_ensemble(result, self.evaluator, self.evaluator.executor)
        return result


class _Polish:
    """The polish's residuals of a batch of points on the free coordinates,
    the other coordinates held at ``base``; each batch is a step of the
    history, checkpointed (the polish replays from the cache; this keeps its
    time)."""

    def __init__(self, search: _Search, base, free):
        self.search, self.base, self.free, self.step = search, base, free, 0

    def __call__(self, points):
        search, problem = self.search, self.search.problem
        if search.evaluator.count + len(points) > search.limit:
            raise _BudgetSpent
        us = []
        for x in points:
            u = self.base.copy()
            u[self.free] = x
            us.append(u)
        search.tell(f"polish step {self.step + 1}")
        evs = search.evaluator([problem.values(u) for u in us])
        self.step += 1
        search.consider("polish", self.step, us, evs)
        search.checkpoint()
        search.report("polish", self.step)
        return [problem.residuals(ev) for ev in evs]




def search_reach(problem: FitProblem, history, cached, band: float = REACH_BAND) -> list:
    """For each fitted IAE value, what the search's candidates made of it:
    the range of their errors ``model / measured - 1``, how many put it
    within ``band``, and the least objective among those, with how many
    other fitted values were within ``band`` there. A value the optimum misses
    that no searched candidate reached, or reached only at a far worse
    objective, is one the candidate families cannot give with the others.
    ``cached(values) -> CandidateEvaluation`` reads a candidate's runs (no runs are
    made); ``history``: the fit's ``(phase, generation, unit, objective)``."""
    targets = [t for t in problem.fitted if t.kind == "iae"]
    errors, objectives = [], []
    for _, _, u, f in history:
        ev = cached(problem.values(u))
        errors.append([ev.model_value(t) / t.value - 1.0 for t in targets])
        objectives.append(f)
    return reach_rows([t.label for t in targets], errors, objectives, band)


def _finish(result: FitResult, evaluator: Evaluator, tell=lambda phase: None) -> None:
    """The optimum on every run, the derived scenario, identifiability;
    ``tell(phase)`` as each part begins."""
    problem, settings = result.problem, result.settings
    count = evaluator.count
    values = problem.values(result.best_unit)
    result.full, result.start = evaluator([values, problem.values(problem.start())],
                                          problem.all_runs)
    seed = settings.seed
    for key, u, ev in (("optimum", result.best_unit, result.full),
                       ("start", problem.start(), result.start)):
        record(evaluator.cache, problem, key, key, 0, u, ev, problem.objective(ev), seed)
    if result.full.constants is not None:
        result.rig_document, result.derived = evaluator.rig_scenario(values)
    if settings.analysis and problem.size:
        def residual_batch(points):
            evs = evaluator([problem.values(u) for u in points])
            for k, (u, ev) in enumerate(zip(points, evs)):
                record(evaluator.cache, problem, f"jacobian:{k:04d}", "jacobian", k, u, ev,
                       problem.objective(ev), seed)
            return [problem.residuals(ev) for ev in evs]

        steps = np.array([p.difference_step(settings.jacobian_step)
                          for p in problem.parameters])
        tell("identifiability: the Jacobian at the optimum")
        J, r0 = jacobian(residual_batch, result.best_unit, steps)
        result.jacobian_centre = r0
        ident = identifiability(J, problem.names, residual_sd=residual_sds(result)[0],
                                values=[values[k] for k in problem.names],
                                spans=[p.unit_span(values[p.key]) for p in problem.parameters])
        result.identifiability = ident
        grid = np.linspace(0.0, 1.0, settings.profile_points)
        points, predicted = linearised_profile(J, r0, result.best_unit, ident.worst, grid)
        tell(f"identifiability: the profile of {problem.names[ident.worst]}")
        evs = evaluator([problem.values(u) for u in points])
        for k, (u, ev) in enumerate(zip(points, evs)):
            record(evaluator.cache, problem, f"profile:{k:04d}", "profile", k, u, ev,
                   problem.objective(ev), seed)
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


def record(store, problem: FitProblem, key: str, phase: str, generation: int, unit, ev,
           objective: float, seed: int, **extra) -> None:
    """One evaluation's row in the store: its parameters, unit point, every
    value it gives, the objective and the seed."""
    values = problem.values(unit)
    row = {"phase": phase, "generation": int(generation), "seed": int(seed),
           "objective": float(objective)}
    row.update({f"p:{k}": v for k, v in values.items()})
    row.update({f"u:{k}": float(x) for k, x in zip(problem.names, unit)})
    row.update(problem.model_values(ev))
    row.update(extra)
    store.record(key, row)


def _surrogate_data(result: FitResult, evaluator: Evaluator):
    """Unit points and fitted log residuals of every evaluation the search
    and the analysis made whose runs all ended."""
    problem = result.problem
    rows = [r for r in evaluator.cache.evaluations.values()
            if r.get("phase") in ("cma", "polish", "optimum", "start", "jacobian", "profile")]
    units, residuals, seen = [], [], set()
    for row in rows:
        u = tuple(float(row[f"u:{k}"]) for k in problem.names)
        if u in seen:
            continue
        seen.add(u)
        ev = evaluator.cached(problem.values(u), problem.fit_runs)
        if ev.failures:
            continue
        units.append(u)
        residuals.append(problem.residuals(ev))
    return np.array(units, float), np.array(residuals, float)


def residual_sds(result: FitResult):
    """The sd of each fitted residual at the optimum: ``(sd, scalar_sd,
    model_sd, scale)``.

    A value's or relation's sd is the measurement error's (``error_sd``)
    with the model's own misfit at the optimum, their RMS log residual,
    added: a rig the candidates cannot make match is no reason for
    intervals narrower than the misfit. A log sample's is its noise, times
    the RMS of the samples' residuals in noise sds where that is above 1 (a
    model that misses the log by more than its noise)."""
    problem, settings = result.problem, result.settings
    r = problem.residuals(result.best)
    m = len(r) - problem.sample_residuals
    model_sd = float(np.sqrt(np.mean(r[:m] ** 2))) if settings.model_error and m else 0.0
    scalar_sd = math.hypot(settings.error_sd, model_sd)
    log_sd = problem.targets.log_sd
    scale = 1.0
    if problem.sample_residuals and settings.model_error:
        scale = max(1.0, float(np.sqrt(np.mean((r[m:] / log_sd) ** 2))))
    sd = np.concatenate([np.full(m, scalar_sd), np.full(len(r) - m, log_sd * scale)])
    return sd, scalar_sd, model_sd, scale


def build_ensemble(result: FitResult, evaluator: Evaluator, executor) -> Ensemble:
    """The fit's ensemble (:mod:`hpm.analysis.fit.ensemble`): the surrogate,
    its MCMC, ``ensemble`` members run on every run a measured value reads
    (the relations' runs of other controllers are the optimum's alone) and weighted,
    the summary of every value, ``recheck`` members run again from nothing."""
    problem, settings = result.problem, result.settings
    count = evaluator.count
    sd, scalar_sd, model_sd, scale = residual_sds(result)
    column_sd = problem.column_sds(scale)
    evaluator.cache.set_meta(model_sd=model_sd, ensemble_sd=scalar_sd, sample_scale=scale,
                             column_sd=column_sd)
    spread = 0.02  # walkers about the optimum
    if problem.sample_residuals and result.identifiability is not None:
        J = result.identifiability.jacobian
        surrogate = linear_surrogate(J, result.jacobian_centre, result.best_unit)
        # walkers started where the tangent's posterior lies
        spread = np.sqrt(np.diag(np.linalg.pinv((J / sd[:, None]).T @ (J / sd[:, None]))))
        spread = np.clip(spread, 1e-6, 0.05)
    else:
        units, residuals = _surrogate_data(result, evaluator)
        surrogate = fit_surrogate(units, residuals)
    drawn = sample_surrogate(surrogate, result.best_unit, sd, settings.ensemble,
                             settings.seed, steps=settings.chain_steps, spread=spread)
    # A member is a point of the candidates' grid: the values run are the values reported.
    members = np.array([problem.unit(problem.values(u)) for u in drawn])
    evs = evaluator([problem.values(u) for u in members], problem.value_runs)
    failed = [any(r in ev.failures for r in problem.fit_runs) for ev in evs]
    objective = np.array([math.nan if bad else problem.objective(ev)
                          for bad, ev in zip(failed, evs)])
    real = np.array([math.nan if bad else chi_square(problem.residuals(ev), sd)[0]
                     for bad, ev in zip(failed, evs)])
    sur_residuals = surrogate.residuals(members)
    sur = np.sum(sur_residuals ** 2, axis=1)
    weights = importance_weights(real, chi_square(sur_residuals, sd))
    quantities: dict = {}
    for ev in evs:
        for k, v in problem.model_values(ev).items():
            quantities.setdefault(k, []).append(v)
    for key, u in zip(problem.names, members.T):
        quantities[f"p:{key}"] = list(map(problem.parameters[problem.names.index(key)]
                                          .from_unit, u))
    quantities = {k: np.array(v, float) for k, v in quantities.items()}
    summary = {k: summarise(v, weights, measurement_sd(k, scalar_sd, column_sd))
               for k, v in quantities.items()}
    for k, (u, ev) in enumerate(zip(members, evs)):
        record(evaluator.cache, problem, f"ensemble:{k:05d}", "ensemble", k, u, ev,
               objective[k], settings.seed, weight=float(weights[k]),
               surrogate_objective=float(sur[k]))
    ensemble = Ensemble(members, weights, objective, sur, scalar_sd, surrogate,
                        quantities, summary, settings.seed, model_sd=model_sd,
                        measurement_sd=settings.error_sd, sample_scale=scale)
    ensemble.recheck = _recheck(result, ensemble, executor)
    ensemble.evaluations = evaluator.count - count + len(ensemble.recheck["members"])
    return ensemble


def _recheck(result: FitResult, ensemble: Ensemble, executor) -> dict:
    """The members the summary reports most often (up to ``recheck``), run
    again on a store of their own: the largest relative difference of any
    value from the ensemble's."""
    problem, k = result.problem, result.settings.recheck
    counts: dict = {}
    for s in ensemble.summary.values():
        if s["member"] is not None:
            counts[s["member"]] = counts.get(s["member"], 0) + 1
    chosen = sorted(counts, key=lambda m: (-counts[m], m))[:k]
    if not chosen:
        return {"members": [], "max_relative_difference": None}
    fresh = Evaluator(problem, executor, EvaluationStore())
    evs = fresh([problem.values(ensemble.units[m]) for m in chosen], problem.value_runs)
    worst = 0.0
    for m, ev in zip(chosen, evs):
        for key, v in problem.model_values(ev).items():
            stored = ensemble.quantities[key][m]
            if math.isfinite(v) and math.isfinite(stored):
                worst = max(worst, abs(v - stored) / max(abs(stored), 1e-300))
            elif math.isfinite(v) != math.isfinite(stored):
                worst = math.inf
    return {"members": chosen, "max_relative_difference": worst}
