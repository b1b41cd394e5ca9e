"""Gain tuning: the valve law's ``K_p`` and the CCPM's ``K_v``, ``K_iv`` and
integral limit, for a weighted sum of tracking and contour IAE.

Each candidate is screened first by the linear analysis
(:mod:`hpm.analysis.design.linear`) at poses along the trajectory: the sampled
loop must close stable with a gain margin and a phase margin at least the
bounds on every cylinder. Only then is it simulated; a run whose valve
commands saturate in more than the allowed share of samples (any cylinder)
is infeasible. For the CCPM the poses include each cylinder's full-gain
point (:func:`full_gain_times`), where its margin is lowest; the best
candidates are checked again at more poses. A bound the scenario's own gains
miss is lowered to their worst margin (:func:`margin_bounds`), so a tuning
never returns gains less robust than those it replaces.
Last, a gain whose change buys less than ``revert_tolerance`` of the
objective goes back to its default (:func:`revert_unsupported`): the tuning
trajectory does not set a gain it barely sees.
Candidates are searched by SciPy's differential evolution
with the margins as its constraints, seeded (so a tuning is reproduced from
its seed), with the scenario's own gains in the first population.

The robust form (``robust=``, a sweep file) runs each candidate on every
Monte-Carlo sample of the sweep instead of the one scenario, through the
sweep engine (:func:`hpm.analysis.sweep.engine.sweep`, on its executor), and
minimises the samples' mean objective plus one standard deviation. The
samples are drawn from the sweep's seed alone, so every candidate meets the
same rigs (common random numbers) and differences between candidates are the
gains' own. The margins and the saturated share stay those of the nominal
rig, the tuning scenario (see :class:`RobustRuns` for the share); for the margins:
the linear analysis needs the steady valve law without Coulomb friction,
which the Monte-Carlo rigs (compressible oil, seal friction) are not, and
the margin bounds are already the allowance for a model that is wrong by as
much as the samples' calibration errors (at most 8 % on ``k1``: 0.7 dB).
"""

from __future__ import annotations

import dataclasses as dc
import math

import numpy as np
from scipy.optimize import NonlinearConstraint, differential_evolution

import contextlib

from hpm.diagrams.registry import controller_entry, controller_name
from hpm.plant.parameters import Scenario
from hpm.plant.scenario import apply_overrides, validate_duration
from hpm.systems.motions import motion_names, resolve_path
from hpm.systems.trajectories import (PaperTrajectory, Trajectory, WaypointTrajectory,
                                      as_plain_data, resolve_trajectory)

from ..errors import LinearisationError, SimulationError, SweepError
from ..run.metrics import run_metrics
from ..run.simulation import check_trajectory, simulate
from ..sweep.spec import SweepSpec
from .linear import loop_summary
from .plant_model import controller_model, path_tangent, rig_linear_model

__all__ = [
    "GAINS",
    "SEARCH",
    "TuneSettings",
    "GainEvaluation",
    "TuneResult",
    "MarginBounds",
    "MarginScreen",
    "Objective",
    "margin_bounds",
    "full_gain_times",
    "held_out_path",
    "with_gains",
    "gains_of",
    "GAIN_KEYS",
    "robust_spec",
    "sample_objective",
    "revert_unsupported",
    "pareto_front",
    "tune",
]

# The tuned gains (units in the names).
GAINS = ("kp_per_s", "kv_per_s", "kiv_per_s2", "integral_limit_m_s")
# Their dotted scenario keys (hpm.plant.scenario: apply_overrides).
GAIN_KEYS = {"kp_per_s": "controller.kp_per_s", "kv_per_s": "controller.ccpm.kv_per_s",
             "kiv_per_s2": "controller.ccpm.kiv_per_s2",
             "integral_limit_m_s": "controller.ccpm.integral_limit_m_s"}
# The search's coordinates and bounds. The CCPM is searched as a PI loop
# across the path: its gain there ``g = K_p + K_v`` [1/s], the CCPM's share
# of it ``r = K_v / g``, its integral zero ``K_iv / g`` as a share ``rho``
# of ``g / 4`` (``K_iv = rho g^2 / 4``), and the integral limit [m s]. The
# margins then bound ``g`` for each ``rho`` rather than a thin corner of the
# gains' box. The loop's margins fall below 6 dB well inside ``g <= 60``.
SEARCH = {
    "velocity": {"kp_per_s": (2.0, 60.0)},
    "ccpm": {"loop_gain_per_s": (2.0, 60.0), "ccpm_share": (0.0, 1.0),
             "integral_zero_share": (0.0, 1.0), "integral_limit_m_s": (0.0005, 0.02)},
}


