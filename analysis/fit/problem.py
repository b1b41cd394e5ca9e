"""A fit's problem: the targets, the candidates and the ``--fit-on``
selection, the residual of each fitted value, and the search's settings."""

from __future__ import annotations

import dataclasses as dc
import hashlib
import json
import math
import pickle

import numpy as np

from hpm.plant.scenario import scenario_from_document

from ..errors import FitError, TargetsError
from .candidates import Candidates
from .targets import Targets, duration_free_ratios, select_targets

__all__ = ["FitSettings", "FitProblem", "PENALTY", "canonical", "digest"]

# Residual of a value that a candidate could not give (a run or the
# calibration failed): a model a thousand times off.
PENALTY = math.log(1e3)
# A failed log run's residual per sample, in noise sds: beyond any rig that
# runs, so that no search prefers a failure.
LOG_PENALTY_SD = 1e3
LOG_POLISH_SHARE = 0.8
LOG_RESTARTS = 2


@dc.dataclass
class FitSettings:
    """How the search runs.

    ``budget`` counts the optimiser's evaluations: CMA-ES runs the whole
    generations that fit in ``1 - polish_share`` of it (at least one), the
    polish the rest. The analysis at the optimum adds at most
    :meth:`analysis_evaluations` more.
    """

    budget: int = 300
    seed: int = 0
    # CMA-ES: candidates per generation (default 4 + 3 ln n) and the
    # initial step in the unit cube.
    popsize: int | None = None
    sigma0: float = 0.25
    # Share of the budget kept for the least-squares polish (None: 0.5, and
    # 0.8 for a fit on logs, whose many smooth residuals a Gauss-Newton
    # step uses far better than CMA-ES does).
    polish_share: float | None = None
    # Finite-difference steps in the unit cube: polish (forward) and the
    # identifiability Jacobian (central).
    polish_step: float = 0.01
    jacobian_step: float = 0.02
    profile_points: int = 7
    analysis: bool = True
    # The ensemble after the analysis (hpm.analysis.fit.ensemble): members run
    # on every target run and the measurement error's sd in log (None: the
    # targets file's measurement_error), the MCMC steps on the surrogate, and
    # members run again from nothing to check them.
    ensemble: int | None = None
    error_sd: float | None = None
    chain_steps: int = 3000
    recheck: int = 3
    # Add the optimum's RMS log residual to the measurement error (ensemble.py).
    model_error: bool = True
    # Times the polish restarts from a rig the analysis (the profile, the
    # ensemble) finds better than the optimum, each with at most
    # ``restart_budget`` Jacobians' worth of evaluations beyond the budget
    # (None: 0, and 2 for a fit on logs, whose residuals can hold a narrow
    # basin at the end of a flat valley that the ensemble's walkers explore).
    restarts: int | None = None
    restart_budget: int = 12

    def resolved(self, targets) -> "FitSettings":
        """These settings with the ensemble and the measurement error the
        targets file states where they are None."""
        share = self.polish_share
        if share is None:
            share = LOG_POLISH_SHARE if targets.logs else 0.5
        restarts = self.restarts
        if restarts is None:
            restarts = LOG_RESTARTS if targets.logs else 0
        return dc.replace(self, ensemble=targets.ensemble if self.ensemble is None
                          else self.ensemble, polish_share=share, restarts=restarts,
                          error_sd=targets.log_sd if self.error_sd is None else self.error_sd)

    def analysis_evaluations(self, parameters: int) -> int:
        """Evaluations of the analysis at the optimum for ``parameters``
        fitted: the optimum and the start on every run (2), then, with
        ``analysis``, the identifiability Jacobian's centre and two points per
        parameter and the profile's points."""
        return 2 + (2 * parameters + 1 + self.profile_points if self.analysis and parameters
                    else 0) + (self.ensemble + min(self.recheck, self.ensemble)
                               if self.analysis and parameters and self.ensemble else 0)

    def check(self) -> None:
        checks = [("budget", isinstance(self.budget, int) and self.budget >= 2, ">= 2"),
                  ("seed", isinstance(self.seed, int) and 0 <= self.seed < 2**32,
                   "in [0, 2**32)"),
                  ("popsize", self.popsize is None or self.popsize >= 2, ">= 2"),
                  ("sigma0", 0 < self.sigma0 <= 1, "in (0, 1]"),
                  ("polish_share", self.polish_share is None or 0 <= self.polish_share < 1,
                   "in [0, 1)"),
                  ("polish_step", 0 < self.polish_step < 0.5, "in (0, 0.5)"),
                  ("jacobian_step", 0 < self.jacobian_step < 0.5, "in (0, 0.5)"),
                  ("profile_points", self.profile_points >= 2, ">= 2"),
                  ("ensemble", self.ensemble is None or (isinstance(self.ensemble, int)
                                                          and 0 <= self.ensemble <= 100000),
                   "an integer in [0, 100000]"),
                  ("error_sd", self.error_sd is None or 0.001 <= self.error_sd <= 2.0,
                   "in [0.001, 2]"),
                  ("chain_steps", isinstance(self.chain_steps, int) and self.chain_steps >= 20,
                   "an integer >= 20"),
                  ("recheck", isinstance(self.recheck, int) and self.recheck >= 0,
                   "an integer >= 0"),
                  ("restarts", self.restarts is None or (isinstance(self.restarts, int)
                                                         and 0 <= self.restarts <= 10),
                   "an integer in [0, 10]"),
                  ("restart_budget", isinstance(self.restart_budget, int)
                   and self.restart_budget >= 1, "an integer >= 1")]
        for name, ok, allowed in checks:
            if not ok:
                raise FitError(f"fit setting {name} = {getattr(self, name)!r}: must be {allowed}")


