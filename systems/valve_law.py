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
from pydrake.systems.framework import Diagram, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import Multiplexer, TrajectoryAffineSystem, ZeroOrderHold
from pydrake.trajectories import PiecewisePolynomial

__all__ = ["valve_command", "feedforward_command", "ValveLaw", "PrimitiveValveLaw"]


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


def feedforward_command(desired_lengths, desired_length_rates, k1, k2, kp,
                        computed_force=None):
    """The part of :func:`valve_command` that depends only on time [V]:
    ``k1 (V_a + K_p x_p,d) + k2 F_L``, the command for zero measured lengths
    (and, with CCPM, zero contour terms)."""
    return valve_command(desired_lengths, desired_length_rates, 0.0, k1, k2, kp, computed_force)


class PrimitiveValveLaw(Diagram):
    """:class:`ValveLaw` for tabulated setpoints, from Drake's primitive
    systems, so no Python runs per sample: ``valve_gain`` (a
    ``TrajectoryAffineSystem``: the sample's feedforward plus one matrix on
    the measured inputs) -> ``d_a_hold`` (a zero-order hold sampling every
    ``period`` at ``offset``).

    ``feedforward`` ``(n, 3)`` [V]: :func:`feedforward_command` at the
    sample instants ``k * period``, held from each until the next (and after
    the last). Input ``measured_lengths`` (3) [m] and, with
    ``ccpm = (K_v, K_iv)``, ``contour_state`` (6): ``E_r`` [m] and its
    integral [m s] (:class:`hpm.systems.contour.ContourError` with an integral
    limit). The CCPM's ``V = V_a + K_v E_r + K_iv int E_r`` (eq. 29) enters
    eq. 25 through the same gain, its ``V_a`` part in the feedforward.
    Output ``valve_command``: ``feedforward - k1 K_p x_p,a + k1 (K_v E_r +
    K_iv int E_r)``, the commands :class:`ValveLaw` (and
    :class:`hpm.systems.ccpm.CCPM`) give."""

    def __init__(self, k1, kp: float, period: float, feedforward, *,
                 ccpm: tuple[float, float] | None = None, offset: float = 0.0):
        super().__init__()
        k1 = np.diag(np.broadcast_to(np.asarray(k1, float), (3,)))
        self.period = period
        names, sizes = ["measured_lengths"], [3]
        blocks = [-kp * k1]
        if ccpm is not None:
            names.append("contour_state")
            sizes.append(6)
            blocks += [ccpm[0] * k1, ccpm[1] * k1]
        gain = np.hstack(blocks)
        feedforward = np.atleast_2d(np.asarray(feedforward, float))
        breaks = np.arange(len(feedforward) + 1) * period
        held = PiecewisePolynomial.ZeroOrderHold(breaks, np.vstack([feedforward,
                                                                    feedforward[-1:]]).T)
        m = gain.shape[1]
        builder = DiagramBuilder()
        self._gain = builder.AddNamedSystem("valve_gain", TrajectoryAffineSystem(
            PiecewisePolynomial(np.zeros((0, 0))), PiecewisePolynomial(np.zeros((0, m))),
            PiecewisePolynomial(np.zeros((0, 1))), PiecewisePolynomial(np.zeros((3, 0))),
            PiecewisePolynomial(gain), held))
        self._hold = builder.AddNamedSystem("d_a_hold", ZeroOrderHold(period, 3, offset))
        if len(names) == 1:
            builder.ExportInput(self._gain.get_input_port(), names[0])
        else:
            inputs = builder.AddNamedSystem("valve_inputs", Multiplexer(sizes))
            for i, name in enumerate(names):
                builder.ExportInput(inputs.get_input_port(i), name)
            builder.Connect(inputs.get_output_port(), self._gain.get_input_port())
        builder.Connect(self._gain.get_output_port(), self._hold.get_input_port())
        builder.ExportOutput(self._hold.get_output_port(), "valve_command")
        builder.BuildInto(self)

    def get_input_port_measured_lengths(self):
        return self.GetInputPort("measured_lengths")

    def get_output_port_valve_command(self):
        return self.GetOutputPort("valve_command")

    def set_initial_command(self, context) -> np.ndarray:
        """Hold the command computed from the current inputs (``context`` is this diagram's)."""
        command = self._gain.get_output_port().Eval(self.GetSubsystemContext(self._gain, context))
        self.GetMutableSubsystemContext(self._hold, context).SetDiscreteState(command)
        return np.array(command)
