"""The hexapod's reference motions for the tests, about its home pose [m,
rad, Hz]: each coordinate plus a sum of sines, with exact derivatives."""

from __future__ import annotations

import numpy as np

from hpm.systems.trajectories import CallableTrajectory

MOTIONS = {"heave": (("z", 0.05, 0.5),),
           "roll_yaw": (("roll", 0.05, 0.7), ("yaw", 0.08, 0.3)),
           "sway": (("x", 0.08, 0.4), ("pitch", 0.04, 0.4))}
COORDINATES = ("x", "y", "z", "roll", "pitch", "yaw")


def motion(name: str, home) -> CallableTrajectory:
    """Home plus the motion's sines, (coordinate, amplitude, frequency)."""
    terms = [(COORDINATES.index(c), a, 2 * np.pi * f) for c, a, f in MOTIONS[name]]

    def evaluate(t):
        q, qd, qdd = np.array(home, float), np.zeros(6), np.zeros(6)
        for k, a, w in terms:
            q[k] += a * np.sin(w * t)
            qd[k] += a * w * np.cos(w * t)
            qdd[k] -= a * w * w * np.sin(w * t)
        return q, qd, qdd

    return CallableTrajectory(evaluate, name=name)