def _to_gains(x, ccpm: bool) -> dict:
    """Search coordinates ``x`` -> gains."""
    if not ccpm:
        return {"kp_per_s": float(x[0])}
    g, r, rho, limit = map(float, x)
    return {"kp_per_s": (1.0 - r) * g, "kv_per_s": r * g, "kiv_per_s2": rho * g * g / 4.0,
            "integral_limit_m_s": limit}


def _to_search(gains: dict, ccpm: bool) -> list:
    """Gains -> search coordinates (the inverse of :func:`_to_gains`)."""
    if not ccpm:
        return [gains["kp_per_s"]]
    g = gains["kp_per_s"] + gains["kv_per_s"]
    return [g, gains["kv_per_s"] / g, 4.0 * gains["kiv_per_s2"] / (g * g),
            gains["integral_limit_m_s"]]


@dc.dataclass
class TuneSettings:
    """What the tuning minimises and the bounds it keeps."""

    # Objective: tracking_weight * mean tracking IAE + contour_weight * contour IAE [mm s].
    tracking_weight: float = 1.0
    contour_weight: float = 1.0
    min_gain_margin_db: float = 6.0
    min_phase_margin_deg: float = 40.0
    # The paper's trajectory 2 saturates cylinder 1 in about 28 % of samples
    # with the default gains (its demand exceeds the valve): 30 % lets it through.
    max_saturated_share: float = 0.30
    # Poses along the trajectory where the search checks the margins: the
    # mid-points of as many equal stretches of the run and, for the CCPM,
    # each cylinder's full-gain point (full_gain_times).
    margin_poses: int = 4
    # The best candidates are checked again at as many more equally spaced
    # poses (beside the search's); the first that still meets the margins
    # is the tuning's result.
    check_poses: int = 50
    # When the scenario's own gains miss a margin bound (at the check poses),
    # that bound becomes their own worst margin: the tuning never returns
    # gains less robust than those it replaces. The paper's CCPM needs this:
    # its defaults have 18.5 deg at worst, and every gain set with 40 deg at
    # every path point tracks trajectory 2 far worse (docs/control_design.md).
    relative_margins: bool = True
    # After the search, each gain change that buys less than this share of
    # the objective goes back to its default, cheapest first, while the
    # bounds still hold (revert_unsupported); 0 keeps the search's best. A
    # gain the tuning trajectory barely sees is set by nothing there, and a
    # change under 1 % is far inside what the model knows of the rig (8
    # Monte-Carlo rigs spread velocity control's objective by 21 %). The
    # paper's trajectory 2 saturates a valve in over a quarter of its
    # samples, so it hardly sees the CCPM's along-path gain K_p: the
    # search's 11.2/s there scores 0.15 % better than the default 20/s but
    # raises the along-path error on the slow, unsaturated trajectory 1 by
    # half (docs/control_design.md).
    revert_tolerance: float = 0.01
    seed: int = 0
    # Differential evolution: population per gain, generations.
    population: int = 5
    generations: int = 6


@dc.dataclass
class GainEvaluation:
    """One candidate: gains, linear screen, and (when it passed) the run."""

    gains: dict
    gain_margin_db: float
    phase_margin_deg: float
    stable: bool
    simulated: bool = False
    tracking_iae_mm_s: float = math.nan
    contour_iae_mm_s: float = math.nan
    valve_effort_V: float = math.nan
    saturated_share: float = math.nan
    objective: float = math.inf
    feasible: bool = False
    failure: str = ""
    # Robust form: each sample's objective (sweep order), their mean and
    # standard deviation (ddof 1); ``objective`` is then mean + std.
    sample_objectives: list = dc.field(default_factory=list)
    objective_mean: float = math.nan
    objective_std: float = math.nan


@dc.dataclass
class TuneResult:
    controller: str
    trajectory: str
    scenario: Scenario
    settings: TuneSettings
    default: GainEvaluation
    best: GainEvaluation
    history: list
    held_out: list = dc.field(default_factory=list)
    duration_s: float = math.nan
    # Margins of the default and tuned gains at the check poses.
    checked: dict = dc.field(default_factory=dict)
    bounds: "MarginBounds | None" = None
    # The robust form's Monte-Carlo set (one controller, the tuning path), or None.
    robust: SweepSpec | None = None
    # The search's best (before revert_unsupported) and the gains reverted,
    # in order, with the objective after each: [(gain, objective)].
    searched: GainEvaluation | None = None
    reverted: list = dc.field(default_factory=list)

    def tuned_scenario(self) -> Scenario:
        return with_gains(self.scenario, self.best.gains)


