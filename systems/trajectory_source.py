"""The desired path as a block.

.. pydrake_system::

    name: TrajectorySource
    output_ports:
    - desired_motion
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from .tables import sample_time
from .trajectories import Trajectory

__all__ = ["TrajectorySource"]


class TrajectorySource(LeafSystem):
    """Output ``desired_motion`` (9): ``q_d`` [m, rad, rad], ``q_dot_d``,
    ``q_ddot_d``, exact from ``trajectory.evaluate``. With ``sample_period``
    the setpoint is that of the latest sample instant ``k T``, held between
    samples as the rig computer's trajectory generator holds it; without, it
    follows the context time."""

    def __init__(self, trajectory: Trajectory, *, sample_period: float | None = None):
        super().__init__()
        self._trajectory = trajectory
        self._period = sample_period
        self._motion = self.DeclareVectorOutputPort(
            "desired_motion", BasicVector(9), self._calc,
            prerequisites_of_calc={self.time_ticket()})

    @property
    def trajectory(self) -> Trajectory:
        return self._trajectory

    def get_output_port_desired_motion(self):
        return self._motion

    def _calc(self, context, output):
        t = context.get_time()
        if self._period is not None:
            t = sample_time(t, self._period)
        output.SetFromVector(np.concatenate(self._trajectory.evaluate(t)))
