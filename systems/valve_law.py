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
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import MatrixGain, Multiplexer, ZeroOrderHold

__all__ = ["valve_command", "valve_law_gain", "ValveLaw"]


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


def valve_law_gain(k1, k2, kp: float, *, with_force: bool) -> np.ndarray:
    """:func:`valve_command` as one matrix on ``[l_d, V, l_a (, F_L)]``:
    ``[k1 K_p, k1, -k1 K_p (, k2)]``, each block diagonal (3 x 9 or 3 x 12)."""
    k1 = np.diag(np.broadcast_to(np.asarray(k1, float), (3,)))
    blocks = [kp * k1, k1, -kp * k1]
    if with_force:
        blocks.append(np.diag(np.broadcast_to(np.asarray(k2, float), (3,))))
    return np.hstack(blocks)


class ValveLaw(Diagram):
    """Inputs (each 3): ``desired_lengths`` [m], ``velocity_command`` [m/s],
    ``measured_lengths`` [m] and, if ``with_force``, ``computed_force`` [N].
    Output ``valve_command`` (3) [V]: the command computed every ``period``
    [s] at ``offset`` [s] after each sample instant and held (the D/A
    converter); the valve saturates it.

    ``k1`` [V s/m] and ``k2`` [V/N] are the controller's calibrated
    constants. Built from Drake's primitives so no Python runs per sample:
    ``valve_inputs`` (a multiplexer) -> ``valve_gain`` (:func:`valve_law_gain`)
    -> ``d_a_hold`` (a zero-order hold).
    """

    def __init__(self, k1, k2, kp: float, period: float, *, with_force: bool,
                 offset: float = 0.0):
        super().__init__()
        self.period = period
        self.with_force = with_force
        names = ["desired_lengths", "velocity_command", "measured_lengths"]
        if with_force:
            names.append("computed_force")
        builder = DiagramBuilder()
        inputs = builder.AddNamedSystem("valve_inputs", Multiplexer([3] * len(names)))
        self._gain = builder.AddNamedSystem("valve_gain", MatrixGain(
            valve_law_gain(k1, k2, kp, with_force=with_force)))
        self._hold = builder.AddNamedSystem("d_a_hold", ZeroOrderHold(period, 3, offset))
        for i, name in enumerate(names):
            builder.ExportInput(inputs.get_input_port(i), name)
        builder.Connect(inputs.get_output_port(), self._gain.get_input_port())
        builder.Connect(self._gain.get_output_port(), self._hold.get_input_port())
        builder.ExportOutput(self._hold.get_output_port(), "valve_command")
        builder.BuildInto(self)

    def get_input_port_desired_lengths(self):
        return self.GetInputPort("desired_lengths")

    def get_input_port_velocity_command(self):
        return self.GetInputPort("velocity_command")

    def get_input_port_measured_lengths(self):
        return self.GetInputPort("measured_lengths")

    def get_input_port_computed_force(self):
        if not self.with_force:
            raise RuntimeError("valve_law was built without force computation: "
                               "it has no computed_force input")
        return self.GetInputPort("computed_force")

    def get_output_port_valve_command(self):
        return self.GetOutputPort("valve_command")

    def compute(self, context) -> np.ndarray:
        """The command the next sample would hold, from the inputs in
        ``context`` (this diagram's)."""
        return np.array(self._gain.get_output_port().Eval(
            self.GetSubsystemContext(self._gain, context)))

    def set_initial_command(self, context) -> np.ndarray:
        """Hold the command computed from the current inputs before the first
        sample (``context`` is this diagram's)."""
        command = self.compute(context)
        self.GetMutableSubsystemContext(self._hold, context).SetDiscreteState(command)
        return command
