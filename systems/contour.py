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
    - contour_error (contour_state, with the integral, given an integral limit)
"""

from __future__ import annotations

from typing import Callable

import numpy as np
from pydrake.systems.framework import LeafSystem

from hpm.plant.kinematics import link_motion
from hpm.plant.parameters import Geometry

from .tables import QuinticPath, sample_time

__all__ = ["link_space_path", "nearest_point", "nearest_points", "contour_errors", "ContourError"]


def link_space_path(trajectory, geometry: Geometry) -> Callable:
    """``s -> (P_d, P_d', P_d'')``: desired lengths and their path derivatives."""

    def curve(s):
        q, qd, qdd = trajectory.evaluate(s)
        return link_motion(q, qd, qdd, geometry)

    return curve


def _point_query(curve):
    """``s -> (P, P', P'')`` for one ``s`` in Python floats: the curve's own
    ``at`` (:class:`QuinticPath`), else its vectorised call converted."""
    return getattr(curve, "at", None) or (lambda s: tuple(tuple(map(float, v)) for v in curve(s)))


def _newton_one(curve, point, s, s_low, s_high, tol, iterations=30):
    """:func:`_newton` for one point, in Python floats (the per-sample case)."""
    s = min(max(float(s), s_low), s_high)
    at = _point_query(curve)
    a0, a1, a2 = (float(x) for x in point)
    for _ in range(iterations):
        (p0, p1, p2), (d0, d1, d2), (e0, e1, e2) = at(s)
        r0, r1, r2 = p0 - a0, p1 - a1, p2 - a2
        g2 = d0 * d0 + d1 * d1 + d2 * d2 + r0 * e0 + r1 * e1 + r2 * e2
        if g2 <= 0.0:
            return s, False
        s_new = min(max(s - (r0 * d0 + r1 * d1 + r2 * d2) / g2, s_low), s_high)
        if abs(s_new - s) <= tol * max(1.0, abs(s)):
            return s_new, True
        s = s_new
    return s, False


def _newton(curve, points, s, s_low, s_high, tol, iterations=30):
    """Vectorised safeguarded Newton on ``g'(s) = 0``; returns ``(s, converged)``."""
    if len(s) == 1:
        s1, ok = _newton_one(curve, points[0], s[0], s_low[0], s_high[0], tol, iterations)
        return np.array([s1]), np.array([ok])
    s = np.clip(s, s_low, s_high)
    converged = np.zeros(len(s), bool)
    active = np.ones(len(s), bool)
    for _ in range(iterations):
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        p, dp, ddp = curve(s[idx])
        r = p - points[idx]
        g1 = np.einsum("ij,ij->i", r, dp)
        g2 = np.einsum("ij,ij->i", dp, dp) + np.einsum("ij,ij->i", r, ddp)
        bad = g2 <= 0.0
        step = np.where(bad, 0.0, g1 / np.where(bad, 1.0, g2))
        s_new = np.clip(s[idx] - step, s_low[idx], s_high[idx])
        done = np.abs(s_new - s[idx]) <= tol * np.maximum(1.0, np.abs(s[idx]))
        s[idx] = s_new
        converged[idx[done & ~bad]] = True
        active[idx[done | bad]] = False
    return s, converged


def nearest_points(curve: Callable, points, s_guess, s_low, s_high, *, tol: float = 1e-12,
                   scan: int = 64) -> np.ndarray:
    """Path parameters of the points of ``curve`` nearest each of ``points (N, 3)``,
    each searched on its own ``[s_low, s_high]``."""
    points = np.atleast_2d(np.asarray(points, float))
    n = len(points)
    s_low = np.broadcast_to(np.asarray(s_low, float), (n,)).copy()
    s_high = np.broadcast_to(np.asarray(s_high, float), (n,)).copy()
    s, converged = _newton(curve, points, np.broadcast_to(np.asarray(s_guess, float), (n,)).copy(),
                           s_low, s_high, tol)
    for k in np.flatnonzero(~(converged & (s > s_low) & (s < s_high))):
        grid = np.linspace(s_low[k], s_high[k], scan)
        d = np.sum((curve(grid)[0] - points[k]) ** 2, axis=-1)
        start = grid[int(np.argmin(d))]
        polished, _ = _newton(curve, points[k:k + 1], np.array([start]), s_low[k:k + 1],
                              s_high[k:k + 1], tol)
        candidates = np.array([polished[0], start, s_low[k], s_high[k]])
        dist = np.sum((curve(candidates)[0] - points[k]) ** 2, axis=-1)
        s[k] = candidates[int(np.argmin(dist))]
    return s


def nearest_point(curve: Callable, point, s_guess: float, s_low: float, s_high: float, *,
                  tol: float = 1e-12, scan: int = 64) -> float:
    """Path parameter of the point of ``curve`` nearest ``point`` on ``[s_low, s_high]``."""
    return _nearest_point_and_value(curve, point, s_guess, s_low, s_high, tol, scan)[0]


def _nearest_point_and_value(curve, point, s_guess, s_low, s_high, tol, scan=64):
    """:func:`nearest_point` and the curve's point there, ``(s, P(s))``: one
    Newton loop on floats for a tabulated path (:meth:`QuinticPath.newton`)."""
    fast = curve.newton(point, s_guess, s_low, s_high, tol) if hasattr(curve, "newton") else None
    if fast is not None:
        s, converged, value = fast
    else:
        s, converged = _newton_one(curve, point, s_guess, s_low, s_high, tol)
        value = None
    if not (converged and s_low < s < s_high):
        s, value = float(nearest_points(curve, point, s_guess, s_low, s_high, tol=tol,
                                        scan=scan)[0]), None
    return s, (_point_query(curve)(s)[0] if value is None else value)


def contour_errors(trajectory, geometry: Geometry, times, lengths, window: float) -> np.ndarray:
    """``E_r`` [m] for actual ``lengths (N, 3)`` at ``times (N,)``, all rows at once."""
    times = np.asarray(times, float)
    lengths = np.asarray(lengths, float)
    if len(times) == 0:
        return np.empty((0, 3))
    curve = QuinticPath(link_space_path(trajectory, geometry), times[-1] + window, 0.01)
    s = nearest_points(curve, lengths, times, np.maximum(times - window, 0.0), times + window)
    return curve(s)[0] - lengths


class ContourError(LeafSystem):
    """Contour error of the measured lengths against the desired link path.

    Input ``measured_lengths`` (3) [m]; output ``contour_error`` (3) [m],
    computed every ``period`` [s] at ``offset`` [s] after each sample instant
    over the window ``[t - w, t + w]`` (``w = window`` [s]) and held until
    the next: the rig computer works it out once per reading. Discrete
    state: the path parameter of the nearest point, which warm-starts the
    next search, and the error. With ``horizon`` [s] the path is tabulated up
    to it (:class:`hpm.systems.tables.QuinticPath`, within 1e-13 m of the exact
    path) so each search costs a few interpolations. With ``hold`` the window
    is centred on the latest sample instant, matching a held setpoint.

    With ``integral_limit`` [m s] the block also holds the CCPM's clamped
    integral of ``E_r`` (:func:`hpm.systems.ccpm.integrate_contour_error`): the
    output is then ``contour_state`` (6), ``[E_r [m], int E_r [m s]]``, the
    integral over the samples before this one, as :class:`hpm.systems.ccpm.CCPM`
    holds it when it forms the command. It rides on the same event, so the
    CCPM's integral costs no block of its own (the tabulated realisation,
    :class:`hpm.systems.valve_law.PrimitiveValveLaw`).
    """

    def __init__(self, trajectory, geometry: Geometry, *, window: float, period: float,
                 horizon: float | None = None, offset: float = 0.0, hold: bool = False,
                 integral_limit: float | None = None):
        super().__init__()
        self._curve = link_space_path(trajectory, geometry)
        if horizon is not None:
            self._curve = QuinticPath(self._curve, horizon + window, period)
        self._window = window
        self._period = period
        # 1e-10 s on the path parameter is below 1e-10 m on the paper's paths.
        self._tol = 1e-10
        self._hold = hold
        self._limit = integral_limit
        extra = 0 if integral_limit is None else 3
        self._measured = self.DeclareVectorInputPort("measured_lengths", 3)
        # Two groups, each read or written with one call per event: the
        # search's own state [s, (next integral)], and what the output holds
        # [E_r, (integral)]. The integral the command uses now, and the one it
        # will use at the next sample.
        self._s = self.DeclareDiscreteState(1 + extra)
        self._held = self.DeclareDiscreteState(3 + extra)
        self.DeclarePeriodicDiscreteUpdateEvent(period, offset, self._update)
        self._output = self.DeclareStateOutputPort(
            "contour_error" if integral_limit is None else "contour_state", self._held)

    def get_input_port_measured_lengths(self):
        return self._measured

    def get_output_port_contour_error(self):
        """``E_r`` (3); with an integral limit, :meth:`get_output_port_contour_state`."""
        return self._output if self._limit is None else None

    def get_output_port_contour_state(self):
        """``[E_r, int E_r]`` (6), with an integral limit only."""
        return self._output if self._limit is not None else None

    def _solve(self, context, previous: float) -> tuple[float, list]:
        """``(s*, E_r)`` for the input and time in ``context``, as floats,
        warm-started from the ``previous`` solution advanced by one sample."""
        m = self._measured.Eval(context).tolist()
        t = context.get_time()
        if self._hold:
            t = sample_time(t, self._period)
        s, p = _nearest_point_and_value(self._curve, m, max(previous + self._period,
                                                            t - self._window),
                                        max(t - self._window, 0.0), t + self._window, self._tol)
        return s, [p[0] - m[0], p[1] - m[1], p[2] - m[2]]

    def compute(self, context) -> tuple[float, np.ndarray]:
        """``(s*, E_r)`` for the input and time in ``context``."""
        s, error = self._solve(context, context.get_discrete_state(self._s).GetAtIndex(0))
        return s, np.array(error)

    def set_initial_state(self, context) -> np.ndarray:
        """Hold the error of the current input before the first event (the
        rig computer's first reading), the integrals zero; ``context`` is
        this block's."""
        s, error = self.compute(context)
        extra = np.zeros(0 if self._limit is None else 3)
        context.SetDiscreteState(self._s, np.r_[s, extra])
        context.SetDiscreteState(self._held, np.r_[error, extra])
        return error

    def _update(self, context, discrete_state):
        # Floats and one call per group: after a plant step every call into
        # Drake and every numpy call costs several microseconds. Drake hands
        # the update the current state in ``discrete_state``: read it there.
        state = discrete_state.get_value(self._s).tolist()
        s, error = self._solve(context, state[0])
        if self._limit is None:
            discrete_state.set_value(self._s, [s])
            discrete_state.set_value(self._held, error)
            return
        # clip(I + T E_r, +-limit), as integrate_contour_error, on floats.
        limit, period, integral = self._limit, self._period, state[1:]
        following = [min(max(i + period * e, -limit), limit) for i, e in zip(integral, error)]
        discrete_state.set_value(self._s, [s, *following])
        discrete_state.set_value(self._held, [*error, *integral])
