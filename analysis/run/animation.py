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
    """Desired and actual world paths of the platform joint points, ``(legs, N, 3)`` each."""
    rig = mechanism(scenario.rig)
    out = []
    for names in (log.desired_pose_columns, log.pose_columns):
        q = log.columns(*names)
        p, _ = leg_vectors(q, rig)
        out.append(np.swapaxes(rig.translation_columns(q)[:, None, :] + p, 0, 1))
    return out[0], out[1]


def _camera(scenario: Scenario):
    """Camera position and target for the rig: the paper's view, scaled to
    the rig's size and height."""
    m = mechanism(scenario.rig)
    size = float(max(np.max(np.linalg.norm(m.base[:, :2], axis=-1)), 0.4))
    height = float(np.mean(m.max_lengths))
    target = [0.0, 0.0, 0.55 * height / 0.9]
    return [3.75 * size, -4.25 * size, 1.25 * height / 0.9], target


def animate(controller: str, trajectory, scenario: Scenario, path, duration: float | None = None):
    """Simulate with a Meshcat recording and write ``StaticHtml()`` to ``path``:
    the rig (legs, platform, the support where there is one) and each
    platform joint's desired and actual path."""
    from pydrake.geometry import Meshcat, MeshcatParams, Rgba

    meshcat = Meshcat(MeshcatParams(host="localhost"))
    meshcat.SetCameraPose(*_camera(scenario))
    log = simulate(controller, trajectory, scenario, duration, meshcat=meshcat)
    desired, actual = joint_point_paths(log, scenario)
    for i in range(log.legs):
        meshcat.SetLine(f"paths/desired_{i + 1}", np.asfortranarray(desired[i].T), 2.0,
                        Rgba(0.1, 0.1, 0.1, 1.0))
        meshcat.SetLine(f"paths/actual_{i + 1}", np.asfortranarray(actual[i].T), 2.0,
                        Rgba(0.9, 0.3, 0.1, 1.0))
    atomic_write_text(path, meshcat.StaticHtml())
    return Path(path), log