def held_out_path() -> WaypointTrajectory:
    """A waypoint path neither tuning trajectory contains: lift, tilt about
    both axes in turn, come back (10 s)."""
    times = [0.0, 2.0, 4.0, 6.0, 8.0, 10.0]
    poses = [[0.62, 0.0, 0.0], [0.68, 0.12, 0.0], [0.72, 0.0, 0.12], [0.70, -0.12, -0.05],
             [0.66, 0.05, -0.12], [0.64, 0.0, 0.0]]
    return WaypointTrajectory(times, poses, name="held_out_waypoints")


def _is_ccpm(controller: str) -> bool:
    return controller_entry(controller).has("ccpm")


def _names(controller: str) -> list:
    return list(GAINS) if _is_ccpm(controller) else ["kp_per_s"]


def _search(controller: str) -> dict:
    return SEARCH["ccpm" if _is_ccpm(controller) else "velocity"]


def gains_of(scenario: Scenario, controller: str) -> dict:
    """The scenario's gains that the tuning varies for ``controller``."""
    c = scenario.controller
    values = {"kp_per_s": c.kp_per_s, "kv_per_s": c.ccpm.kv_per_s,
              "kiv_per_s2": c.ccpm.kiv_per_s2, "integral_limit_m_s": c.ccpm.integral_limit_m_s}
    return {name: float(values[name]) for name in _names(controller)}


def with_gains(scenario: Scenario, gains: dict) -> Scenario:
    """``scenario`` with ``gains`` (names in :data:`GAINS`) in its controller."""
    c = scenario.controller
    ccpm = dc.replace(c.ccpm, **{k: v for k, v in gains.items() if k != "kp_per_s"})
    return dc.replace(scenario, controller=dc.replace(
        c, kp_per_s=gains.get("kp_per_s", c.kp_per_s), ccpm=ccpm))


def _moving(derivative, fastest=None) -> np.ndarray:
    """Where the link-space path moves (``derivative`` (n, N)): faster than
    1e-3 of its fastest (``fastest`` [m/s], default the fastest of these), as
    a waypoint path stands still at its ends."""
    speed = np.linalg.norm(derivative, axis=1)
    return speed > 1e-3 * (speed.max() if fastest is None else fastest)


def full_gain_times(trajectory: Trajectory, rig, duration: float,
                    period: float) -> list:
    """Per cylinder, the path time in ``(0, duration)`` [s] (on a grid of
    ``period``) where its share of the link-space path's unit tangent is
    smallest. There the cylinder's axis lies (nearly) in the plane normal to
    the path, so it sees the CCPM's contour loop at its full gain
    ``K_p + K_v``: its lowest phase margin along the path."""
    from hpm.systems.contour import link_space_path

    times = np.arange(1, int(round(duration / period))) * period
    _, derivative, _ = link_space_path(trajectory, rig)(times)
    derivative = np.asarray(derivative, float).reshape(len(times), -1)
    speed = np.linalg.norm(derivative, axis=1)
    share = np.where(_moving(derivative)[:, None],
                     np.abs(derivative) / np.maximum(speed, 1e-300)[:, None], np.inf)
    return sorted({float(times[np.argmin(share[:, i])]) for i in range(derivative.shape[1])})


class MarginScreen:
    """The rig linearised at poses along a trajectory, with the path's tangents."""

    def __init__(self, scenario: Scenario, trajectory: Trajectory, duration: float, count: int,
                 *, ccpm: bool, extra_times=()):
        # Mid-points of equal stretches: a waypoint path stands still at its ends.
        times = set(((np.arange(count) + 0.5) * duration / count).tolist()) | set(extra_times)
        if ccpm:
            times |= set(full_gain_times(trajectory, scenario.rig, duration,
                                         scenario.controller.sample_period_s))
            times = _moving_times(trajectory, scenario.rig, sorted(times), duration,
                                  scenario.controller.sample_period_s)
        times = sorted(times)
        self.times = times
        q = trajectory.evaluate(np.array(times))[0]
        self.models = [rig_linear_model(scenario, pose) for pose in q]
        self.tangents = ([path_tangent(trajectory, scenario.rig, t) for t in times]
                         if ccpm else [None] * len(times))

    def profile(self, scenario: Scenario, ccpm: bool) -> list:
        """``(time [s], gain margins [dB] per leg, phase margins [deg] per
        leg, stable)`` per pose."""
        out = []
        for t, model, tangent in zip(self.times, self.models, self.tangents):
            controller = controller_model(scenario, ccpm=ccpm, tangent=tangent)
            result = loop_summary(model, controller)
            out.append((t, [float(g) for g in result["gain_margin_db"]],
                        [float(p) for p in result["phase_margin_deg"]], bool(result["stable"])))
        return out

    def margins(self, scenario: Scenario, ccpm: bool):
        """``(min gain margin [dB], min phase margin [deg], all closed loops stable)``
        over the poses and legs."""
        profile = self.profile(scenario, ccpm)
        return (min(min(p[1]) for p in profile), min(min(p[2]) for p in profile),
                all(p[3] for p in profile))


