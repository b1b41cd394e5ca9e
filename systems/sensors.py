"""Stroke potentiometers: sampled with a zero-order hold, optional A/D
quantisation and seeded noise.

.. pydrake_system::

    name: StrokeSensors
    input_ports:
    - piston_state
    output_ports:
    - measured_lengths
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import MatrixGain, ZeroOrderHold

from hpm.plant.parameters import Sensors

__all__ = ["measure", "StrokeSensors", "IdealStrokeSensors", "make_stroke_sensors"]


def measure(lengths, sample_index: int, sensors: Sensors) -> np.ndarray:
    """One reading [m]: noise drawn from ``(seed, sample_index)`` so a run is
    reproducible and no random state hides in the system, then quantised."""
    reading = np.array(lengths, dtype=float)
    if sensors.noise_std_m > 0.0:
        rng = np.random.default_rng([sensors.seed, sample_index])
        reading = reading + rng.normal(0.0, sensors.noise_std_m, 3)
    if sensors.quantization_m > 0.0:
        reading = np.round(reading / sensors.quantization_m) * sensors.quantization_m
    return reading


class StrokeSensors(LeafSystem):
    """Cylinder lengths as the rig computer reads them.

    Input ``piston_state`` (6): lengths [m] then rates [m/s]. Output
    ``measured_lengths`` (3) [m], sampled at each multiple of the period and
    held until the next.
    """

    def __init__(self, sensors: Sensors):
        super().__init__()
        self._sensors = sensors
        self._period = sensors.sample_period_s
        self._piston_state = self.DeclareVectorInputPort("piston_state", 6)
        self._reading = self.DeclareDiscreteState(3)
        self._count = self.DeclareDiscreteState(1)
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._sample)
        self._measured = self.DeclareStateOutputPort("measured_lengths", self._reading)

    def get_input_port_piston_state(self):
        return self._piston_state

    def get_output_port_measured_lengths(self):
        return self._measured

    def _sample(self, context, discrete_state):
        index = int(context.get_discrete_state(self._count).GetAtIndex(0)) + 1
        reading = measure(self._piston_state.Eval(context)[:3], index, self._sensors)
        discrete_state.get_mutable_vector(self._reading).SetFromVector(reading)
        discrete_state.get_mutable_vector(self._count).SetAtIndex(0, index)

    def set_initial_reading(self, context, lengths) -> None:
        """The reading held before the first sample (sample index 0)."""
        context.SetDiscreteState(self._reading, measure(lengths, 0, self._sensors))
        context.SetDiscreteState(self._count, [0.0])


class IdealStrokeSensors(Diagram):
    """:class:`StrokeSensors` without quantisation or noise, from Drake's
    primitive systems (``length_selector``, ``sample_and_hold``), so the
    sampling costs no Python. Same ports and the same readings.

    With ``selector`` (3, n), the matrix taking the input to the three
    lengths, the input is that n-vector (``state``, e.g. the plant's state)
    instead of ``piston_state``."""

    def __init__(self, sensors: Sensors, *, selector=None):
        super().__init__()
        if sensors.quantization_m > 0.0 or sensors.noise_std_m > 0.0:
            raise ValueError("IdealStrokeSensors has neither quantisation nor noise")
        builder = DiagramBuilder()
        matrix = np.hstack([np.eye(3), np.zeros((3, 3))]) if selector is None else selector
        select = builder.AddNamedSystem("length_selector", MatrixGain(np.asarray(matrix, float)))
        self._hold = builder.AddNamedSystem("sample_and_hold",
                                            ZeroOrderHold(sensors.sample_period_s, 3))
        builder.Connect(select.get_output_port(), self._hold.get_input_port())
        builder.ExportInput(select.get_input_port(), "piston_state" if selector is None else "state")
        builder.ExportOutput(self._hold.get_output_port(), "measured_lengths")
        builder.BuildInto(self)
        self.set_name("stroke_sensors")

    def get_input_port_piston_state(self):
        """None when built with a ``selector`` (the input is ``state``)."""
        return self.GetInputPort("piston_state") if self.HasInputPort("piston_state") else None

    def get_output_port_measured_lengths(self):
        return self.GetOutputPort("measured_lengths")

    def set_initial_reading(self, context, lengths) -> None:
        """The reading held before the first sample."""
        self.GetMutableSubsystemContext(self._hold, context).SetDiscreteState(
            np.asarray(lengths, float))


def make_stroke_sensors(sensors: Sensors, *, state_selector=None):
    """The sensors block for ``sensors``: primitives when ideal, else the
    LeafSystem. Ideal ones given ``state_selector`` (3, n) read the lengths
    from that longer state (see :class:`IdealStrokeSensors`); the LeafSystem
    always reads the piston state."""
    if sensors.quantization_m > 0.0 or sensors.noise_std_m > 0.0:
        return StrokeSensors(sensors)
    return IdealStrokeSensors(sensors, selector=state_selector)
