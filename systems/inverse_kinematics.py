"""Desired platform motion to desired cylinder lengths and rates.

.. pydrake_system::

    name: InverseKinematics
    input_ports:
    - desired_motion
    output_ports:
    - desired_lengths
    - desired_length_rates
"""

from __future__ import annotations

from hpm.plant.kinematics import inverse_kinematics, length_rates, mechanism
from hpm.plant.parameters import Rig

from .precomputed import PrecomputedMotionBlock
from .tables import SampledMotion

__all__ = ["InverseKinematics"]


class InverseKinematics(PrecomputedMotionBlock):
    """``l_d = |W_a - W_b|`` (eq. 7) and ``l_dot_d = J q_dot_d`` (eqs. 8-9).

    Input ``desired_motion`` (3 k, k the rig's coordinates); outputs
    ``desired_lengths`` (legs) [m] and ``desired_length_rates`` (legs) [m/s],
    direct feedthrough, precomputed for
    the samples of ``motion`` (:mod:`hpm.systems.precomputed`).
    """

    def __init__(self, rig: Rig, motion: SampledMotion):
        self.rig = rig
        m_ = mechanism(rig)
        k, legs = m_.dof, m_.legs
        super().__init__(motion, {
            "desired_lengths": (legs, lambda m: inverse_kinematics(m[:, :k], m_)),
            "desired_length_rates": (legs, lambda m: length_rates(m[:, :k], m[:, k:2 * k], m_)),
        })

    def get_input_port_desired_motion(self):
        return self.GetInputPort("desired_motion")

    def get_output_port_desired_lengths(self):
        return self.GetOutputPort("desired_lengths")

    def get_output_port_desired_length_rates(self):
        return self.GetOutputPort("desired_length_rates")
