"""Contour error in link space (Section 4.1, Fig. 8).

The desired path in link space is the curve ``P_d(s) = l_d(q_d(s))`` of the
desired cylinder lengths over the path parameter ``s`` (the trajectory's
time). The contour error ``E_r = P_d(s*) - P_a`` is the vector from the
actual point ``P_a`` to the nearest point of that curve, not the tracking
error ``E = P_d(t) - P_a`` (eq. 28).

Method: minimise ``g(s) = |P_d(s) - P_a|^2 / 2`` over a window
``|s - t| <= w`` around the current time by Newton's method on
``g'(s) = (P_d - P_a) . P_d'``, ``g'' = |P_d'|^2 + (P_d - P_a) . P_d''``,
warm-started from the previous solution. The window keeps the search on the
current turn of a curve that comes back near itself (trajectory 2's link
path is a helix whose turns lie about 14 mm apart along its axis). Where
Newton leaves the window, meets negative curvature or does not converge, a
dense scan of the window picks the start and Newton polishes it; the result
is checked against the window ends, so the global minimum within the window
is returned.

.. pydrake_system::

    name: ContourError
    input_ports:
    - measured_lengths
    output_ports:
    - contour_error
"""

from __future__ import annotations

from typing import Callable

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, LeafSystem, ValueProducer

from plant.kinematics import inverse_kinematics, length_accelerations, length_rates
from plant.parameters import Geometry

__all__ = ["link_space_path", "nearest_point", "contour_errors", "ContourError"]


def link_space_path(trajectory, geometry: Geometry) -> Callable:
    """``s -> (P_d, P_d', P_d'')``: desired lengths and their path derivatives."""

    def curve(s):
        q, qd, qdd = trajectory.evaluate(s)
        return (inverse_kinematics(q, geometry), length_rates(q, qd, geometry),
                length_accelerations(q, qd, qdd, geometry))

    return curve


def nearest_point(curve: Callable, point, s_guess: float, s_low: float, s_high: float, *,
                  tol: float = 1e-12, scan: int = 64) -> float:
    """Path parameter of the point of ``curve`` nearest ``point`` on ``[s_low, s_high]``."""
    point = np.asarray(point, float)

    def newton(s):
        for _ in range(30):
            p, dp, ddp = curve(s)
            r = p - point
            g1 = r @ dp
            g2 = dp @ dp + r @ ddp
            if g2 <= 0.0:
                return None
            step = g1 / g2
            s_new = min(max(s - step, s_low), s_high)
            if abs(s_new - s) <= tol * max(1.0, abs(s)):
                return s_new
            s = s_new
        return None

    def dist2(s):
        p = curve(s)[0]
        return float(np.sum((p - point) ** 2))

    s = newton(min(max(s_guess, s_low), s_high))
    interior = s is not None and s_low < s < s_high
    if interior:
        return s
    grid = np.linspace(s_low, s_high, scan)
    d = np.sum((curve(grid)[0] - point) ** 2, axis=-1)
    k = int(np.argmin(d))
    start = grid[k]
    s = newton(start)
    candidates = [c for c in (s, start, s_low, s_high) if c is not None]
    return min(candidates, key=dist2)


def contour_errors(trajectory, geometry: Geometry, times, lengths, window: float) -> np.ndarray:
    """``E_r`` [m] for actual ``lengths (N, 3)`` at ``times (N,)``, warm-started along the run."""
    curve = link_space_path(trajectory, geometry)
    out = np.empty((len(times), 3))
    s = float(times[0]) if len(times) else 0.0
    for k, (t, actual) in enumerate(zip(times, lengths)):
        s = nearest_point(curve, actual, s, max(t - window, 0.0), t + window)
        out[k] = curve(s)[0] - actual
    return out


class ContourError(LeafSystem):
    """Contour error of the measured lengths against the desired link path.

    Input ``measured_lengths`` (3) [m]; output ``contour_error`` (3) [m],
    evaluated at the current time over the window ``[t - w, t + w]``
    (``w = window`` [s]). Discrete state: the last path parameter, updated
    every ``period`` [s] to warm-start the next search.
    """

    def __init__(self, trajectory, geometry: Geometry, *, window: float, period: float):
        super().__init__()
        self._curve = link_space_path(trajectory, geometry)
        self._window = window
        self._measured = self.DeclareVectorInputPort("measured_lengths", 3)
        self._s = self.DeclareDiscreteState(1)
        self._solution = self.DeclareCacheEntry(
            "nearest_parameter", ValueProducer(lambda: AbstractValue.Make(0.0),
                                               self._calc_parameter),
            prerequisites_of_calc={self.time_ticket(), self._measured.ticket(), self.xd_ticket()})
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self._error = self.DeclareVectorOutputPort(
            "contour_error", BasicVector(3), self._calc_error,
            prerequisites_of_calc={self._solution.ticket()})

    def get_input_port_measured_lengths(self):
        return self._measured

    def get_output_port_contour_error(self):
        return self._error

    def _calc_parameter(self, context, value):
        t = context.get_time()
        guess = context.get_discrete_state(self._s).GetAtIndex(0)
        s = nearest_point(self._curve, self._measured.Eval(context), max(guess, t - self._window),
                          max(t - self._window, 0.0), t + self._window)
        value.set_value(s)

    def _update(self, context, discrete_state):
        s = self._solution.Eval(context)
        discrete_state.get_mutable_vector(self._s).SetAtIndex(0, s)

    def _calc_error(self, context, output):
        s = self._solution.Eval(context)
        output.SetFromVector(self._curve(s)[0] - self._measured.Eval(context))
