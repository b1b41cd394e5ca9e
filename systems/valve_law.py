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
from pydrake.systems.primitives import MatrixGain, Multiplexer

from hpm.plant.parameters import Controller
from hpm.plant.scenario import check_section

__all__ = ["valve_command", "valve_law_gain", "CommandHold", "ValveLaw"]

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
    ``[k1 K_p, k1, -k1 K_p (, k2)]``, each block diagonal. ``k1`` [V s/m],
    ``k2`` [V/N], ``kp`` [1/s]; one value per leg."""
    k1 = np.diag(np.asarray(k1, float))
    blocks = [kp * k1, k1, -kp * k1]
    if with_force:
        blocks.append(np.diag(np.asarray(k2, float)))
    return np.hstack(blocks)


class CommandHold(LeafSystem):
    """The D/A converter: input ``command`` (n) [V] sampled every ``period``
    [s] at ``offset`` [s] and held on output ``held_command`` (n) [V].
    Simulator initialization holds the command of the inputs at that time
    (the computer's first command, before its first sample), so that a
    simulation started from the diagram's default context starts consistent.
    """

    def __init__(self, size: int, period: float, offset: float):
        super().__init__()
        self._input = self.DeclareVectorInputPort("command", size)
        self._held = self.DeclareDiscreteState(size)
        self.DeclarePeriodicDiscreteUpdateEvent(period, offset, self._latch)
        # Unrestricted: initialization handles these before the discrete
        # ones, so the actuator's initialization sees the held command.
        self.DeclareInitializationUnrestrictedUpdateEvent(self._initialize)
        self.DeclareStateOutputPort("held_command", self._held)

    def _latch(self, context, discrete_state):
        discrete_state.get_mutable_vector(self._held).SetFromVector(self._input.Eval(context))

    def _initialize(self, context, state):
        state.get_mutable_discrete_state(self._held).SetFromVector(self._input.Eval(context))


class ValveLaw(Diagram):
    """Inputs (each n, the number of legs): ``desired_lengths`` [m],
    ``velocity_command`` [m/s], ``measured_lengths`` [m] and, if
    ``with_force``, ``computed_force`` [N]. Output ``valve_command`` (n) [V]:
    the command computed every ``controller.sample_period_s`` [s] at
    ``offset`` [s] after each sample instant and held (the D/A converter);
    the valve saturates it.

    ``controller`` is the scenario's controller section, in its units: the
    calibrated ``k1_V_per_mm_s`` [V/(mm/s)] and ``k2_V_per_N`` [V/N], the
    gain ``kp_per_s`` [1/s]; checked against each field's range. Built from
    Drake's primitives and a hold: ``valve_inputs`` (a multiplexer) ->
    ``valve_gain`` (:func:`valve_law_gain`) -> ``d_a_hold``
    (:class:`CommandHold`).
    """

    def __init__(self, controller: Controller, *, with_force: bool, offset: float = 0.0):
        super().__init__()
        check_section(controller, "controller", "ValveLaw")
        self.period = controller.sample_period_s
        self.with_force = with_force
        k1 = np.asarray(controller.k1_V_per_mm_s, float) * 1e3  # V/(mm/s) -> V/(m/s)
        size = len(k1)
        names = ["desired_lengths", "velocity_command", "measured_lengths"]
        if with_force:
            names.append("computed_force")
        builder = DiagramBuilder()
        inputs = builder.AddNamedSystem("valve_inputs", Multiplexer([size] * len(names)))
        self._gain = builder.AddNamedSystem("valve_gain", MatrixGain(valve_law_gain(
            k1, controller.k2_V_per_N, controller.kp_per_s, with_force=with_force)))
        self._hold = builder.AddNamedSystem("d_a_hold", CommandHold(size, self.period, offset))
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
