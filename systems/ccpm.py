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
from pydrake.systems.framework import BasicVector, Diagram, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import MatrixGain, Multiplexer, Saturation, ZeroOrderHold

__all__ = ["ccpm_velocity", "integrate_contour_error", "CCPM", "PrimitiveCCPM"]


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


class PrimitiveCCPM(Diagram):
    """:class:`CCPM` from Drake's primitive systems, so no Python runs per
    sample. ``integral`` (a zero-order hold every ``period`` at ``offset``)
    holds ``clip(I + period E_r, +-limit)``, computed by ``integral_step``
    and ``integral_clamp``; ``ccpm_gain`` forms ``V_a + K_v E_r + K_iv I``.
    Same ports, same commands."""

    def __init__(self, kv: float, kiv: float, integral_limit: float, period: float, *,
                 offset: float = 0.0):
        super().__init__()
        eye = np.eye(3)
        limit = np.full(3, integral_limit)
        builder = DiagramBuilder()
        inputs = builder.AddNamedSystem("ccpm_inputs", Multiplexer([3, 3, 3]))
        gain = builder.AddNamedSystem("ccpm_gain", MatrixGain(np.hstack([eye, kv * eye, kiv * eye])))
        step_inputs = builder.AddNamedSystem("integral_inputs", Multiplexer([3, 3]))
        step = builder.AddNamedSystem("integral_step", MatrixGain(np.hstack([eye, period * eye])))
        clamp = builder.AddNamedSystem("integral_clamp", Saturation(-limit, limit))
        self._integral = builder.AddNamedSystem("integral", ZeroOrderHold(period, 3, offset))
        builder.ExportInput(inputs.get_input_port(0), "desired_length_rates")
        builder.ExportInput(inputs.get_input_port(1), "contour_error")
        builder.ConnectInput("contour_error", step_inputs.get_input_port(1))
        builder.Connect(self._integral.get_output_port(), inputs.get_input_port(2))
        builder.Connect(self._integral.get_output_port(), step_inputs.get_input_port(0))
        builder.Connect(step_inputs.get_output_port(), step.get_input_port())
        builder.Connect(step.get_output_port(), clamp.get_input_port())
        builder.Connect(clamp.get_output_port(), self._integral.get_input_port())
        builder.Connect(inputs.get_output_port(), gain.get_input_port())
        builder.ExportOutput(gain.get_output_port(), "velocity_command")
        builder.BuildInto(self)

    def get_input_port_desired_length_rates(self):
        return self.GetInputPort("desired_length_rates")

    def get_input_port_contour_error(self):
        return self.GetInputPort("contour_error")

    def get_output_port_velocity_command(self):
        return self.GetOutputPort("velocity_command")