def _moving_times(trajectory: Trajectory, rig, times, duration: float, period: float) -> list:
    """``times`` where the link-space path moves (:func:`_moving`, against
    its fastest over the run's samples every ``period`` [s]): where it stands
    still (a heave's turning points, a waypoint path's ends) the contour
    error has no tangent to be linearised about, so the CCPM's loop has no
    linear model there."""
    from hpm.systems.contour import link_space_path

    samples = np.concatenate([times, np.arange(1, int(round(duration / period))) * period])
    _, derivative, _ = link_space_path(trajectory, rig)(samples)
    derivative = np.asarray(derivative, float).reshape(len(samples), -1)
    fastest = np.max(np.linalg.norm(derivative, axis=1))
    kept = [t for t, moving in zip(times, _moving(derivative[:len(times)], fastest)) if moving]
    if not kept:
        raise LinearisationError(f"trajectory {trajectory.name!r} stands still at every "
                                 "margin pose: the CCPM's contour error has no tangent there")
    return kept


def sample_objective(metrics: dict, settings: TuneSettings) -> dict:
    """One run's tuning figures from its metrics (``run_metrics`` or a
    sweep row, lists flattened as ``name_1``...): mean tracking IAE and
    contour IAE [mm s], valve effort (RMS command over cylinders [V]), the
    worst cylinder's saturated share and the weighted objective [mm s]."""
    def values(name):
        if name in metrics:
            return np.asarray(metrics[name], float)
        legs = 0
        while f"{name}_{legs + 1}" in metrics:
            legs += 1
        return np.array([metrics[f"{name}_{i}"] for i in range(1, legs + 1)], float)

    tracking = float(np.mean(values("iae_mm_s")))
    contour = float(metrics["contour_iae_mm_s"])
    return {"tracking_iae_mm_s": tracking, "contour_iae_mm_s": contour,
            "valve_effort_V": float(np.sqrt(np.mean(values("rms_command_V") ** 2))),
            "saturated_share": float(np.max(values("saturated_share"))),
            "objective": settings.tracking_weight * tracking + settings.contour_weight * contour}


def _fill(ev: GainEvaluation, figures: dict) -> None:
    for key, value in figures.items():
        setattr(ev, key, value)


class NominalRuns:
    """Each candidate run once, on the tuning scenario."""

    def __init__(self, controller, scenario, duration, settings):
        self.controller, self.scenario = controller, scenario
        self.duration, self.settings = duration, settings

    def measure(self, ev: GainEvaluation, trajectory) -> None:
        try:
            log = simulate(self.controller, trajectory, with_gains(self.scenario, ev.gains),
                           self.duration)
        except SimulationError as err:
            ev.failure = err.what
            return
        _fill(ev, sample_objective(run_metrics(log), self.settings))


def robust_spec(spec: SweepSpec, controller: str, trajectory, duration: float | None = None,
                gains: dict | None = None) -> SweepSpec:
    """The sweep ``spec`` narrowed to one ``controller`` on one ``trajectory``
    for ``duration`` [s] (default the sweep's), with ``gains`` set in its base
    scenario: the runs of one candidate of a robust tuning. Its samples are
    the sweep's own (drawn from its seed and the sample's index alone).

    Raises
    ------
    SweepError
        When the sweep varies a gain the tuning sets.
    """
    name = controller_name(controller)
    tuned = [GAIN_KEYS[gain] for gain in _names(name)]
    for p in spec.parameters:
        if p.key in tuned:
            raise SweepError(spec.source, f"parameters.{p.key}", p.distribution,
                             f"a robust tuning sets {tuned} itself; the sweep must not vary them")
    document = spec.scenario_document
    if gains:
        document = apply_overrides(document, [(GAIN_KEYS[k], float(v)) for k, v in gains.items()],
                                   "tuning gains")
    path = resolve_trajectory(trajectory)
    narrowed = dc.replace(spec, controllers=(name,),
                          trajectories=((path.name, as_plain_data(path)),),
                          scenario_document=document)
    return narrowed if duration is None else narrowed.with_options(duration_s=duration)


