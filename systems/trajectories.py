"""Desired platform paths ``q(t)`` (the paper's ``(z, alpha, beta)``, or any
rig's coordinates) with exact derivatives.

All trajectories evaluate vectorised: ``evaluate(t)`` takes a scalar or an
array of times and returns ``(q, q_dot, q_ddot)``, each ``(..., k)`` for the
``k`` coordinates it gives (named by its ``coordinates`` where it knows them).
Motions, sums of sines about a rig's home, are in :mod:`hpm.systems.motions`.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Callable

import numpy as np

from hpm.plant.errors import TrajectoryError, excerpt
from hpm.plant.parameters import COORDINATES

__all__ = [
    "Trajectory",
    "PaperTrajectory",
    "CallableTrajectory",
    "WaypointTrajectory",
    "load_waypoints",
    "resolve_trajectory",
    "as_plain_data",
    "check_rig_and_path",
    "TrajectoryError",
    "WaypointFileError",
]


class WaypointFileError(TrajectoryError):
    """A waypoint file that cannot be used: names the file, the field, the
    value and what is allowed."""


class Trajectory:
    """Base class: subclasses implement :meth:`evaluate`; ``coordinates``
    names what ``q`` holds, where the trajectory knows it (else None)."""

    name = "trajectory"
    coordinates = None

    def evaluate(self, t):
        raise NotImplementedError

    def document(self) -> dict | None:
        """The trajectory as a file's plain data that :func:`resolve_trajectory`
        reads back to the same path, or None where it has no file form (a
        Python function)."""
        return None

    def __call__(self, t):
        return self.evaluate(t)


class PaperTrajectory(Trajectory):
    """Section 5.3 (lengths in mm, angles in rad, t in s in the paper):

    1. ``z = 600 + 10 t``, ``alpha = 0``, ``beta = (pi/18) sin(0.4 pi t)`` (slow)
    2. ``z = 650 + 5 t``, ``alpha = (pi/16) cos(1.2 pi t)``,
       ``beta = (pi/16) sin(1.2 pi t)`` (fast)
    """

    _TABLE = {
        # z0 [m], z rate [m/s], alpha (amp, omega, phase), beta (amp, omega, phase)
        1: (0.600, 0.010, (0.0, 0.4 * math.pi, 0.0), (math.pi / 18, 0.4 * math.pi, 0.0)),
        2: (0.650, 0.005, (math.pi / 16, 1.2 * math.pi, math.pi / 2),
            (math.pi / 16, 1.2 * math.pi, 0.0)),
    }

    coordinates = ("z", "alpha", "beta")

    def __init__(self, number: int):
        if number not in self._TABLE:
            raise TrajectoryError(f"trajectory = {number!r}: the paper has trajectories 1 and 2")
        self.number = number
        self.name = str(number)

    def evaluate(self, t):
        t = np.asarray(t, dtype=float)
        z0, rate, a, b = self._TABLE[self.number]
        q = [z0 + rate * t]
        qd = [np.full_like(t, rate)]
        qdd = [np.zeros_like(t)]
        for amp, w, phase in (a, b):
            # amp sin(w t + phase): phase pi/2 gives the paper's cosine.
            s, c = np.sin(w * t + phase), np.cos(w * t + phase)
            q.append(amp * s)
            qd.append(amp * w * c)
            qdd.append(-amp * w * w * s)
        return tuple(np.stack(x, axis=-1) for x in (q, qd, qdd))


class CallableTrajectory(Trajectory):
    """A user's ``f(t) -> q (k,)`` in the rig's k coordinates; derivatives by
    central differences.

    ``f`` may also return ``(q, q_dot, q_ddot)`` to give exact derivatives.
    """

    def __init__(self, function: Callable, *, name: str = "callable", step: float = 1e-4):
        self.function = function
        self.name = name
        self.step = step

    def evaluate(self, t):
        t = np.asarray(t, dtype=float)
        flat = np.atleast_1d(t).ravel()
        values = [self.function(float(ti)) for ti in flat]
        if isinstance(values[0], tuple):
            q, qd, qdd = (np.array([v[k] for v in values], float) for k in range(3))
        else:
            h = self.step
            q = np.array(values, float)
            q_plus = np.array([self.function(float(ti) + h) for ti in flat], float)
            q_minus = np.array([self.function(float(ti) - h) for ti in flat], float)
            qd = (q_plus - q_minus) / (2 * h)
            qdd = (q_plus - 2 * q + q_minus) / (h * h)
        shape = t.shape + q.shape[-1:]
        return q.reshape(shape), qd.reshape(shape), qdd.reshape(shape)


# Each coordinate's key in a file, its name and unit: ``z_m``, ``roll_rad``.
COORDINATE_KEYS = {name: f"{name}_{unit}" for pairs in COORDINATES.values()
                   for name, unit in pairs}


class WaypointTrajectory(Trajectory):
    """A smooth path through waypoints: a cubic spline with zero end velocities
    (C2 inside), held at the last waypoint after its time. ``coordinates``
    name the poses' columns (the paper's support's by default)."""

    def __init__(self, times, poses, *, name: str = "waypoints",
                 coordinates=("z", "alpha", "beta")):
        from scipy.interpolate import CubicSpline

        times = np.asarray(times, float)
        poses = np.asarray(poses, float)
        self.coordinates = tuple(coordinates)
        if times.ndim != 1 or len(times) < 2:
            raise TrajectoryError(f"waypoints: need at least 2 times, got {times.tolist()}")
        if poses.shape != (len(times), len(self.coordinates)):
            keys = ", ".join(COORDINATE_KEYS.get(c, c) for c in self.coordinates)
            raise TrajectoryError(f"waypoints: poses must be {len(times)} rows of "
                                  f"({keys}), got shape {poses.shape}")
        if not np.all(np.isfinite(times)) or not np.all(np.isfinite(poses)):
            raise TrajectoryError("waypoints: times and poses must be finite")
        if np.any(np.diff(times) <= 0):
            raise TrajectoryError(f"waypoints: times must increase strictly, got {times.tolist()}")
        self.name = name
        self.times, self.poses = times, poses
        self.t_start, self.t_end = times[0], times[-1]
        self._spline = CubicSpline(times, poses, axis=0, bc_type="clamped")

    def document(self) -> dict:
        keys = [COORDINATE_KEYS[c] for c in self.coordinates]
        return {"waypoints": [{"t_s": float(t), **{k: float(v) for k, v in zip(keys, q)}}
                              for t, q in zip(self.times, self.poses)]}

    def evaluate(self, t):
        t = np.clip(np.asarray(t, dtype=float), self.t_start, self.t_end)
        return self._spline(t), self._spline(t, 1), self._spline(t, 2)


