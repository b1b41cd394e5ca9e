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

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from hpm.plant.kinematics import inverse_kinematics, length_rates
from hpm.plant.parameters import Geometry


__all__ = ["InverseKinematics"]


class InverseKinematics(LeafSystem):
    """``l_d = |W_a - W_b|`` (eq. 7) and ``l_dot_d = J q_dot_d`` (eqs. 8-9).

    Input ``desired_motion`` (9); outputs ``desired_lengths`` (3) [m] and
    ``desired_length_rates`` (3) [m/s], direct feedthrough.
    """

    def __init__(self, geometry: Geometry):
        super().__init__()
        self.geometry = geometry
        self._desired = self.DeclareVectorInputPort("desired_motion", 9)
        ticket = {self._desired.ticket(), self.time_ticket()}
        self._lengths = self.DeclareVectorOutputPort(
            "desired_lengths", BasicVector(3), self._calc_lengths, prerequisites_of_calc=ticket)
        self._rates = self.DeclareVectorOutputPort(
            "desired_length_rates", BasicVector(3), self._calc_rates, prerequisites_of_calc=ticket)

    def get_input_port_desired_motion(self):
        return self._desired

    def get_output_port_desired_lengths(self):
        return self._lengths

    def get_output_port_desired_length_rates(self):
        return self._rates

    def _calc_lengths(self, context, output):
        output.SetFromVector(inverse_kinematics(self._desired.Eval(context)[:3], self.geometry))

    def _calc_rates(self, context, output):
        m = self._desired.Eval(context)
        output.SetFromVector(length_rates(m[:3], m[3:6], self.geometry))

    @staticmethod
    def outputs(motions: np.ndarray, geometry: Geometry) -> dict:
        """What the block outputs for desired ``motions (n, 9)``, all at once."""
        q, qd = motions[:, :3], motions[:, 3:6]
        return {"desired_lengths": inverse_kinematics(q, geometry),
                "desired_length_rates": length_rates(q, qd, geometry)}