class RobustRuns:
    """Each candidate run on every sample of a sweep, through its executor:
    the objective is the samples' mean plus one standard deviation. The
    saturated share is the nominal rig's, as the margins are: the bound is
    one the paper's trajectory 2 meets on the paper's rig (28 %); the
    Monte-Carlo rigs saturate more (36 % at the paper's gains on eight
    samples), and there only gains that track far worse would pass."""

    def __init__(self, spec: SweepSpec, controller, duration, settings, executor, nominal):
        self.spec, self.controller = spec, controller
        self.duration, self.settings, self.executor = duration, settings, executor
        self.nominal = NominalRuns(controller, nominal, duration, settings)

    def measure(self, ev: GainEvaluation, trajectory) -> None:
        from ..sweep.engine import sweep

        nominal = GainEvaluation(dict(ev.gains), math.nan, math.nan, True)
        self.nominal.measure(nominal, trajectory)
        if nominal.failure:
            ev.failure = f"nominal rig: {nominal.failure}"
            return
        spec = robust_spec(self.spec, self.controller, trajectory, self.duration, ev.gains)
        rows = sweep(spec, self.executor, summary=False).to_pylist()
        failed = [row for row in rows if row["status"] != "ok"]
        if failed:
            ev.failure = (f"{len(failed)} of {len(rows)} samples failed; sample "
                          f"{failed[0]['sample']}: {failed[0]['message']}")
            return
        figures = [sample_objective(row, self.settings) for row in rows]
        objectives = np.array([f["objective"] for f in figures])
        for key in ("tracking_iae_mm_s", "contour_iae_mm_s", "valve_effort_V"):
            setattr(ev, key, float(np.mean([f[key] for f in figures])))
        ev.saturated_share = nominal.saturated_share
        ev.sample_objectives = objectives.tolist()
        ev.objective_mean = float(np.mean(objectives))
        ev.objective_std = float(np.std(objectives, ddof=1)) if len(objectives) > 1 else 0.0
        ev.objective = ev.objective_mean + ev.objective_std


@dc.dataclass
class MarginBounds:
    """The margin bounds a tuning keeps, and why."""

    gain_margin_db: float
    phase_margin_deg: float
    reason: str = "as asked"

    def met(self, gm: float, pm: float, stable: bool) -> bool:
        return bool(stable and gm >= self.gain_margin_db and pm >= self.phase_margin_deg)


def margin_bounds(settings: TuneSettings, default_margins) -> MarginBounds:
    """The asked bounds, or with ``settings.relative_margins`` each bound the
    defaults miss lowered to their own worst margin ``default_margins``
    ``(GM [dB], PM [deg], stable)``; an unstable default changes nothing."""
    gm, pm = settings.min_gain_margin_db, settings.min_phase_margin_deg
    d_gm, d_pm, stable = default_margins
    if not (settings.relative_margins and stable):
        return MarginBounds(gm, pm)
    lowered = []
    if d_gm < gm:
        lowered.append(f"gain margin {gm:g} -> {d_gm:.2f} dB")
        gm = d_gm
    if d_pm < pm:
        lowered.append(f"phase margin {pm:g} -> {d_pm:.2f} deg")
        pm = d_pm
    if not lowered:
        return MarginBounds(gm, pm)
    return MarginBounds(gm, pm, "the defaults' own worst, as they miss the asked bound: "
                        + ", ".join(lowered) + "; no tuned gain set is less robust than the "
                        "defaults")