# What a waypoint may hold: a time within the longest run
# (simulation.duration_s), lengths and angles far beyond any pose a rig
# reaches. The bounds only keep the spline finite; the path check
# (hpm.analysis.run.simulation.check_trajectory) judges the workspace.
WAYPOINT_LENGTH_M = 10.0
WAYPOINT_ANGLE_RAD = math.pi


def _waypoint_bounds(coordinates) -> dict:
    """``key -> (low, high, unit)`` of ``t_s`` and each of ``coordinates``'
    ``(name, unit)``."""
    import dataclasses as dc

    from hpm.plant.parameters import Simulation
    from hpm.plant.ranges import field_range

    longest = field_range(next(f for f in dc.fields(Simulation)
                               if f.name == "duration_s")).high
    size = {"m": WAYPOINT_LENGTH_M, "rad": WAYPOINT_ANGLE_RAD}
    return {"t_s": (0.0, longest, "s"),
            **{f"{name}_{unit}": (-size[unit], size[unit], unit) for name, unit in coordinates}}


def _waypoint_table(doc, source: str) -> tuple[list, tuple]:
    """The rows of a waypoint document, each value a finite number within
    its bounds, and the coordinates they give (a support's, chosen by the
    first waypoint's keys); :class:`InputError` names the first that is not."""
    from hpm.plant.errors import InputError

    rows = doc.get("waypoints") if isinstance(doc, dict) else None
    if not isinstance(rows, list) or not rows:
        raise InputError(source, "waypoints", rows if isinstance(doc, dict) else None,
                         "must be a list of {t_s, z_m, alpha_rad, beta_rad} entries (or a "
                         "free platform's coordinates)")
    extra = sorted(set(doc) - {"waypoints", "name", "description"})
    if extra:
        raise InputError(source, str(extra[0]), doc[extra[0]], "unknown key; a waypoint file "
                         "has ['description', 'name', 'waypoints']")
    choices = list(COORDINATES.values())
    coordinates = next((c for c in choices if isinstance(rows[0], dict) and set(rows[0])
                        == {"t_s", *(COORDINATE_KEYS[n] for n, _ in c)}), choices[0])
    bounds, table = _waypoint_bounds(coordinates), []
    for k, row in enumerate(rows):
        if not isinstance(row, dict) or set(row) != set(bounds):
            raise InputError(source, f"waypoints[{k}]", row, f"must have exactly the keys "
                             f"{list(bounds)}")
        for key, (low, high, unit) in bounds.items():
            value = row[key]
            if isinstance(value, bool) or not isinstance(value, (int, float)) or \
                    not low <= value <= high:  # False for NaN; an int of 400 digits is above
                raise InputError(source, f"waypoints[{k}].{key}", value, f"must be a finite "
                                 f"number in [{low:g}, {high:g}] {unit}")
        table.append([float(row[key]) for key in bounds])
    return table, tuple(name for name, _ in coordinates)


