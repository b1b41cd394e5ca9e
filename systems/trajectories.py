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

from hpm.plant.errors import TrajectoryError
from hpm.plant.parameters import COORDINATES

__all__ = [
    "Trajectory",
    "PaperTrajectory",
    "CallableTrajectory",
    "WaypointTrajectory",
    "load_waypoints",
    "resolve_trajectory",
    "as_plain_data",
    "TrajectoryError",
]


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


def load_waypoints(path: str | Path, field: str = "waypoints file") -> WaypointTrajectory:
    """YAML: ``waypoints: [{t_s: 0, z_m: 0.6, alpha_rad: 0, beta_rad: 0}, ...]``
    (a free platform's: ``{t_s, x_m, y_m, z_m, roll_rad, pitch_rad,
    yaw_rad}``), read by the one input reader (:mod:`hpm.plant.files`: a regular UTF-8
    file of bounded size, YAML 1.2: ``no`` is a string, not false);
    ``field`` is what messages call the file."""
    from hpm.plant.errors import InputError
    from hpm.plant.files import read_yaml_file

    path = Path(path)
    try:
        doc = read_yaml_file(path, field)
    except InputError as err:
        raise TrajectoryError(str(err)) from None
    rows = doc.get("waypoints") if isinstance(doc, dict) else None
    if not isinstance(rows, list) or not rows:
        raise TrajectoryError(f"{path}: field 'waypoints' must be a list of "
                              "{t_s, z_m, alpha_rad, beta_rad} entries (or a free "
                              "platform's coordinates)")
    # The coordinates of the support whose keys the first waypoint has.
    choices = [tuple(name for name, _ in pairs) for pairs in COORDINATES.values()]
    names = next((c for c in choices if isinstance(rows[0], dict)
                  and set(rows[0]) == {"t_s", *(COORDINATE_KEYS[n] for n in c)}), choices[0])
    keys = ("t_s", *(COORDINATE_KEYS[n] for n in names))
    table = []
    for k, row in enumerate(rows):
        if not isinstance(row, dict) or set(row) != set(keys):
            raise TrajectoryError(f"{path}: field 'waypoints[{k}]' = {row!r}: must have "
                                  f"exactly the keys {list(keys)}")
        try:
            table.append([float(row[key]) for key in keys])
        except (TypeError, ValueError, OverflowError):
            raise TrajectoryError(f"{path}: field 'waypoints[{k}]' = {row!r}: values must be "
                                  "numbers") from None
    table = np.array(table)
    return WaypointTrajectory(table[:, 0], table[:, 1:], name=path.stem, coordinates=names)


def resolve_trajectory(value, *, here: str | Path | None = None,
                       field: str = "trajectory") -> Trajectory:
    """The trajectory ``value`` names: a :class:`Trajectory` as it is, the
    paper's ``1`` or ``2`` (number or text), or a waypoint file ``*.yaml``
    (relative to ``here``, the folder of the file that names it, when it is
    there). Raises :class:`TrajectoryError` naming ``field``."""
    if isinstance(value, Trajectory):
        return value
    if not isinstance(value, bool) and value in (1, 2, "1", "2"):
        return PaperTrajectory(int(value))
    if isinstance(value, (str, Path)) and str(value).endswith((".yaml", ".yml")):
        path = Path(here) / value if here is not None and (Path(here) / value).exists() \
            else Path(value)
        if not (path.exists() or path.is_symlink()):
            raise TrajectoryError(f"{field} = {str(value)!r}: no such waypoint file"
                                  + (f" (paths are relative to {here})" if here else ""))
        return load_waypoints(path, field)
    raise TrajectoryError(f"{field} = {value!r}: must be 1, 2 or a waypoint file *.yaml")


def as_plain_data(trajectory: Trajectory):
    """What a worker process is handed for ``trajectory``: the paper's as its
    number (a worker unpickles it without importing anything), any other as
    itself; :func:`resolve_trajectory` turns either back into a trajectory."""
    return trajectory.number if isinstance(trajectory, PaperTrajectory) else trajectory