class Objective:
    def __init__(self, controller, trajectory, scenario, settings, screen, runs, bounds):
        self.controller = controller
        self.bounds = bounds
        self.trajectory = trajectory
        self.scenario = scenario
        self.settings = settings
        self.screen = screen
        self.runs = runs
        self.names = _names(controller)
        self.history: list[GainEvaluation] = []
        self.cache: dict = {}

    def screened(self, gains: dict) -> GainEvaluation:
        """The candidate's linear screen (cached): margins and stability."""
        key = tuple(round(gains[n], 12) for n in self.names)
        if key not in self.cache:
            scenario = with_gains(self.scenario, gains)
            gm, pm, stable = self.screen.margins(scenario, _is_ccpm(self.controller))
            ev = GainEvaluation(dict(gains), gm, pm, stable)
            ev.feasible = self.bounds.met(gm, pm, stable)
            self.cache[key] = ev
            self.history.append(ev)
        return self.cache[key]

    def evaluate(self, gains: dict, *, reference: bool = False) -> GainEvaluation:
        """Screen and (if it passes, or as the ``reference``) simulate one candidate."""
        ev = self.screened(gains)
        if ev.simulated or not (ev.feasible or reference):
            return ev
        ev.simulated = True
        self.runs.measure(ev, self.trajectory)
        ev.feasible &= (not ev.failure
                        and ev.saturated_share <= self.settings.max_saturated_share)
        return ev

    def constraint(self) -> NonlinearConstraint:
        """Differential evolution's constraint on :meth:`margins`."""
        return NonlinearConstraint(self.margins, [self.bounds.gain_margin_db,
                                                  self.bounds.phase_margin_deg, 0.5], np.inf)

    def _gains(self, x) -> dict:
        return _to_gains(x, _is_ccpm(self.controller))

    def margins(self, x) -> np.ndarray:
        """Differential evolution's constraint: ``[GM dB, PM deg, stable]``."""
        ev = self.screened(self._gains(x))
        return np.array([min(ev.gain_margin_db, 1e3), max(min(ev.phase_margin_deg, 1e3), -1e3),
                         1.0 if ev.stable else 0.0])

    def __call__(self, x) -> float:
        """The objective, called for candidates that meet the margins; a run
        that fails or saturates too often ranks above every run that did not."""
        ev = self.evaluate(self._gains(x))
        if not ev.simulated or not math.isfinite(ev.objective):
            return 1e9
        excess = max(0.0, ev.saturated_share - self.settings.max_saturated_share)
        return ev.objective + (1e6 * (1.0 + excess) if excess > 0.0 else 0.0)


def _check_settings(settings: TuneSettings):
    checks = [("tracking_weight", settings.tracking_weight >= 0.0, ">= 0"),
              ("contour_weight", settings.contour_weight >= 0.0, ">= 0"),
              ("max_saturated_share", 0.0 <= settings.max_saturated_share <= 1.0, "in [0, 1]"),
              ("margin_poses", settings.margin_poses >= 1, ">= 1"),
              ("check_poses", settings.check_poses >= 0, ">= 0"),
              ("revert_tolerance", settings.revert_tolerance >= 0.0, ">= 0"),
              ("population", settings.population >= 2, ">= 2"),
              ("generations", settings.generations >= 0, ">= 0")]
    for field, ok, allowed in checks:
        if not ok:
            raise ValueError(f"tuning setting {field} = {getattr(settings, field)!r}: must be {allowed}")
    if settings.tracking_weight + settings.contour_weight <= 0.0:
        raise ValueError("tuning weights: tracking_weight + contour_weight must be > 0")


def _check_summary(check: MarginScreen, scenario: Scenario, controller: str) -> dict:
    """The worst margins over the check's poses, where they fall, and each
    leg's worst (over the poses)."""
    profile = check.profile(scenario, _is_ccpm(controller))
    gm = min(profile, key=lambda p: min(p[1]))
    pm = min(profile, key=lambda p: min(p[2]))
    return {"poses": len(profile), "gain_margin_db": min(gm[1]), "gain_margin_time_s": gm[0],
            "phase_margin_deg": min(pm[2]), "phase_margin_time_s": pm[0],
            "stable": all(p[3] for p in profile),
            "gain_margin_db_per_leg": np.min([p[1] for p in profile], axis=0).tolist(),
            "phase_margin_deg_per_leg": np.min([p[2] for p in profile], axis=0).tolist()}


def passes_check(objective: "Objective", ev: GainEvaluation, check: "MarginScreen | None") -> bool:
    """Whether ``ev``'s margins also hold at every pose of ``check`` (None:
    no check); a candidate that fails is marked infeasible, with the reason."""
    if check is None:
        return True
    gm, pm, stable = check.margins(with_gains(objective.scenario, ev.gains),
                                   _is_ccpm(objective.controller))
    if objective.bounds.met(gm, pm, stable):
        return True
    ev.feasible = False
    ev.failure = (f"margins at {len(check.times)} check poses: {gm:.1f} dB, {pm:.1f} deg, "
                  f"{'stable' if stable else 'unstable'}")
    return False


