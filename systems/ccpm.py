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
from pydrake.systems.framework import LeafSystem

from hpm.plant.parameters import CCPMGains
from hpm.plant.scenario import check_section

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
    """Inputs ``desired_length_rates`` (legs) [m/s] (``V_a``) and ``contour_error``
    (legs) [m] (``E_r``); output ``velocity_command`` (legs) [m/s] (eq. 29), direct
    feedthrough. ``gains`` is the scenario's ``controller.ccpm`` section, in
    its units (``K_v`` [1/s], ``K_iv`` [1/s^2], the integral's clamp [m s]),
    checked against each field's range. Discrete state: the clamped integral of ``E_r`` (legs) [m s],
    held between samples and stepped every ``period`` [s] at ``offset`` (with
    the valve law, which reads the integral over the samples before this one).

    One leaf system whose two callbacks do, on floats, the arithmetic of
    :func:`ccpm_velocity` and :func:`integrate_contour_error` operation for
    operation: every leaf system costs the simulator work at each plant step,
    and the five primitives this was built from (a multiplexer, two gains, a
    clamp and a hold) cost more than the two callbacks (benchmarks/README.md).
    """

    def __init__(self, gains: CCPMGains, period: float, *, legs: int = 3, offset: float = 0.0):
        super().__init__()
        check_section(gains, "controller.ccpm", "CCPM")
        self._kv, self._kiv = float(gains.kv_per_s), float(gains.kiv_per_s2)
        self._limit, self._period = float(gains.integral_limit_m_s), float(period)
        self._rates = self.DeclareVectorInputPort("desired_length_rates", legs)
        self._error = self.DeclareVectorInputPort("contour_error", legs)
        self._evaluate_rates, self._evaluate_error = self._rates.Eval, self._error.Eval
        self._integral = self.DeclareDiscreteState(legs)
        self.DeclarePeriodicDiscreteUpdateEvent(period, offset, self._step)
        self._command = self.DeclareVectorOutputPort(
            "velocity_command", legs, self._calc,
            prerequisites_of_calc={self._rates.ticket(), self._error.ticket(),
                                   self.discrete_state_ticket(self._integral)})

    def get_input_port_desired_length_rates(self):
        return self._rates

    def get_input_port_contour_error(self):
        return self._error

    def get_output_port_velocity_command(self):
        return self._command

    def integral(self, context) -> np.ndarray:
        """The held integral [m s] (``context`` is this block's)."""
        return np.array(context.get_discrete_state(self._integral).CopyToVector())

    def set_integral(self, context, integral) -> None:
        """Set the held integral [m s] (``context`` is this block's)."""
        context.SetDiscreteState(self._integral, np.asarray(integral, float))

    # Both callbacks read and write through numpy views and lists of floats:
    # each numpy operation on a vector of a rig's size costs more than the arithmetic.
    def _calc(self, context, output):
        rates = self._evaluate_rates(context).tolist()
        error = self._evaluate_error(context).tolist()
        integral = context.get_discrete_state(self._integral).get_value().tolist()
        kv, kiv = self._kv, self._kiv
        output.get_mutable_value()[:] = [v + kv * e + kiv * i
                                         for v, e, i in zip(rates, error, integral)]

    def _step(self, context, discrete_state):
        error = self._evaluate_error(context).tolist()
        integral = discrete_state.get_mutable_value(self._integral)
        dt, limit = self._period, self._limit
        stepped = []
        for value, e in zip(integral.tolist(), error):
            value = value + dt * e
            # np.clip(value, -limit, limit)
            stepped.append(-limit if value < -limit else limit if value > limit else value)
        integral[:] = stepped
