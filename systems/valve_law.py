"""The rig computer's valve law (eqs. 24-27), held between samples.

.. pydrake_system::

    name: ValveLaw
    input_ports:
    - desired_lengths
    - velocity_command
    - measured_lengths
    - computed_force (with force computation only)
    output_ports:
    - valve_command
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import LeafSystem

__all__ = ["valve_command", "ValveLaw"]


def valve_command(desired_lengths, velocity_command, measured_lengths, k1, k2, kp,
                  computed_force=None):
    """``u_v = k1 x_p_dot^d + k2 F_L`` (eqs. 24, 27) with the modified desired
    velocity ``x_p_dot^d = V + K_p (x_p,d - x_p,a)`` (eq. 25) [V]; without
    force computation ``u_v = k1 x_p_dot^d``. ``k1`` [V s/m], ``k2`` [V/N],
    ``kp`` [1/s]; ``V`` is the desired rate or the CCPM's (eq. 29)."""
    modified = np.asarray(velocity_command) + kp * (np.asarray(desired_lengths)
                                                    - np.asarray(measured_lengths))
    command = k1 * modified
    if computed_force is not None:
        command = command + k2 * np.asarray(computed_force)
    return command


class ValveLaw(LeafSystem):
    """Inputs (each 3): ``desired_lengths`` [m], ``velocity_command`` [m/s],
    ``measured_lengths`` [m] and, if ``with_force``, ``computed_force`` [N].
    Output ``valve_command`` (3) [V]: a discrete state computed every
    ``period`` [s] at ``offset`` [s] after each sample instant and held (the
    D/A converter); the valve saturates it.
    ``k1`` [V s/m] and ``k2`` [V/N] are the controller's calibrated constants.
    """

    def __init__(self, k1, k2, kp: float, period: float, *, with_force: bool,
                 offset: float = 0.0):
        super().__init__()
        self._k1, self._k2, self._kp = np.asarray(k1, float), np.asarray(k2, float), kp
        self.period = period
        self._desired = self.DeclareVectorInputPort("desired_lengths", 3)
        self._velocity = self.DeclareVectorInputPort("velocity_command", 3)
        self._measured = self.DeclareVectorInputPort("measured_lengths", 3)
        self._force = (self.DeclareVectorInputPort("computed_force", 3) if with_force else None)
        self._command = self.DeclareDiscreteState(3)
        self.DeclarePeriodicDiscreteUpdateEvent(period, offset, self._update)
        self._output = self.DeclareStateOutputPort("valve_command", self._command)

    def get_input_port_desired_lengths(self):
        return self._desired

    def get_input_port_velocity_command(self):
        return self._velocity

    def get_input_port_measured_lengths(self):
        return self._measured

    def get_input_port_computed_force(self):
        return self._force

    def get_output_port_valve_command(self):
        return self._output

    def compute(self, context) -> np.ndarray:
        force = None if self._force is None else self._force.Eval(context)
        return valve_command(self._desired.Eval(context), self._velocity.Eval(context),
                             self._measured.Eval(context), self._k1, self._k2, self._kp, force)

    def _update(self, context, discrete_state):
        discrete_state.get_mutable_vector(self._command).SetFromVector(self.compute(context))

    def set_initial_command(self, context) -> np.ndarray:
        """Hold the command computed from the current inputs (before the first tick)."""
        command = self.compute(context)
        context.SetDiscreteState(self._command, command)
        return command