def _checked_best(objective: "Objective", default: GainEvaluation, check: "MarginScreen | None"):
    """The feasible candidate of lowest objective whose margins also hold at
    every pose of ``check``; the defaults when none does (the report says so)."""
    for ev in sorted((ev for ev in objective.history if ev.feasible),
                     key=lambda ev: ev.objective):
        if passes_check(objective, ev, check):
            return ev
    return default


def revert_unsupported(objective: "Objective", default: GainEvaluation, best: GainEvaluation,
                       check: "MarginScreen | None", tolerance: float):
    """``best`` with the gain changes its objective does not support undone:
    ``(evaluation, [(gain, objective)...])``.

    Step by step, each gain that still differs from ``default`` is set back
    to its default alone and the candidate evaluated as in the search (linear
    screen, run, saturated share) and at the ``check`` poses; of those that
    keep the bounds with an objective at most ``(1 + tolerance)`` times the
    lowest met so far (``best``'s or a step's: a small search's best can be
    beaten by setting a gain back), the lowest is taken (the first of
    ``objective.names`` on a tie), until none is left. The steps together
    then cost at most ``tolerance`` of the lowest objective they met."""
    current, steps, lowest, done = best, [], best.objective, set()
    while True:
        trials = []
        for name in objective.names:
            # Each gain once: a candidate the cache rounds to one met before
            # may hold its gains to the last digit only.
            if name in done or current.gains[name] == default.gains[name]:
                continue
            ev = objective.evaluate({**current.gains, name: default.gains[name]})
            if (ev.feasible and ev.objective <= lowest * (1.0 + tolerance)
                    and passes_check(objective, ev, check)):
                trials.append((ev.objective, len(trials), name, ev))
        if not trials:
            return current, steps
        value, _, name, current = min(trials)
        steps.append((name, value))
        done.add(name)
        lowest = min(lowest, value)


def tune(controller: str, trajectory, scenario: Scenario, *, duration: float | None = None,
         settings: TuneSettings | None = None, held_out=None, robust: SweepSpec | None = None,
         executor=None) -> TuneResult:
    """Tune ``controller``'s gains on ``trajectory`` (1, 2, a motion's name
    placed about the rig's home, a file or a Trajectory) for ``duration`` [s]
    (default the scenario's, or the sweep's with ``robust``).

    Parameters
    ----------
    controller : str
        A variant name or alias; velocity variants tune ``K_p`` only.
    scenario : Scenario
        The nominal rig: its gains are the defaults, its linear loop gives
        the margins, and without ``robust`` it is the rig every run uses.
    settings : TuneSettings
        Weights, margin and saturation bounds, seed and search size.
    held_out : list of trajectories, optional
        Run with the default and the tuned gains after the search (default:
        on the paper's support the other paper trajectory and
        :func:`held_out_path`, on any other rig the other shipped motions),
        on the same rigs as the search.
    robust : SweepSpec, optional
        A sweep (:func:`hpm.analysis.sweep.spec.load_sweep`) whose samples
        every candidate runs on; the objective is their mean plus one
        standard deviation, while the margins and the saturation bound stay
        the nominal rig's (``scenario``). Its controllers and trajectories
        are replaced by ``controller`` and ``trajectory``.
    executor : concurrent.futures.Executor, optional
        Where the robust form's runs execute (default: local processes over
        the cores, :func:`hpm.analysis.execution.executors.open_executor`).

    Returns
    -------
    TuneResult
        The default's and the best candidate's evaluations, every candidate
        tried, and the held-out runs.
    """
    settings = TuneSettings() if settings is None else settings
    _check_settings(settings)
    name = controller_name(controller)
    traj = resolve_path(trajectory, scenario)
    held_out = _held_out_paths(traj, held_out, scenario)
    if robust is None:
        duration = scenario.simulation.duration_s if duration is None else float(duration)
        _check_paths([traj, *held_out], scenario, duration)
        return _tune(name, traj, scenario, duration, settings, held_out,
                     NominalRuns(name, scenario, duration, settings))
    robust = robust_spec(robust, name, traj, duration)  # refuses a sweep that varies gains
    _check_paths([traj, *held_out], scenario, robust.duration_s)
    with contextlib.ExitStack() as stack:
        if executor is None:
            from ..execution.executors import open_executor

            executor = stack.enter_context(open_executor())
        runs = RobustRuns(robust, name, robust.duration_s, settings, executor, scenario)
        return _tune(name, traj, scenario, robust.duration_s, settings, held_out, runs, robust)


