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
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import MatrixGain, Multiplexer, Saturation, ZeroOrderHold

__all__ = ["ccpm_velocity", "integrate_contour_error", "CCPM"]


def ccpm_velocity(desired_rates, contour_error, integral, kv: float, kiv: float) -> np.ndarray:
    """``V = V_a + K_v E_r + K_iv int E_r dt`` (eq. 29) [m/s]."""
    return np.asarray(desired_rates) + kv * np.asarray(contour_error) + kiv * np.asarray(integral)


def integrate_contour_error(integral, contour_error, dt: float, limit: float) -> np.ndarray:
    """Forward-Euler step of ``int E_r dt`` with a clamp at ``+-limit`` [m s]
    (anti-windup: the integral cannot grow beyond what the clamp allows while
    the valve is saturated or the error persists)."""
    return np.clip(np.asarray(integral) + dt * np.asarray(contour_error), -limit, limit)


class CCPM(Diagram):
    """Inputs ``desired_length_rates`` (3) [m/s] (``V_a``) and ``contour_error``
    (3) [m] (``E_r``); output ``velocity_command`` (3) [m/s] (eq. 29), direct
    feedthrough. The clamped integral of ``E_r`` (3) [m s] is held between
    samples and stepped every ``period`` [s] at ``offset`` (with the valve
    law, which reads the integral over the samples before this one).

    Built from Drake's primitives so no Python runs per sample:
    ``ccpm_inputs`` ``[V_a, E_r, I]`` -> ``ccpm_gain`` (eq. 29) and
    -> ``integral_step`` (``I + T E_r``) -> ``integral_clamp``
    (:func:`integrate_contour_error`) -> ``integral`` (a zero-order hold)
    -> back to ``ccpm_inputs``.
    """

    def __init__(self, kv: float, kiv: float, integral_limit: float, period: float, *,
                 offset: float = 0.0):
        super().__init__()
        eye, zero = np.eye(3), np.zeros((3, 3))
        builder = DiagramBuilder()
        inputs = builder.AddNamedSystem("ccpm_inputs", Multiplexer([3, 3, 3]))
        gain = builder.AddNamedSystem("ccpm_gain", MatrixGain(np.hstack([eye, kv * eye,
                                                                         kiv * eye])))
        step = builder.AddNamedSystem("integral_step", MatrixGain(np.hstack([zero, period * eye,
                                                                             eye])))
        limit = np.full(3, float(integral_limit))
        clamp = builder.AddNamedSystem("integral_clamp", Saturation(-limit, limit))
        self._integral = builder.AddNamedSystem("integral", ZeroOrderHold(period, 3, offset))
        builder.ExportInput(inputs.get_input_port(0), "desired_length_rates")
        builder.ExportInput(inputs.get_input_port(1), "contour_error")
        builder.Connect(self._integral.get_output_port(), inputs.get_input_port(2))
        builder.Connect(inputs.get_output_port(), gain.get_input_port())
        builder.Connect(inputs.get_output_port(), step.get_input_port())
        builder.Connect(step.get_output_port(), clamp.get_input_port())
        builder.Connect(clamp.get_output_port(), self._integral.get_input_port())
        builder.ExportOutput(gain.get_output_port(), "velocity_command")
        builder.BuildInto(self)

    def get_input_port_desired_length_rates(self):
        return self.GetInputPort("desired_length_rates")

    def get_input_port_contour_error(self):
        return self.GetInputPort("contour_error")

    def get_output_port_velocity_command(self):
        return self.GetOutputPort("velocity_command")

    def integral(self, context) -> np.ndarray:
        """The held integral [m s] (``context`` is this diagram's)."""
        return np.array(self.GetSubsystemContext(self._integral, context)
                        .get_discrete_state_vector().CopyToVector())

    def set_integral(self, context, integral) -> None:
        """Set the held integral [m s] (``context`` is this diagram's)."""
        self.GetMutableSubsystemContext(self._integral, context).SetDiscreteState(
            np.asarray(integral, float))
