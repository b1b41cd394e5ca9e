"""A 3-D animation of one run as one self-contained HTML file (Meshcat recording)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hpm.plant.kinematics import leg_vectors, mechanism
from hpm.plant.parameters import Scenario

from ..output.files import atomic_write_text
from .log import RunLog
from .simulation import simulate

__all__ = ["animate", "joint_point_paths"]


def joint_point_paths(log: RunLog, scenario: Scenario):
    """Desired and actual world paths of the three platform joint points, ``(3, N, 3)`` each."""
    rig = mechanism(scenario.rig)
    out = []
    for names in (("z_ref_m", "alpha_ref_rad", "beta_ref_rad"), ("z_m", "alpha_rad", "beta_rad")):
        q = log.columns(*names)
        p, _ = leg_vectors(q, rig)
        out.append(np.swapaxes(rig.translation_columns(q)[:, None, :] + p, 0, 1))
    return out[0], out[1]


def animate(controller: str, trajectory, scenario: Scenario, path, duration: float | None = None):
    """Simulate with a Meshcat recording and write ``StaticHtml()`` to ``path``."""
    from pydrake.geometry import Meshcat, MeshcatParams, Rgba

    meshcat = Meshcat(MeshcatParams(host="localhost"))
    meshcat.SetCameraPose([1.5, -1.7, 1.25], [0.0, 0.0, 0.55])
    log = simulate(controller, trajectory, scenario, duration, meshcat=meshcat)
    desired, actual = joint_point_paths(log, scenario)
    for i in range(3):
        meshcat.SetLine(f"paths/desired_{i + 1}", np.asfortranarray(desired[i].T), 2.0,
                        Rgba(0.1, 0.1, 0.1, 1.0))
        meshcat.SetLine(f"paths/actual_{i + 1}", np.asfortranarray(actual[i].T), 2.0,
                        Rgba(0.9, 0.3, 0.1, 1.0))
    atomic_write_text(path, meshcat.StaticHtml())
    return Path(path), log