def _tune(name: str, traj: Trajectory, scenario: Scenario, duration: float,
          s: TuneSettings, held_out, runs, robust=None) -> TuneResult:
    """The search (differential evolution under the margins), the check of
    its best at more poses, the revert step and the held-out runs."""
    ccpm = _is_ccpm(name)
    screen = MarginScreen(scenario, traj, duration, s.margin_poses, ccpm=ccpm)
    # The check's poses hold the search's: a candidate that passes the check
    # passes the search's screen.
    check = (MarginScreen(scenario, traj, duration, s.check_poses, ccpm=ccpm,
                          extra_times=screen.times) if s.check_poses else None)
    bounds = margin_bounds(s, (check or screen).margins(scenario, ccpm))
    objective = Objective(name, traj, scenario, s, screen, runs, bounds)
    default = objective.evaluate(gains_of(scenario, name), reference=True)
    box = list(_search(name).values())
    x0 = np.clip(_to_search(default.gains, ccpm), [b[0] for b in box], [b[1] for b in box])
    # Feasibility rules (Lampinen): a candidate meeting the margins beats one
    # that does not, two that do not compare by how far they miss. Generation
    # 0 is the initial population alone.
    differential_evolution(objective, box, seed=s.seed, popsize=s.population,
                           maxiter=s.generations, x0=x0, polish=False, init="sobol",
                           updating="deferred", tol=0.0, constraints=objective.constraint())
    searched = _checked_best(objective, default, check)
    best, reverted = searched, []
    if searched is not default and s.revert_tolerance > 0.0:
        best, reverted = revert_unsupported(objective, default, searched, check,
                                            s.revert_tolerance)
    result = TuneResult(name, traj.name, scenario, s, default, best, objective.history,
                        duration_s=duration, robust=robust, bounds=bounds, searched=searched,
                        reverted=reverted)
    result.checked = {label: _check_summary(check or screen, with_gains(scenario, ev.gains),
                                            name) for label, ev in labelled(result)}
    result.held_out = _held_out_runs(traj, held_out, runs, default, best)
    return result


def _held_out_paths(traj: Trajectory, held_out, scenario: Scenario) -> list:
    """The held-out paths: as given; on the paper's support the other paper
    trajectory and :func:`held_out_path`; on any other rig the shipped
    motions (scenarios/motions) but the tuning path, about its home."""
    if held_out is not None:
        return [resolve_path(path, scenario) for path in held_out]
    if scenario.rig.coordinates == PaperTrajectory.coordinates:
        other = {"1": 2, "2": 1}.get(traj.name)
        return ([resolve_trajectory(other)] if other else []) + [held_out_path()]
    return [resolve_path(name, scenario) for name in motion_names() if name != traj.name]


def _check_paths(paths, scenario: Scenario, duration: float) -> None:
    """The run length and every path the tuning runs, checked before its
    search: a path that leaves the workspace would end the tuning at its
    held-out runs."""
    validate_duration(duration, scenario)
    for path in paths:
        check_trajectory(path, scenario, duration)


def _held_out_runs(traj: Trajectory, held_out, runs, default, best) -> list[dict]:
    """The default and the tuned gains on each held-out path."""
    rows = []
    for path in held_out:
        row = {"trajectory": path.name}
        for label, gains in (("default", default.gains), ("tuned", best.gains)):
            ev = GainEvaluation(dict(gains), math.nan, math.nan, True, simulated=True)
            runs.measure(ev, path)
            row[label] = ev
        row["change"] = row["tuned"].objective / row["default"].objective - 1.0
        rows.append(row)
    return rows


def labelled(result: TuneResult) -> list:
    """``(label, evaluation)`` of the defaults, the search's best when some
    of its changes were reverted, and the tuned gains."""
    rows = [("default", result.default)]
    if result.reverted:
        rows.append(("searched", result.searched))
    return rows + [("tuned", result.best)]


def pareto_front(evaluations) -> list:
    """The simulated feasible evaluations no other one beats on tracking,
    contour error and valve effort at once."""
    points = [ev for ev in evaluations if ev.feasible]
    keys = [np.array([ev.tracking_iae_mm_s, ev.contour_iae_mm_s, ev.valve_effort_V])
            for ev in points]
    front = []
    for i, a in enumerate(keys):
        dominated = any(np.all(b <= a) and np.any(b < a) for j, b in enumerate(keys) if j != i)
        if not dominated:
            front.append(points[i])
    return front


