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
and every evaluation is kept as it ends (``evaluations.jsonl``), so a fit
resumed after a kill replays what it had and gives the optimum an
uninterrupted one gives.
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
from .evaluation import CandidateEvaluation, EvaluationCache, Evaluator
from .identifiability import Identifiability, identifiability, jacobian, linearised_profile
from .problem import FitProblem, FitSettings

__all__ = ["FitResult", "fit", "search_reach", "REACH_BAND", "CHECKPOINT", "EVALUATIONS"]

CHECKPOINT = "checkpoint.pkl"
EVALUATIONS = "evaluations.jsonl"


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
        Folder for ``checkpoint.pkl`` and ``evaluations.jsonl``.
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
    settings = settings or FitSettings()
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
        self.evaluator = Evaluator(problem, executor, EvaluationCache(
            out / EVALUATIONS if out is not None else None))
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
            self.state["wall_s"] = self.elapsed()
            saved = self.state if self.searched is None else {
                **self.state, "history": self.history[:self.searched]}
            _write_checkpoint(self.out / CHECKPOINT, saved)

    def consider(self, phase: str, generation: int, points, evaluations) -> None:
        for u, ev in zip(points, evaluations):
            f = self.problem.objective(ev)
            self.history.append((phase, generation, np.asarray(u, float).tolist(), f))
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

    def polish_phase(self) -> None:
        """Bounded least squares from the best point, on the coordinates
        without a coarse grid; deterministic, so a resumed fit replays it
        from the cache."""
        problem, settings = self.problem, self.settings
        free = [j for j, p in enumerate(problem.parameters) if p.polished]
        budget = settings.budget - self.evaluator.count
        if not (budget > len(free) + 1 and free and self.best["unit"] is not None):
            return
        from scipy.optimize import least_squares

        polish = _Polish(self, self.best["unit"].copy(), free)
        steps = np.array([problem.parameters[j].difference_step(settings.polish_step)
                          for j in free])
        try:
            least_squares(lambda x: polish([x])[0], polish.base[free],
                          jac=lambda x, *args: jacobian(polish, x, steps, central=False)[0],
                          bounds=(0.0, 1.0), method="trf", x_scale=1.0, max_nfev=budget)
        except _BudgetSpent:
            pass

    def finish(self) -> FitResult:
        self.tell("the optimum and the start on every run")
        result = FitResult(self.problem, self.settings, self.best["evaluation"],
                           self.best["unit"], self.best["objective"], self.history,
                           self.generations, self.evaluator.count, self.evaluator.computed,
                           self.elapsed(), stopped=self.stopped)
        _finish(result, self.evaluator, self.tell)
        result.wall_s = self.elapsed()
        self.checkpoint()
        self.tell("done")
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
        if search.evaluator.count + len(points) > search.settings.budget:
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


# The band a value counts as reproduced within (the fit on all twelve values asks +-20 %).
REACH_BAND = 0.2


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


def _finish(result: FitResult, evaluator: Evaluator, tell=lambda phase: None) -> None:
    """The optimum on every run, the derived scenario, identifiability;
    ``tell(phase)`` as each part begins."""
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
        tell("identifiability: the Jacobian at the optimum")
        J, r0 = jacobian(residual_batch, result.best_unit, steps)
        ident = identifiability(J, problem.names)
        result.identifiability = ident
        grid = np.linspace(0.0, 1.0, settings.profile_points)
        points, predicted = linearised_profile(J, r0, result.best_unit, ident.worst, grid)
        tell(f"identifiability: the profile of {problem.names[ident.worst]}")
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