def load_waypoints(path: str | Path, field: str = "waypoints file") -> WaypointTrajectory:
    """YAML: ``waypoints: [{t_s: 0, z_m: 0.6, alpha_rad: 0, beta_rad: 0}, ...]``
    (a free platform's: ``{t_s, x_m, y_m, z_m, roll_rad, pitch_rad,
    yaw_rad}``), read by the one input reader (:mod:`hpm.plant.files`: a
    regular UTF-8 file of bounded size, YAML 1.2: ``no`` is a string, not
    false), each value a finite number within its bounds; ``field`` is what
    messages call the file."""
    from hpm.plant.errors import InputError
    from hpm.plant.files import read_yaml_file

    path = Path(path)
    try:
        rows, names = _waypoint_table(read_yaml_file(path, field), str(path))
        table = np.array(rows)
        return WaypointTrajectory(table[:, 0], table[:, 1:], name=path.stem, coordinates=names)
    except InputError as err:
        raise WaypointFileError(str(err)) from None
    except TrajectoryError as err:  # times that do not rise
        raise WaypointFileError(f"{path}: {err}") from None


def resolve_trajectory(value, *, here: str | Path | None = None,
                       field: str = "trajectory") -> Trajectory:
    """The trajectory ``value`` names: a :class:`Trajectory` as it is, the
    paper's ``1`` or ``2`` (number or text), or a waypoint file ``*.yaml``
    found as every data file is (:func:`hpm.plant.files.resolve_data_file`:
    relative to ``here``, the folder of the file that names it, when it is
    there). Raises :class:`TrajectoryError` naming ``field``."""
    from hpm.plant.errors import InputError
    from hpm.plant.files import YAML_SUFFIXES, resolve_data_file

    if isinstance(value, Trajectory):
        return value
    if not isinstance(value, bool) and value in (1, 2, "1", "2"):
        return PaperTrajectory(int(value))
    if isinstance(value, (str, Path)) and str(value).endswith(YAML_SUFFIXES):
        try:
            path = resolve_data_file(value, None, field, here=here)
        except InputError as err:
            raise TrajectoryError(f"{field} = {str(value)!r}: {err.allowed}",
                                  err.allowed) from None
        return load_waypoints(path, field)
    raise TrajectoryError(f"{field} = {value!r}: must be 1, 2 or a waypoint file *.yaml")


def as_plain_data(trajectory: Trajectory):
    """What a worker process is handed for ``trajectory``: the paper's as its
    number (a worker unpickles it without importing anything), any other as
    itself; :func:`resolve_trajectory` turns either back into a trajectory."""
    return trajectory.number if isinstance(trajectory, PaperTrajectory) else trajectory


def check_rig_and_path(scenario, trajectory: "Trajectory") -> None:
    """The path gives the rig's coordinates of ``scenario``: as many, and the
    same names where the path names its own."""
    rig = scenario.rig
    q0 = np.asarray(trajectory.evaluate(0.0)[0], float).reshape(-1)
    names = ", ".join(rig.coordinates)
    given = getattr(trajectory, "coordinates", None)
    if q0.size != len(rig.coordinates):
        raise TrajectoryError(f"trajectory {excerpt(trajectory.name)} gives {q0.size} "
                              f"coordinates; scenario {excerpt(scenario.name)} has "
                              f"{len(rig.coordinates)} ({names})")
    if given is not None and tuple(given) != tuple(rig.coordinates):
        raise TrajectoryError(f"trajectory {excerpt(trajectory.name)} gives "
                              f"({', '.join(given)}); scenario {excerpt(scenario.name)} has "
                              f"({names})")
