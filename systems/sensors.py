"""Stroke potentiometers: an optional first-order filter on the signal,
sampled with a zero-order hold, optional A/D quantisation and seeded noise.

.. pydrake_system::

    name: StrokeSensors
    input_ports:
    - piston_state
    output_ports:
    - measured_lengths
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import LinearSystem, MatrixGain

from hpm.plant.parameters import Sensors
from hpm.plant.scenario import check_section

__all__ = ["measure", "filter_coefficients", "filter_step", "StrokeSensors",
           "IdealStrokeSensors", "make_stroke_sensors"]


def measure(lengths, sample_index: int, sensors: Sensors) -> np.ndarray:
    """One reading [m]: noise drawn from ``(seed, sample_index)`` so a run is
    reproducible and no random state hides in the system, then quantised."""
    reading = np.array(lengths, dtype=float)
    if sensors.noise_std_m > 0.0:
        rng = np.random.default_rng([sensors.seed, sample_index])
        reading = reading + rng.normal(0.0, sensors.noise_std_m, reading.shape)
    if sensors.quantization_m > 0.0:
        reading = np.round(reading / sensors.quantization_m) * sensors.quantization_m
    return reading


def filter_coefficients(cutoff_hz: float, dt: float) -> tuple[float, float]:
    """``(decay, rate_gain)`` of :func:`filter_step` for a first-order filter
    ``tau y_dot = l - y``, ``tau = 1 / (2 pi f)`` [s], over a step ``dt`` [s]."""
    tau = 1.0 / (2.0 * math.pi * cutoff_hz)
    decay = math.exp(-dt / tau)
    return decay, dt - tau * (1.0 - decay)


def filter_step(filtered, lengths, rates, cutoff_hz: float, dt: float) -> np.ndarray:
    """The filtered lengths [m] one step ``dt`` on: the exact step of
    ``tau y_dot = l - y`` for a length moving at its ``rates`` [m/s] over the
    step, ``y + (1 - e)(l - y) + (dt - tau (1 - e)) l_dot``, ``e = exp(-dt / tau)``."""
    decay, rate_gain = filter_coefficients(cutoff_hz, dt)
    return (decay * np.asarray(filtered) + (1.0 - decay) * np.asarray(lengths)
            + rate_gain * np.asarray(rates))


def _filtered(sensors: Sensors, time_step) -> bool:
    if sensors.filter_hz <= 0.0:
        return False
    if time_step is None:
        raise ValueError("a stroke signal filter (rig.sensors.filter_hz > 0) runs at the plant "
                         "step: give time_step")
    return True


class StrokeSensors(LeafSystem):
    """Cylinder lengths as the rig computer reads them.

    Input ``piston_state`` (2 legs): lengths [m] then rates [m/s]. Output
    ``measured_lengths`` (legs) [m], sampled at each multiple of the period and
    held until the next. With ``sensors.filter_hz > 0`` the lengths pass a
    first-order filter first, a discrete state advanced every ``time_step``
    [s] (:func:`filter_step`); quantisation and noise act on its output.

    ``initial_lengths`` (legs) [m]: the lengths at rest before the run; the
    default state holds their reading (sample index 0) and the filter at
    rest there (zeros when not given).
    """

    def __init__(self, sensors: Sensors, *, legs: int = 3, time_step: float | None = None,
                 initial_lengths=None):
        super().__init__()
        self._sensors = check_section(sensors, "rig.sensors", "StrokeSensors")
        self._period = sensors.sample_period_s
        self._legs = legs
        initial = np.zeros(legs) if initial_lengths is None else \
            np.asarray(initial_lengths, float).reshape(legs)
        self._piston_state = self.DeclareVectorInputPort("piston_state", 2 * legs)
        self._reading = self.DeclareDiscreteState(measure(initial, 0, sensors))
        self._count = self.DeclareDiscreteState(1)
        self._filter = None
        if _filtered(sensors, time_step):
            self._time_step = time_step
            self._filter = self.DeclareDiscreteState(initial)
            self.DeclarePeriodicDiscreteUpdateEvent(time_step, 0.0, self._advance_filter)
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._sample)
        self._measured = self.DeclareStateOutputPort("measured_lengths", self._reading)

    def get_input_port_piston_state(self):
        return self._piston_state

    def get_output_port_measured_lengths(self):
        return self._measured

    def _signal(self, context):
        """The lengths [m] the A/D converter sees now."""
        if self._filter is None:
            return self._piston_state.Eval(context)[:self._legs]
        return context.get_discrete_state(self._filter).get_value()

    def _advance_filter(self, context, discrete_state):
        piston = self._piston_state.Eval(context)
        filtered = context.get_discrete_state(self._filter).get_value()
        n = self._legs
        discrete_state.get_mutable_vector(self._filter).SetFromVector(filter_step(
            filtered, piston[:n], piston[n:], self._sensors.filter_hz, self._time_step))

    def _sample(self, context, discrete_state):
        index = int(context.get_discrete_state(self._count).GetAtIndex(0)) + 1
        reading = measure(self._signal(context), index, self._sensors)
        discrete_state.get_mutable_vector(self._reading).SetFromVector(reading)
        discrete_state.get_mutable_vector(self._count).SetAtIndex(0, index)

    def set_initial_reading(self, context, lengths) -> None:
        """The reading held before the first sample (sample index 0), and the
        filter at rest at ``lengths``."""
        context.SetDiscreteState(self._reading, measure(lengths, 0, self._sensors))
        context.SetDiscreteState(self._count, [0.0])
        if self._filter is not None:
            context.SetDiscreteState(self._filter, np.asarray(lengths, float))


class IdealStrokeSensors(Diagram):
    """:class:`StrokeSensors` without quantisation or noise, from Drake's
    primitive systems, so the sampling costs no Python: with
    ``sensors.filter_hz > 0`` ``length_selector`` -> ``length_filter`` ->
    ``sample_and_hold`` (a zero-order hold), else ``sample_and_hold`` alone,
    a discrete linear system that selects the lengths and holds them. Same
    ports and the same readings.

    With ``selector`` (legs or 2 legs, n), the matrix taking the input to the
    lengths (and then their rates, which the filter needs), the input is that
    n-vector (``state``, e.g. the plant's state) instead of ``piston_state``.
    ``initial_lengths`` (legs) [m]: the default reading and filter state."""

    def __init__(self, sensors: Sensors, *, legs: int = 3, selector=None,
                 time_step: float | None = None, initial_lengths=None):
        super().__init__()
        check_section(sensors, "rig.sensors", "IdealStrokeSensors")
        if sensors.quantization_m > 0.0 or sensors.noise_std_m > 0.0:
            raise ValueError("IdealStrokeSensors has neither quantisation nor noise")
        filtered = _filtered(sensors, time_step)
        builder = DiagramBuilder()
        n = legs
        matrix = np.hstack([np.eye(n), np.zeros((n, n))]) if selector is None else selector
        matrix = np.asarray(matrix, float)
        self._filter = None
        if filtered:
            if selector is None:
                matrix = np.eye(2 * n)
            if matrix.shape[0] != 2 * n:
                raise ValueError("the stroke signal filter needs the lengths and their rates: "
                                 f"a ({2 * n}, n) selector")
            decay, rate_gain = filter_coefficients(sensors.filter_hz, time_step)
            eye = np.eye(n)
            select = builder.AddNamedSystem("length_selector", MatrixGain(matrix))
            self._filter = builder.AddNamedSystem("length_filter", LinearSystem(
                decay * eye, np.hstack([(1.0 - decay) * eye, rate_gain * eye]), eye,
                np.zeros((n, 2 * n)), time_step))
            builder.Connect(select.get_output_port(), self._filter.get_input_port())
            # A zero-order hold as a linear system, x[k+1] = u(t_k), y = x,
            # so that its default state can be the initial reading.
            self._hold = builder.AddNamedSystem("sample_and_hold", LinearSystem(
                np.zeros((n, n)), eye, eye, np.zeros((n, n)), sensors.sample_period_s))
            builder.Connect(self._filter.get_output_port(), self._hold.get_input_port())
            entry = select
        else:
            # Selection and hold in one system, x[k+1] = S u(t_k), y = x: the
            # ZeroOrderHold's samples, one block fewer at every plant step.
            self._hold = builder.AddNamedSystem("sample_and_hold", LinearSystem(
                np.zeros((n, n)), matrix[:n], np.eye(n), np.zeros((n, matrix.shape[1])),
                sensors.sample_period_s))
            entry = self._hold
        builder.ExportInput(entry.get_input_port(), "piston_state" if selector is None else "state")
        builder.ExportOutput(self._hold.get_output_port(), "measured_lengths")
        builder.BuildInto(self)
        self.set_name("stroke_sensors")
        if initial_lengths is not None:
            initial = np.asarray(initial_lengths, float)
            self._hold.configure_default_state(initial)
            if self._filter is not None:
                self._filter.configure_default_state(initial)

    def get_input_port_piston_state(self):
        """None when built with a ``selector`` (the input is ``state``)."""
        return self.GetInputPort("piston_state") if self.HasInputPort("piston_state") else None

    def get_output_port_measured_lengths(self):
        return self.GetOutputPort("measured_lengths")

    def set_initial_reading(self, context, lengths) -> None:
        """The reading held before the first sample, and the filter at rest at ``lengths``."""
        lengths = np.asarray(lengths, float)
        self.GetMutableSubsystemContext(self._hold, context).SetDiscreteState(lengths)
        if self._filter is not None:
            self.GetMutableSubsystemContext(self._filter, context).SetDiscreteState(lengths)


def make_stroke_sensors(sensors: Sensors, *, legs: int = 3, state_selector=None,
                        time_step: float | None = None, initial_lengths=None):
    """The sensors block of ``legs`` legs for ``sensors``: primitives when
    ideal, else the LeafSystem. Ideal ones given ``state_selector`` (legs or
    2 legs, n) read the
    lengths (and rates) from that longer state (see
    :class:`IdealStrokeSensors`); the LeafSystem always reads the piston
    state. ``time_step`` [s], the plant step, is the filter's step (needed
    when ``sensors.filter_hz > 0``)."""
    if sensors.quantization_m > 0.0 or sensors.noise_std_m > 0.0:
        return StrokeSensors(sensors, legs=legs, time_step=time_step,
                             initial_lengths=initial_lengths)
    return IdealStrokeSensors(sensors, legs=legs, selector=state_selector, time_step=time_step,
                              initial_lengths=initial_lengths)
