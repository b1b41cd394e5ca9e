"""Gain tuning: the valve law's ``K_p`` and the CCPM's ``K_v``, ``K_iv`` and
integral limit, for a weighted sum of tracking and contour IAE.

Each candidate is screened first by the linear analysis
(:mod:`hpm.analysis.linear`) at poses along the trajectory: the sampled
loop must close stable with a gain margin and a phase margin at least the
bounds on every cylinder. Only then is it simulated; a run whose valve
commands saturate in more than the allowed share of samples (any cylinder)
is infeasible. Candidates are searched by SciPy's differential evolution
with the margins as its constraints, seeded (so a tuning is reproduced from
its seed), with the scenario's own gains in the first population.
"""

from __future__ import annotations

import dataclasses as dc
import json
import math
from pathlib import Path

import numpy as np
from scipy.optimize import NonlinearConstraint, differential_evolution

from hpm.diagrams.variants import controller_name
from hpm.plant.parameters import Scenario
from hpm.systems.trajectories import Trajectory, WaypointTrajectory

from . import linear
from .metrics import contour_iae_mm_s, iae_mm_s, saturated_share
from .simulate import SimulationError, resolve_trajectory, simulate

__all__ = [
    "GAINS",
    "SEARCH",
    "TuneSettings",
    "Evaluation",
    "TuneResult",
    "held_out_path",
    "with_gains",
    "gains_of",
    "linear_screen",
    "tune",
    "write_tuning",
]

# The tuned gains (units in the names).
GAINS = ("kp_per_s", "kv_per_s", "kiv_per_s2", "integral_limit_m_s")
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
    # Poses along the trajectory where the margins are checked (the
    # mid-points of as many equal stretches of the run).
    margin_poses: int = 4
    seed: int = 0
    # Differential evolution: population per gain, generations.
    population: int = 5
    generations: int = 6


@dc.dataclass
class Evaluation:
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


@dc.dataclass
class TuneResult:
    controller: str
    trajectory: str
    scenario: Scenario
    settings: TuneSettings
    default: Evaluation
    best: Evaluation
    history: list
    held_out: list = dc.field(default_factory=list)

    def tuned_scenario(self) -> Scenario:
        return with_gains(self.scenario, self.best.gains)


def held_out_path() -> WaypointTrajectory:
    """A waypoint path neither tuning trajectory contains: lift, tilt about
    both axes in turn, come back (10 s)."""
    times = [0.0, 2.0, 4.0, 6.0, 8.0, 10.0]
    poses = [[0.62, 0.0, 0.0], [0.68, 0.12, 0.0], [0.72, 0.0, 0.12], [0.70, -0.12, -0.05],
             [0.66, 0.05, -0.12], [0.64, 0.0, 0.0]]
    return WaypointTrajectory(times, poses, name="held_out_waypoints")


def _names(controller: str) -> list:
    return list(GAINS) if controller.startswith("ccpm") else ["kp_per_s"]


def _search(controller: str) -> dict:
    return SEARCH["ccpm" if controller.startswith("ccpm") else "velocity"]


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


class _Screen:
    """The rig linearised at poses along a trajectory, with the path's tangents."""

    def __init__(self, scenario: Scenario, trajectory: Trajectory, duration: float, count: int,
                 *, ccpm: bool):
        # Mid-points of equal stretches: a waypoint path stands still at its ends.
        times = (np.arange(count) + 0.5) * duration / count
        q = trajectory.evaluate(times)[0]
        self.models = [linear.rig_linear_model(scenario, pose) for pose in q]
        self.tangents = ([linear.path_tangent(trajectory, scenario.rig.geometry, t) for t in times]
                         if ccpm else [None] * count)

    def margins(self, scenario: Scenario, ccpm: bool):
        """``(min gain margin [dB], min phase margin [deg], all closed loops stable)``."""
        gains, phases, stable = [], [], True
        for model, tangent in zip(self.models, self.tangents):
            controller = linear.controller_model(scenario, ccpm=ccpm, tangent=tangent)
            result = linear.loop_summary(model, controller)
            stable &= result["stable"]
            gains.append(min(result["gain_margin_db"]))
            phases.append(min(result["phase_margin_deg"]))
        return float(min(gains)), float(min(phases)), bool(stable)


def linear_screen(scenario: Scenario, controller: str, trajectory, duration: float,
                  count: int = 4):
    """Margins of ``controller`` at ``count`` poses along ``trajectory``:
    ``(min gain margin [dB], min phase margin [deg], stable)``."""
    ccpm = controller_name(controller).startswith("ccpm")
    screen = _Screen(scenario, resolve_trajectory(trajectory), duration, count, ccpm=ccpm)
    return screen.margins(scenario, ccpm)


def _measure(ev: Evaluation, log, settings: TuneSettings) -> None:
    """Fill ``ev`` from a run's ``log``: IAEs, valve effort, saturation, objective."""
    ev.tracking_iae_mm_s = float(np.mean(iae_mm_s(log)))
    ev.contour_iae_mm_s = contour_iae_mm_s(log)
    u = log.columns("u1_V", "u2_V", "u3_V")[1:]
    ev.valve_effort_V = float(np.sqrt(np.mean(u ** 2)))
    ev.saturated_share = float(np.max(saturated_share(log)))
    ev.objective = (settings.tracking_weight * ev.tracking_iae_mm_s
                    + settings.contour_weight * ev.contour_iae_mm_s)


