"""The desired path as a block.

.. pydrake_system::

    name: TrajectorySource
    output_ports:
    - desired_motion
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import TrajectorySource as DrakeTrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from .tables import SampledMotion

__all__ = ["TrajectorySource"]


class TrajectorySource(Diagram):
    """Output ``desired_motion`` (3 k): ``q_d`` in the rig's k coordinates,
    ``q_dot_d``, ``q_ddot_d`` of the latest sample instant ``k T``, held between samples as
    the rig computer's trajectory generator holds it, and held at the last
    sample after the horizon.

    The samples are those of ``motion`` (:class:`SampledMotion`, exact from
    ``trajectory.evaluate``); Drake's own ``TrajectorySource`` on their
    zero-order hold outputs them, so no Python runs per sample.
    """

    def __init__(self, motion: SampledMotion):
        super().__init__()
        self._motion = motion
        times = np.append(motion.times, motion.times[-1] + motion.period)
        values = np.vstack([motion.motions, motion.motions[-1:]]).T
        builder = DiagramBuilder()
        held = builder.AddNamedSystem("held_samples", DrakeTrajectorySource(
            PiecewisePolynomial.ZeroOrderHold(times, values)))
        builder.ExportOutput(held.get_output_port(), "desired_motion")
        builder.BuildInto(self)

    @property
    def trajectory(self):
        return self._motion.trajectory

    @property
    def motion(self) -> SampledMotion:
        return self._motion

    def get_output_port_desired_motion(self):
        return self.GetOutputPort("desired_motion")
