"""Cross-coupled pre-compensation (Section 4.2, eq. 29).

.. pydrake_system::

    name: CCPM
    input_ports:
    - desired_length_rates
    - contour_error
    output_ports:
    - velocity_command
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

__all__ = ["ccpm_velocity", "integrate_contour_error", "CCPM"]


def ccpm_velocity(desired_rates, contour_error, integral, kv: float, kiv: float) -> np.ndarray:
    """``V = V_a + K_v E_r + K_iv int E_r dt`` (eq. 29) [m/s]."""
    return np.asarray(desired_rates) + kv * np.asarray(contour_error) + kiv * np.asarray(integral)


def integrate_contour_error(integral, contour_error, dt: float, limit: float) -> np.ndarray:
    """Forward-Euler step of ``int E_r dt`` with a clamp at ``+-limit`` [m s]
    (anti-windup: the integral cannot grow beyond what the clamp allows while
    the valve is saturated or the error persists)."""
    return np.clip(np.asarray(integral) + dt * np.asarray(contour_error), -limit, limit)


class CCPM(LeafSystem):
    """Inputs ``desired_length_rates`` (3) [m/s] (``V_a``) and ``contour_error``
    (3) [m] (``E_r``); output ``velocity_command`` (3) [m/s], direct
    feedthrough. Discrete state: the clamped integral of ``E_r`` (3) [m s],
    updated every ``period`` [s]."""

    def __init__(self, kv: float, kiv: float, integral_limit: float, period: float, *,
                 offset: float = 0.0):
        super().__init__()
        self._kv, self._kiv, self._limit, self._period = kv, kiv, integral_limit, period
        self._rates = self.DeclareVectorInputPort("desired_length_rates", 3)
        self._error = self.DeclareVectorInputPort("contour_error", 3)
        self._integral = self.DeclareDiscreteState(3)
        self.DeclarePeriodicDiscreteUpdateEvent(period, offset, self._update)
        self._velocity = self.DeclareVectorOutputPort(
            "velocity_command", BasicVector(3), self._calc,
            prerequisites_of_calc={self._rates.ticket(), self._error.ticket(), self.xd_ticket()})

    def get_input_port_desired_length_rates(self):
        return self._rates

    def get_input_port_contour_error(self):
        return self._error

    def get_output_port_velocity_command(self):
        return self._velocity

    def _calc(self, context, output):
        integral = context.get_discrete_state(self._integral).get_value()
        output.SetFromVector(ccpm_velocity(self._rates.Eval(context), self._error.Eval(context),
                                           integral, self._kv, self._kiv))

    def _update(self, context, discrete_state):
        integral = context.get_discrete_state(self._integral).get_value()
        discrete_state.get_mutable_vector(self._integral).SetFromVector(
            integrate_contour_error(integral, self._error.Eval(context), self._period, self._limit))