class _Objective:
    def __init__(self, controller, trajectory, scenario, duration, settings, screen):
        self.controller = controller
        self.trajectory = trajectory
        self.scenario = scenario
        self.duration = duration
        self.settings = settings
        self.screen = screen
        self.names = _names(controller)
        self.history: list[Evaluation] = []
        self.cache: dict = {}

    def screened(self, gains: dict) -> Evaluation:
        """The candidate's linear screen (cached): margins and stability."""
        key = tuple(round(gains[n], 12) for n in self.names)
        if key not in self.cache:
            scenario = with_gains(self.scenario, gains)
            gm, pm, stable = self.screen.margins(scenario, self.controller.startswith("ccpm"))
            ev = Evaluation(dict(gains), gm, pm, stable)
            s = self.settings
            ev.feasible = gm >= s.min_gain_margin_db and pm >= s.min_phase_margin_deg and stable
            self.cache[key] = ev
            self.history.append(ev)
        return self.cache[key]

    def evaluate(self, gains: dict, *, reference: bool = False) -> Evaluation:
        """Screen and (if it passes, or as the ``reference``) simulate one candidate."""
        ev = self.screened(gains)
        if ev.simulated or not (ev.feasible or reference):
            return ev
        ev.simulated = True
        try:
            log = simulate(self.controller, self.trajectory, with_gains(self.scenario, gains),
                           self.duration)
        except SimulationError as err:
            ev.failure = err.what
            ev.feasible = False
            return ev
        _measure(ev, log, self.settings)
        ev.feasible &= ev.saturated_share <= self.settings.max_saturated_share
        return ev

    def _gains(self, x) -> dict:
        return _to_gains(x, self.controller.startswith("ccpm"))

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
              ("population", settings.population >= 2, ">= 2"),
              ("generations", settings.generations >= 0, ">= 0")]
    for field, ok, allowed in checks:
        if not ok:
            raise ValueError(f"tuning setting {field} = {getattr(settings, field)!r}: must be {allowed}")
    if settings.tracking_weight + settings.contour_weight <= 0.0:
        raise ValueError("tuning weights: tracking_weight + contour_weight must be > 0")


def tune(controller: str, trajectory, scenario: Scenario, *, duration: float | None = None,
         settings: TuneSettings | None = None, held_out=None) -> TuneResult:
    """Tune ``controller``'s gains on ``trajectory`` (1, 2 or a Trajectory)
    for ``duration`` [s] (default the scenario's).

    Parameters
    ----------
    controller : str
        A variant name or alias; velocity variants tune ``K_p`` only.
    settings : TuneSettings
        Weights, margin and saturation bounds, seed and search size.
    held_out : list of trajectories, optional
        Run with the default and the tuned gains after the search (default:
        the other paper trajectory and :func:`held_out_path`).

    Returns
    -------
    TuneResult
        The default's and the best candidate's evaluations, every candidate
        tried, and the held-out runs.
    """
    settings = TuneSettings() if settings is None else settings
    _check_settings(settings)
    name = controller_name(controller)
    traj = resolve_trajectory(trajectory)
    duration = scenario.simulation.duration_s if duration is None else float(duration)
    screen = _Screen(scenario, traj, duration, settings.margin_poses,
                     ccpm=name.startswith("ccpm"))
    objective = _Objective(name, traj, scenario, duration, settings, screen)
    default = objective.evaluate(gains_of(scenario, name), reference=True)
    bounds = list(_search(name).values())
    x0 = np.clip(_to_search(default.gains, name.startswith("ccpm")), [b[0] for b in bounds],
                 [b[1] for b in bounds])
    # Feasibility rules (Lampinen): a candidate meeting the margins beats one
    # that does not, two that do not compare by how far they miss. Generation
    # 0 is the initial population alone.
    s = settings
    bound = NonlinearConstraint(objective.margins, [s.min_gain_margin_db,
                                                    s.min_phase_margin_deg, 0.5], np.inf)
    differential_evolution(objective, bounds, seed=s.seed, popsize=s.population,
                           maxiter=s.generations, x0=x0, polish=False, init="sobol",
                           updating="deferred", tol=0.0, constraints=bound)
    feasible = [ev for ev in objective.history if ev.feasible]
    # Without a feasible candidate the defaults stand (the report says so).
    best = min(feasible, key=lambda ev: ev.objective) if feasible else default
    result = TuneResult(name, traj.name, scenario, settings, default, best, objective.history)
    if held_out is None:
        other = {"1": 2, "2": 1}.get(traj.name)
        held_out = ([resolve_trajectory(other)] if other else []) + [held_out_path()]
    for path in held_out:
        row = {"trajectory": path.name}
        for label, gains in (("default", default.gains), ("tuned", best.gains)):
            ev = Evaluation(dict(gains), math.nan, math.nan, True, simulated=True)
            try:
                log = simulate(name, path, with_gains(scenario, gains), duration)
                _measure(ev, log, settings)
            except SimulationError as err:
                ev.failure = err.what
            row[label] = ev
        row["change"] = row["tuned"].objective / row["default"].objective - 1.0
        result.held_out.append(row)
    return result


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


