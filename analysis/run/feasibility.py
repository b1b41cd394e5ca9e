"""What a desired motion asks of each leg, against the rig's limits, from the
motion alone (no simulation); and the warnings of runs that finish but could
not do what was asked.

Per controller sample and leg (:func:`required_motion`): the length and its
rate (inverse kinematics), the axial force the rig's inverse dynamics
requires (inertia, gravity and the paper support's counterbalance; the seals'
friction is excluded), the flow ``A l_dot`` and the load pressure ``F / A``
of the equal-area cylinder, and the feedforward valve command of eq. 23, ``u =
k1 l_dot + k2 F``, with the rig's valve (:func:`hpm.plant.valves.rig_valve`).
Each is judged against its limit (:func:`violations`): the stroke, the force
the supply pressure holds (``A P_s``), the valve's flow at full command and
no load, the valve's command range, and the distance from a singularity;
:func:`first_binding` says which binds first, where and when.

A path can ask for more than the valves can command (the paper's own
trajectory 2 does on cylinder 1), and a finished run can spend much of its
time saturated or on an end stop. Neither is refused; each is warned of
(:func:`trajectory_warnings`, :func:`run_warnings`).
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np

from hpm.plant.dynamics import RigDynamicsModel, inverse_dynamics
from hpm.plant.errors import TrajectoryError, excerpt
from hpm.plant.kinematics import inverse_kinematics, length_rates, mechanism, singularity
from hpm.plant.loads import stall_force
from hpm.plant.parameters import Geometry, Scenario
from hpm.plant.valves import LinearValve, rig_valve
from hpm.systems.trajectories import check_rig_and_path

from .metrics import end_stop_contact, saturated_share

__all__ = ["WARN_SHARE", "LIMITS", "FRICTION_NOTE", "Limits", "Requirement", "Binding",
           "sample_times", "run_duration", "required_motion", "violations", "first_binding", "binding_line",
           "desired_command_share", "trajectory_warnings", "run_warnings"]

# Share of samples above which a limit exceeded is worth a warning.
WARN_SHARE = 0.05

# Each limit by its key, and what a message calls it.
LIMITS = {
    "stroke_lower": "the lower stroke",
    "stroke_upper": "the upper stroke",
    "force": "the force at supply pressure",
    "flow": "the valve's flow at full command",
    "command": "the valve's command range",
    "singularity": "the distance from a singularity",
}

FRICTION_NOTE = ("the forces are inertia, gravity and the support's counterbalance: the seals' "
                 "friction is excluded (it would add to the force, the pressure and the command)")


@dc.dataclass(frozen=True)
class Limits:
    """The rig's limits per leg: ``min_lengths``/``max_lengths`` [m],
    ``stall_force`` ``A P_s`` [N], ``supply_pressure`` [Pa], ``flow_limit``
    [m^3/s] (the valve's flow at full command and no load), ``command_limit``
    [V]; the singularity measure's ``singularity_name``, its limit and
    whether a pose is bad ``below`` it (``|det J|``) or above it (the scaled
    Jacobian's condition number)."""

    min_lengths: np.ndarray
    max_lengths: np.ndarray
    stall_force: float
    supply_pressure: float
    flow_limit: np.ndarray
    command_limit: float
    singularity_name: str
    singularity_limit: float
    singularity_below: bool

    @classmethod
    def of(cls, scenario: Scenario) -> "Limits":
        rig = scenario.rig
        m, valve = mechanism(rig), rig_valve(rig)
        paper = isinstance(rig.geometry, Geometry)
        return cls(m.min_lengths, m.max_lengths, stall_force(rig.cylinder),
                   rig.cylinder.supply_pressure_Pa, valve.flow_limit, valve.command_limit,
                   "abs_det_jacobian" if paper else "condition_number",
                   rig.geometry.min_abs_det_jacobian if paper
                   else rig.geometry.max_condition_number, paper)


@dc.dataclass(frozen=True)
class Requirement:
    """What the motion ``trajectory`` asks of scenario ``scenario``'s legs at
    the times ``t`` (n,) [s]: per sample and leg (n, N) ``lengths`` [m],
    ``rates`` [m/s], ``forces`` [N] (the actuator's axial force on the rod,
    extension positive), ``flows`` [m^3/s], ``pressures`` [Pa] and
    ``commands`` [V]; per sample the singularity measure ``nearness`` and
    whether it is past its limit (``singular``); the ``limits`` and the
    ``valve``'s linear law (its ``k1`` [V s/m], ``k2`` [V/N] and the piston's
    ``area`` [m^2])."""

    scenario: str
    trajectory: str
    t: np.ndarray
    lengths: np.ndarray
    rates: np.ndarray
    forces: np.ndarray
    flows: np.ndarray
    pressures: np.ndarray
    commands: np.ndarray
    nearness: np.ndarray
    singular: np.ndarray
    limits: Limits
    valve: LinearValve

    @property
    def legs(self) -> int:
        return self.lengths.shape[-1]


def sample_times(duration: float, period: float, max_samples: int | None = None) -> np.ndarray:
    """The controller's sample instants ``k T`` over ``[0, duration]``; past
    ``max_samples`` that many instants evenly spaced (an estimate)."""
    samples = int(np.floor(duration / period + 1e-9)) + 1
    if max_samples is not None and samples > max_samples:
        return np.linspace(0.0, duration, max_samples)
    return np.arange(samples) * period


def run_duration(trajectory, scenario: Scenario, duration: float | None = None) -> float:
    """``duration`` [s] when given, else the motion's own, else the scenario's
    run length."""
    if duration is not None:
        return float(duration)
    return getattr(trajectory, "duration_s", None) or scenario.simulation.duration_s


def _check_finite(trajectory, q) -> None:
    if not np.all(np.isfinite(q)):
        raise TrajectoryError(f"trajectory {excerpt(trajectory.name)}: a pose that is not "
                              "finite")


def required_motion(trajectory, scenario: Scenario, duration: float | None = None, *,
                    max_samples: int | None = None, chunk: int = 4096) -> Requirement:
    """What following ``trajectory`` exactly asks of each leg of
    ``scenario``'s rig at each controller sample over ``duration`` [s]
    (default: the motion's own duration, else the scenario's run length).
    Raises :class:`TrajectoryError` for a path that does not give the rig's
    coordinates."""
    rig = scenario.rig
    t = sample_times(run_duration(trajectory, scenario, duration),
                     scenario.controller.sample_period_s, max_samples)
    check_rig_and_path(scenario, trajectory)
    model, valve = RigDynamicsModel.from_rig(rig), rig_valve(rig)
    parts = []
    for start in range(0, len(t), chunk):
        q, q_dot, q_ddot = (np.asarray(x, float)
                            for x in trajectory.evaluate(t[start:start + chunk]))
        _check_finite(trajectory, q)
        bad, nearness, _ = singularity(q, rig)
        parts.append((inverse_kinematics(q, rig), length_rates(q, q_dot, rig),
                      inverse_dynamics(model, q, q_dot, q_ddot), nearness, bad))
    lengths, rates, forces, nearness, bad = (np.concatenate(p) for p in zip(*parts))
    return Requirement(scenario.name, trajectory.name, t, lengths, rates, forces,
                       valve.area * rates, forces / valve.area, valve.command(rates, forces),
                       nearness, bad, Limits.of(scenario), valve)


def violations(req: Requirement) -> dict:
    """Each limit's key -> where it does not hold, (n, N) per leg; the
    singularity's (n, 1), for the pose."""
    lim = req.limits
    return {"stroke_lower": req.lengths < lim.min_lengths,
            "stroke_upper": req.lengths > lim.max_lengths,
            "force": np.abs(req.forces) > lim.stall_force,
            "flow": np.abs(req.flows) > lim.flow_limit,
            "command": np.abs(req.commands) > lim.command_limit,
            "singularity": req.singular[:, None]}


@dc.dataclass(frozen=True)
class Binding:
    """The first sample at which a limit does not hold: its ``index`` and
    ``t_s``, and each limit that binds there with the legs it binds on (1 up;
    an empty tuple for the pose's singularity), the legs' values and the
    limit: ``items = ((key, legs, values, bound), ...)``."""

    index: int
    t_s: float
    items: tuple


def first_binding(req: Requirement) -> Binding | None:
    """Which limits bind first, on which legs and when; None when all hold."""
    flags = violations(req)
    anywhere = np.zeros(len(req.t), bool)
    for flag in flags.values():
        anywhere |= flag.any(axis=-1)
    if not anywhere.any():
        return None
    k = int(np.argmax(anywhere))
    lim = req.limits
    values = {"stroke_lower": (req.lengths, lim.min_lengths),
              "stroke_upper": (req.lengths, lim.max_lengths),
              "force": (req.forces, np.full(req.legs, lim.stall_force)),
              "flow": (req.flows, lim.flow_limit),
              "command": (req.commands, np.full(req.legs, lim.command_limit))}
    items = []
    for key, flag in flags.items():
        legs = np.flatnonzero(flag[k])
        if not legs.size:
            continue
        if key == "singularity":
            items.append((key, (), (float(req.nearness[k]),), lim.singularity_limit))
            continue
        value, bound = values[key]
        items.append((key, tuple(int(i) + 1 for i in legs), tuple(float(v) for v in value[k, legs]),
                      tuple(float(b) for b in np.broadcast_to(bound, req.legs)[legs])))
    return Binding(k, float(req.t[k]), tuple(items))


def _legs_text(legs) -> str:
    """``"leg 3"``, ``"legs 1, 4"``, ``"legs 1-6"``."""
    legs = list(legs)
    if len(legs) == 1:
        return f"leg {legs[0]}"
    if len(legs) > 2 and legs == list(range(legs[0], legs[-1] + 1)):
        return f"legs {legs[0]}-{legs[-1]}"
    return "legs " + ", ".join(map(str, legs))


_UNITS = {"stroke_lower": ("m", 1.0), "stroke_upper": ("m", 1.0), "force": ("N", 1.0),
          "flow": ("l/min", 6.0e4), "command": ("V", 1.0)}


def binding_line(req: Requirement, binding: Binding) -> str:
    """One line: the limits, the legs and the time at which the motion first
    asks more than the rig gives."""
    parts = []
    for key, legs, values, bound in binding.items:
        if key == "singularity":
            says = "below" if req.limits.singularity_below else "above"
            parts.append(f"the pose is near a singularity ({req.limits.singularity_name} "
                         f"{values[0]:.4g}, {says} {bound:g})")
            continue
        unit, scale = _UNITS[key]
        worst = int(np.argmax(np.abs(values)))
        value = f"{values[worst] * scale:.5g} {unit}"
        parts.append(f"{LIMITS[key]} ({abs(bound[worst]) * scale:.4g} {unit}) on "
                     f"{_legs_text(legs)}: " + (value if len(legs) == 1
                                               else f"{value} on leg {legs[worst]}"))
    return (f"trajectory {excerpt(req.trajectory)} on {excerpt(req.scenario)} does not hold at "
            f"t = {binding.t_s:.2f} s: " + "; ".join(parts))


def desired_command_share(trajectory, scenario: Scenario, duration: float,
                          max_samples: int = 20_001) -> np.ndarray:
    """Per leg, the share of controller samples at which following the path
    exactly needs a valve command beyond its range (:func:`required_motion`;
    runs longer than ``max_samples`` samples are judged on that many evenly
    spaced instants, an estimate within about 1 % of the share)."""
    req = required_motion(trajectory, scenario, duration, max_samples=max_samples)
    return violations(req)["command"].mean(axis=0)


def _cylinders(shares) -> tuple[str, str]:
    """("cylinders 1, 3", "20 %, 8 %") of the cylinders above :data:`WARN_SHARE`."""
    over = [(i, s) for i, s in enumerate(shares) if s is not None and s > WARN_SHARE]
    word = "cylinder" if len(over) == 1 else "cylinders"
    return (f"{word} {', '.join(str(i + 1) for i, _ in over)}",
            ", ".join(f"{s:.0%}" for _, s in over)) if over else ("", "")


def trajectory_warnings(trajectory, scenario: Scenario, duration: float) -> list[str]:
    """A line for each limit of the valves and the supply (command, flow,
    force) that the desired path exceeds on some cylinder in more than
    :data:`WARN_SHARE` of its samples (:func:`required_motion`)."""
    req = required_motion(trajectory, scenario, duration, max_samples=20_001)
    flags = violations(req)
    name = f"trajectory '{trajectory.name}' on '{scenario.name}'"
    asks = {"command": f"more than the valve's {req.limits.command_limit:g} V",
            "flow": "more flow than the valve passes at full command",
            "force": f"more force than the supply holds ({req.limits.stall_force:.4g} N)"}
    lines = []
    for key, text in asks.items():
        which, shares = _cylinders(flags[key].mean(axis=0))
        if which:
            lines.append(f"{name} needs {text} on {which} ({shares} of samples): the run will "
                         "lag there")
    return lines


def run_warnings(metrics: dict, log) -> list[str]:
    """Lines for a finished run that was saturated in more than
    :data:`WARN_SHARE` of its samples or touched an end stop (from
    ``metrics``, else from the log)."""
    share = metrics.get("saturated_share")
    share = saturated_share(log).tolist() if share is None else share
    contact = metrics.get("end_stop_contact")
    contact = end_stop_contact(log).tolist() if contact is None else contact
    name = f"{log.controller} on trajectory {log.trajectory} ({log.scenario})"
    lines = []
    which, shares = _cylinders(share)
    if which:
        lines.append(f"{name}: the valve command of {which} was saturated in {shares} of samples")
    hits = [str(i + 1) for i, hit in enumerate(contact) if hit]
    if hits:
        lines.append(f"{name}: {'cylinder' if len(hits) == 1 else 'cylinders'} "
                     f"{', '.join(hits)} reached an end stop")
    return lines
