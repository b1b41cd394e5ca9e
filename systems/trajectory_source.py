"""The desired path as a block.

.. pydrake_system::

    name: TrajectorySource
    output_ports:
    - desired_motion
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from .trajectories import Trajectory

__all__ = ["TrajectorySource"]


class TrajectorySource(LeafSystem):
    """Output ``desired_motion`` (9): ``q_d`` [m, rad, rad], ``q_dot_d``,
    ``q_ddot_d`` at the context time, exact from ``trajectory.evaluate``."""

    def __init__(self, trajectory: Trajectory):
        super().__init__()
        self._trajectory = trajectory
        self._motion = self.DeclareVectorOutputPort(
            "desired_motion", BasicVector(9), self._calc,
            prerequisites_of_calc={self.time_ticket()})

    @property
    def trajectory(self) -> Trajectory:
        return self._trajectory

    def get_output_port_desired_motion(self):
        return self._motion

    def _calc(self, context, output):
        q, qd, qdd = self._trajectory.evaluate(context.get_time())
        output.SetFromVector(np.concatenate([q, qd, qdd]))