def _evaluation_dict(ev: Evaluation) -> dict:
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
            for k, v in dc.asdict(ev).items()}


def _pareto_figure(result: TuneResult, path: Path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    points = [ev for ev in result.history if ev.feasible]
    front = pareto_front(result.history)
    fig, ax = plt.subplots(figsize=(7, 5))
    if points:
        scatter = ax.scatter([p.tracking_iae_mm_s for p in points],
                             [p.contour_iae_mm_s for p in points],
                             c=[p.valve_effort_V for p in points], cmap="viridis", s=18)
        fig.colorbar(scatter, ax=ax, label="valve effort, RMS command [V]")
    ax.scatter([p.tracking_iae_mm_s for p in front], [p.contour_iae_mm_s for p in front],
               facecolors="none", edgecolors="k", s=60, label="Pareto front (3 objectives)")
    default_label = "default" if result.default.feasible else "default (outside the bounds)"
    for ev, marker, label in ((result.default, "s", default_label), (result.best, "*", "tuned")):
        ax.scatter([ev.tracking_iae_mm_s], [ev.contour_iae_mm_s], marker=marker, s=140,
                   color="tab:red", edgecolors="k", label=label, zorder=3)
    ax.set_xlabel("tracking IAE, mean of cylinders [mm s]")
    ax.set_ylabel("contour IAE [mm s]")
    ax.set_title(f"{result.controller} on trajectory {result.trajectory}: feasible candidates")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _report(result: TuneResult) -> str:
    s = result.settings
    d, b = result.default, result.best
    lines = [f"# Tuning: {result.controller} on trajectory {result.trajectory} "
             f"({result.scenario.name})", "",
             f"Objective: {s.tracking_weight:g} x mean tracking IAE + {s.contour_weight:g} x "
             f"contour IAE [mm s]; gain margin >= {s.min_gain_margin_db:g} dB, phase margin >= "
             f"{s.min_phase_margin_deg:g} deg at {s.margin_poses} poses along the path; "
             f"saturated share <= {s.max_saturated_share:.0%}. Differential evolution, seed "
             f"{s.seed}, {len(result.history)} candidates.", "",
             "| | " + " | ".join(d.gains) + " | objective | tracking IAE | contour IAE | "
             "GM [dB] | PM [deg] | saturated | feasible |",
             "|---|" + "---|" * (len(d.gains) + 7)]
    for label, ev in (("default", d), ("tuned", b)):
        lines.append(f"| {label} | " + " | ".join(f"{v:.4g}" for v in ev.gains.values())
                     + f" | {ev.objective:.2f} | {ev.tracking_iae_mm_s:.2f} | "
                     f"{ev.contour_iae_mm_s:.2f} | {ev.gain_margin_db:.1f} | "
                     f"{ev.phase_margin_deg:.1f} | {ev.saturated_share:.1%} | "
                     f"{'yes' if ev.feasible else 'no'} |")
    if not b.feasible:
        lines += ["", "No candidate met the bounds: the defaults stand."]
    lines += ["", "Held-out runs (same objective):", "",
              "| trajectory | default | tuned | change |", "|---|---|---|---|"]
    for row in result.held_out:
        lines.append(f"| {row['trajectory']} | {row['default'].objective:.2f} | "
                     f"{row['tuned'].objective:.2f} | {row['change']:+.1%} |")
    return "\n".join(lines) + "\n"


def write_tuning(result: TuneResult, out) -> dict:
    """``out/tuned.yaml`` (the scenario with the tuned gains), ``out/tuning.json``,
    ``out/report.md`` and ``out/pareto.png``; returns the JSON's content."""
    from pydrake.common.yaml import yaml_dump_typed

    from .io import atomic_write_text

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    tuned = result.tuned_scenario()
    tuned = dc.replace(tuned, name=f"{result.scenario.name}_tuned_{result.controller}")
    atomic_write_text(out / "tuned.yaml", yaml_dump_typed(tuned))
    _pareto_figure(result, out / "pareto.png")
    content = {
        "controller": result.controller,
        "trajectory": result.trajectory,
        "scenario": result.scenario.name,
        "settings": dc.asdict(result.settings),
        "default": _evaluation_dict(result.default),
        "tuned": _evaluation_dict(result.best),
        "pareto_front": [_evaluation_dict(ev) for ev in pareto_front(result.history)],
        "held_out": [{"trajectory": row["trajectory"], "default": _evaluation_dict(row["default"]),
                      "tuned": _evaluation_dict(row["tuned"]),
                      "change": row["change"] if math.isfinite(row["change"]) else None}
                     for row in result.held_out],
        "candidates": [_evaluation_dict(ev) for ev in result.history],
    }
    atomic_write_text(out / "tuning.json", json.dumps(content, indent=2, allow_nan=False))
    atomic_write_text(out / "report.md", _report(result))
    return content