def canonical(data) -> str:
    return json.dumps(data, sort_keys=True, separators=(",", ":"), default=repr)


def digest(data) -> str:
    return hashlib.sha256(canonical(data).encode()).hexdigest()


def _digested(target) -> dict:
    """A target as a fit's digest holds it: the fields of a log's IAE only
    for those, so that a fit from before logs resumes."""
    data = dc.asdict(target)
    if not target.log:
        for key in ("log", "noise_sd"):
            data.pop(key)
    return data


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
        # The measured logs by run; a log is fitted (its samples are
        # residuals) when its IAE values are, and those values are then
        # reported beside it, not fitted twice.
        self.logs = {log.run: log for log in targets.logs}
        chosen = {t.log for t in self.fitted if t.log}
        self.fitted_logs = [log for log in targets.logs if log.label in chosen]
        self.fitted_scalars = [t for t in self.fitted if not t.log]
        runs = {t.run for t in self.fitted if t.run is not None}
        for relation in self.fitted_relations:
            runs |= relation.runs
        self.fit_runs = sorted(runs)
        self.all_runs = sorted(targets.runs)
        # The runs the measured values read (the relations' aside): an
        # ensemble member's runs.
        self.value_runs = sorted({t.run for t in targets.values if t.run is not None})
        self.parameters = candidates.parameters
        self.names = [p.key for p in self.parameters]
        self.trajectories = dict(targets.trajectories)
        self.ratios = duration_free_ratios(targets.values)
        self._check_logs()

    def _check_logs(self) -> None:
        """A log is of the candidates' rig, sampled at its period, and sets
        the run's length and sampling: none of those may be a candidate."""
        c = self.candidates
        if not self.targets.logs:
            return
        scenario = scenario_from_document(c.document, c.source, c.scenario_name)
        periods = {"rig.sensors.sample_period_s": scenario.rig.sensors.sample_period_s,
                   "controller.sample_period_s": scenario.controller.sample_period_s}
        for log in self.targets.logs:
            if log.rig != c.scenario_name:
                raise TargetsError(log.file, "rig", log.rig, f"the candidates "
                                   f"({c.source}) vary rig '{c.scenario_name}'")
            for key, period in periods.items():
                if abs(period - log.period_s) > 1e-12:
                    raise TargetsError(c.source, key, period, f"the logs are sampled every "
                                       f"{log.period_s:g} s ({log.file}): the candidates' "
                                       "rig must sample so")
        for key in ("simulation.duration_s", *periods):
            if key in self.names:
                raise TargetsError(c.source, f"parameters.{key}", "a candidate", "a log sets "
                                   "the run's length and sampling: leave them out of the "
                                   "candidates when the targets are logs")

    @property
    def size(self) -> int:
        return len(self.parameters)

    @property
    def residual_labels(self) -> list[str]:
        labels = [t.label for t in self.fitted_scalars] + [r.name for r in self.fitted_relations]
        for log in self.fitted_logs:
            labels += [f"{log.label}:{kind}{i}" for kind in (
                ("reading", "command") if log.command is not None else ("reading",))
                for i in range(1, log.legs + 1)]
        return labels

    @property
    def objective_name(self) -> str:
        """What the objective sums, in words."""
        if self.fitted_logs:
            return "objective (squared log residuals, log samples in noise sds times log_sd)"
        return "sum of squared log residuals"

    @property
    def sample_residuals(self) -> int:
        """How many of the residuals are a log's samples (the last ones)."""
        return sum(log.residual_count for log in self.fitted_logs)

    def values(self, u) -> dict:
        """Candidate key -> value at unit-cube point ``u``."""
        return {p.key: p.from_unit(x) for p, x in zip(self.parameters, u)}

    def unit(self, values: dict) -> np.ndarray:
        return np.array([p.to_unit(values[p.key]) for p in self.parameters])

    def start(self) -> np.ndarray:
        return np.array([p.to_unit(p.start) for p in self.parameters])

    def residuals(self, ev) -> np.ndarray:
        """Log residuals of the fitted values and relations, then each
        fitted log's samples: ``(model - measured) / sd`` times the
        measurement error's ``log_sd``, so that a sample off by its noise
        weighs as a value off by its error."""
        r = [_residual(ev.model_value(t), t.value) for t in self.fitted_scalars]
        for relation in self.fitted_relations:
            ratio = ev.ratio(relation)
            r.append(relation.residual(ratio) if math.isfinite(ratio) and ratio > 0
                     else PENALTY)
        parts = [np.array(r, float)]
        for log in self.fitted_logs:
            s = ev.series.get(log.run)
            failed = LOG_PENALTY_SD * self.targets.log_sd
            if s is None:  # a failed run: worse than any that runs, on every sample
                parts.append(np.full(log.residual_count, failed))
            else:
                z = log.residuals(s["reading"], s["command"])
                parts.append(np.where(np.isfinite(z), z * self.targets.log_sd, failed))
        return np.concatenate(parts)

    def column_sds(self, scale: float = 1.0) -> dict:
        """The sd in log of each stored column of a log's IAE (``value:``,
        ``ratio:``): the spread its readings' noise gives a measured IAE,
        times ``scale``."""
        own = {f"value:{t.label}": t.noise_sd * scale for t in self.targets.values if t.log}
        for r in self.ratios:
            a, b = r.numerator, r.denominator
            if a.log and b.log:
                own[f"ratio:{r.label}"] = math.hypot(a.noise_sd, b.noise_sd) * scale
        return own

    def model_values(self, ev) -> dict:
        """Every value the evaluation gives, by column name: ``value:LABEL``
        (each target as it integrates), ``true:LABEL`` (an IAE on the true
        stroke), ``ratio:LABEL`` (the duration-free ratios), ``relation:NAME``."""
        out = {}
        for t in self.targets.values:
            out[f"value:{t.label}"] = ev.model_value(t)
            if t.kind == "iae":
                out[f"true:{t.label}"] = ev.true_stroke_value(t)
        for r in self.ratios:
            num, den = ev.model_value(r.numerator), ev.model_value(r.denominator)
            out[f"ratio:{r.label}"] = num / den if den > 0 else math.nan
        for relation in self.targets.relations:
            out[f"relation:{relation.name}"] = ev.ratio(relation)
        return out

    def description(self) -> dict:
        """The targets, ratios and parameters as plain data (the store's metadata)."""
        fitted = set(self.fitted)
        return {
            "targets_name": self.targets.name, "fit_on": self.fit_on,
            "targets": [{"label": t.label, "kind": t.kind, "controller": t.controller,
                         "trajectory": t.trajectory, "cylinder": t.cylinder,
                         "measured": t.value, "unit": t.unit, "metric": t.metric,
                         "log": t.log, "fitted": t in fitted} for t in self.targets.values],
            "logs": [{"label": log.label, "file": log.file, "rows": len(log.t),
                      "legs": log.legs, "stroke_sd_m": log.stroke_sd_m,
                      "command_sd_V": log.command_sd_V,
                      "fitted": log in self.fitted_logs} for log in self.targets.logs],
            "ratios": [{"label": r.label, "numerator": r.numerator.label,
                        "denominator": r.denominator.label, "measured": r.value,
                        "fitted": r.fitted(fitted)} for r in self.ratios],
            "relations": [{"name": r.name, "statement": r.statement(),
                           "fitted": r in set(self.fitted_relations)}
                          for r in self.targets.relations],
            "parameters": [{"key": p.key, "low": p.low, "high": p.high, "scale": p.scale}
                           for p in self.parameters],
            "runs": [list(r) for r in self.all_runs],
        }

    def objective(self, ev) -> float:
        return float(np.sum(self.residuals(ev) ** 2))

    def check_trajectories(self) -> None:
        """Every target trajectory must stay in the workspace for the
        longest run a candidate can ask for."""
        from hpm.systems.trajectories import TrajectoryError, resolve_trajectory

        from ..run.simulation import check_trajectory

        scenario = scenario_from_document(self.candidates.document, self.candidates.source,
                                          self.candidates.scenario_name)
        duration = max([scenario.simulation.duration_s]
                       + [log.duration_s for log in self.targets.logs])
        for p in self.parameters:
            if p.key == "simulation.duration_s":
                duration = p.high
        # a target run goes a sample and a half on, for the last reading
        duration += 1.5 * scenario.rig.sensors.sample_period_s
        for label, data in self.trajectories.items():
            trajectory = resolve_trajectory(data)
            try:
                check_trajectory(trajectory, scenario, duration)
            except TrajectoryError as err:
                raise TargetsError(self.candidates.source, "simulation.duration_s", duration,
                                   f"trajectory {label} cannot be run that long: {err}") from None

    def digest(self, settings: FitSettings) -> str:
        """What the search computes: targets, candidates, selection, seed and
        search settings (a larger budget resumes the same search)."""
        c = self.candidates
        return digest({
            "targets": [_digested(t) for t in self.targets.values],
            "relations": [dc.asdict(r) for r in self.targets.relations],
            **({"logs": [log.digest() for log in self.targets.logs]}
               if self.targets.logs else {}),
            "fit_on": sorted(self.residual_labels),
            "document": c.document, "scenario_name": c.scenario_name,
            "parameters": [dc.asdict(p) for p in self.parameters],
            "controller": [c.calibration_duration_s, c.calibration_window_start_s,
                           c.controller_counterbalance_N, c.mass_estimate_factor],
            "trajectories": {k: (v if isinstance(v, int) else digest(pickle.dumps(v).hex()))
                             for k, v in self.trajectories.items()},
            "seed": settings.seed, "popsize": settings.popsize, "sigma0": settings.sigma0,
            "polish": [settings.polish_share, settings.polish_step],
        })
