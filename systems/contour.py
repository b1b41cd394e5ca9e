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
path is a helix whose turns lie about 14 mm apart along its axis). On a
tabulated path, bounds on the path's derivatives per segment prove Newton's
point the nearest in the window for nearly every sample: by one look-up, else
from the distances to the window's nodes. Where they cannot (Newton meets
negative curvature, does not converge, or another basin may be nearer), a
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

import math
from typing import Callable

import numpy as np
from pydrake.systems.framework import LeafSystem

from hpm.plant.kinematics import link_motion, mechanism
from hpm.plant.parameters import Rig

from . import path_search
from .tables import QuinticPath

__all__ = ["link_space_path", "nearest_point", "nearest_points", "contour_errors", "ContourError"]


def link_space_path(trajectory, rig: Rig) -> Callable:
    """``s -> (P_d, P_d', P_d'')``: desired lengths and their path derivatives
    (``rig``: a Rig or its Mechanism)."""

    def curve(s):
        q, qd, qdd = trajectory.evaluate(s)
        return link_motion(q, qd, qdd, rig)

    return curve


def _point_query(curve):
    """``s -> (P, P', P'')`` for one ``s`` in Python floats: the curve's own
    ``at`` (:class:`QuinticPath`), else its vectorised call converted."""
    return getattr(curve, "at", None) or (lambda s: tuple(tuple(map(float, v)) for v in curve(s)))


def _newton_one(curve, point, s, s_low, s_high, tol, iterations=30):
    """:func:`_newton` for one point, in Python floats (the per-sample case);
    the sums run over the axes in order."""
    s = min(max(float(s), s_low), s_high)
    at = _point_query(curve)
    a = [float(x) for x in point]
    for _ in range(iterations):
        p, d, e = at(s)
        r = [pi - ai for pi, ai in zip(p, a)]
        g2 = d[0] * d[0]
        for di in d[1:]:
            g2 += di * di
        for ri, ei in zip(r, e):
            g2 += ri * ei
        if g2 <= 0.0:
            return s, False
        g1 = r[0] * d[0]
        for ri, di in zip(r[1:], d[1:]):
            g1 += ri * di
        s_new = min(max(s - g1 / g2, s_low), s_high)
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


def _window_grid(curve, s_low: float, s_high: float, scan: int):
    """A grid over ``[s_low, s_high]``, its ends included, fine enough to
    separate the distance's local minima, and the curve's points there: a
    tabulated path's own nodes between the ends, else ``scan`` points."""
    nodes = getattr(curve, "nodes", None)
    if nodes is not None and 0.0 <= s_low and s_high <= curve.horizon:
        first = math.floor(s_low / curve.step) + 1
        last = math.ceil(s_high / curve.step) - 1
        at = _point_query(curve)
        grid = np.concatenate([[s_low], np.arange(first, last + 1) * curve.step, [s_high]])
        values = np.vstack([at(s_low)[0], nodes[first:last + 1], at(s_high)[0]])
        return grid, values
    grid = np.linspace(s_low, s_high, scan)
    return grid, curve(grid)[0]


def _is_nearest_by_bounds(curve, point, s: float, value, d_s: float, s_low: float,
                          s_high: float) -> bool:
    """Whether Newton's stationary point ``s`` (``P(s) = value``, squared
    distance ``d_s``) is the nearest point of a tabulated path to ``point``
    on ``[s_low, s_high]``, shown from the path's per-segment bounds
    (:class:`~hpm.systems.tables.QuinticPath`) and the distances to its
    nodes in the window, with ``g(s') = |P(s') - point|^2 / 2``:

    - on the segments ``j - 1 .. j + 1`` around ``s`` (segment ``j``), all
      within ``2 h`` of it, ``g'' = |P'|^2 + (P - a) . P''
      >= v^2 + (P(s) - a) . P''(s) - 2 h (d J + V M) > 0``
      (``v``, ``V``: lowest and highest ``|P'|``, ``M``: highest ``|P''|``,
      ``J``: highest ``|P'''|`` there, ``d = |P(s) - a|``): ``s`` is the
      only minimum there;
    - on every other segment of the window ``|P - a|^2`` is at least the
      least of its ends' less ``(V^2 + (D + V h) M) h^2 / 4`` (``|P - a|^2``
      has a second derivative of at most ``2 (V^2 + D M)`` there, ``D`` the
      distance at an end), and each end must exceed ``d^2``.

    Compiled (:func:`hpm.systems.path_search.nearest_by_bounds`); False
    means: search the window (:func:`_nearest_in_window`)."""
    bounds = getattr(curve, "local_bounds", None)
    if bounds is None or s_low < 0.0 or s_high > curve.horizon:
        return False
    return path_search.nearest_by_bounds(
        curve.rows, curve.step, bounds, curve.nodes, curve.node_margin, curve.node_margin_per_m,
        np.asarray(point, float), s, np.asarray(value, float), d_s, s_low, s_high)


def _nearest_in_window(curve, point, s, converged, s_low, s_high, tol, scan):
    """``(s, |P(s) - point|^2)`` of the nearest point within the window: the
    Newton solution ``s`` compared with the minimum of every basin a grid of
    the window shows (each polished by Newton within its neighbouring grid
    cells, the window's ends included). A converged Newton solution is only
    a local minimum; on a path that curves back, or when the point lags far
    behind, a nearer one can lie elsewhere in the window."""
    a = np.asarray(point, float)
    at = _point_query(curve)

    def distance(x):
        p = np.asarray(at(x)[0])
        return float((p - a) @ (p - a))

    inside = converged and s_low < s < s_high
    d_s = distance(s) if inside else np.inf
    grid, values = _window_grid(curve, s_low, s_high, scan)
    d = np.einsum("ij,ij->i", values - a, values - a)
    candidates = [(d_s, s)] if inside else []
    padded = np.concatenate([[np.inf], d, [np.inf]])
    minima = np.flatnonzero((d <= padded[:-2]) & (d <= padded[2:]))
    last = len(grid) - 1
    for k in minima:
        low, high = grid[max(k - 1, 0)], grid[min(k + 1, last)]
        if inside and low < s < high:
            continue  # Newton's own basin
        polished, _ = _newton_one(curve, a, grid[k], low, high, tol)
        candidates += [(distance(polished), polished), (float(d[k]), float(grid[k]))]
    best = min(candidates)
    return best[1], best[0]


def nearest_points(curve: Callable, points, s_guess, s_low, s_high, *, tol: float = 1e-12,
                   scan: int = 64) -> np.ndarray:
    """Path parameters of the points of ``curve`` nearest each of ``points (N, m)``,
    each searched on its own ``[s_low, s_high]``: Newton for all at once,
    then each checked against the other basins of its window: on a
    tabulated path by the certificates where they hold (the look-up in
    :meth:`~hpm.systems.tables.QuinticPath.nearest_certificate`, all at once,
    then :func:`_is_nearest_by_bounds`), else by :func:`_nearest_in_window`."""
    points = np.atleast_2d(np.asarray(points, float))
    n = len(points)
    s_low = np.broadcast_to(np.asarray(s_low, float), (n,)).copy()
    s_high = np.broadcast_to(np.asarray(s_high, float), (n,)).copy()
    s, converged = _newton(curve, points, np.broadcast_to(np.asarray(s_guess, float), (n,)).copy(),
                           s_low, s_high, tol)
    check = converged & (s_low < s) & (s < s_high)
    certified = np.zeros(n, bool)
    if hasattr(curve, "local_bounds") and n and np.all(s_low >= 0.0) \
            and np.all(s_high <= curve.horizon):
        values = curve(s)[0]
        d_s = np.einsum("ij,ij->i", values - points, values - points)
        bound = np.asarray(curve.nearest_certificate(float(np.max(s_high - s_low))))
        k = np.minimum((s / curve.step).astype(int), len(bound) - 1)
        certified = check & (d_s < bound[k])
        for i in np.flatnonzero(check & ~certified):
            certified[i] = _is_nearest_by_bounds(curve, points[i].tolist(), float(s[i]),
                                                 values[i].tolist(), float(d_s[i]),
                                                 float(s_low[i]), float(s_high[i]))
    for k in np.flatnonzero(~certified):
        s[k] = _nearest_in_window(curve, points[k], float(s[k]), bool(converged[k]),
                                  float(s_low[k]), float(s_high[k]), tol, scan)[0]
    return s


def nearest_point(curve: Callable, point, s_guess: float | None, s_low: float, s_high: float, *,
                  tol: float = 1e-12, scan: int = 64) -> float:
    """Path parameter of the point of ``curve`` nearest ``point`` on ``[s_low, s_high]``,
    Newton started from ``s_guess`` (None: the window's grid point nearest ``point``)."""
    return _nearest_point_and_value(curve, point, s_guess, s_low, s_high, tol, scan)[0]


def _nearest_point_and_value(curve, point, s_guess, s_low, s_high, tol, scan=64, reach=None,
                             bound=None):
    """:func:`nearest_point` and the curve's point there, ``(s, P(s))``. Newton
    starts from ``s_guess``, or with None from the window's grid point
    nearest ``point``; on a tabulated path (:class:`QuinticPath`) it runs
    compiled, accepted where a certificate proves its point the nearest,
    else the window's other basins and ends are searched
    (:func:`_nearest_in_window`). ``reach`` [s], at least the window's width,
    keys the certificate's bounds; ``bound`` is that certificate when the
    caller holds it."""
    fast = None
    if hasattr(curve, "certified_newton"):
        if bound is None:
            bound = curve.nearest_certificate(s_high - s_low if reach is None else reach)
        fast = curve.certified_newton(point, s_guess, s_low, s_high, tol, bound)
    if fast is None:
        if s_guess is None:
            grid, values = _window_grid(curve, s_low, s_high, scan)
            offsets = values - np.asarray(point, float)
            s_guess = float(grid[np.argmin(np.einsum("ij,ij->i", offsets, offsets))])
        s, converged = _newton_one(curve, point, s_guess, s_low, s_high, tol)
        value = None
    else:
        # The common case, no other basin near: proved by one look-up in the
        # certificate, else by the bounds between nodes (_is_nearest_by_bounds),
        # inside the same compiled call.
        s, converged, value, proof = fast
        if proof:
            return s, value
    best, _ = _nearest_in_window(curve, point, s, converged, s_low, s_high, tol, scan)
    if best != s or value is None:
        s, value = best, _point_query(curve)(best)[0]
    return s, value


def contour_errors(trajectory, rig: Rig, times, lengths, window: float) -> np.ndarray:
    """``E_r`` [m] for actual ``lengths (N, legs)`` at ``times (N,)``, all rows at once."""
    times = np.asarray(times, float)
    lengths = np.asarray(lengths, float)
    if len(times) == 0:
        return np.empty((0, mechanism(rig).legs))
    curve = QuinticPath(link_space_path(trajectory, rig), times.max() + window, 0.01)
    s = nearest_points(curve, lengths, times, np.maximum(times - window, 0.0), times + window)
    return curve(s)[0] - lengths


class ContourError(LeafSystem):
    """Contour error of the measured lengths against the desired link path.

    Input ``measured_lengths`` (legs) [m]; output ``contour_error`` (legs) [m],
    direct feedthrough of the input and the time: the nearest point of the
    path within the window ``[t - w, t + w]`` (``w = window`` [s]), Newton
    started from the window's node nearest the input (no state, so no warm
    start to carry). The rig computer reads the held reading once per
    sample, when the CCPM forms its command; the output is cached until the
    time or the reading moves. The path is tabulated up to ``horizon`` [s]
    (:class:`hpm.systems.tables.QuinticPath`, within 1e-13 m of the exact
    path; the exact path beyond) so each search costs a few interpolations.
    With ``hold`` the window is centred on the latest sample instant
    ``k period``, matching a held setpoint.
    """

    def __init__(self, trajectory, rig: Rig, *, window: float, period: float,
                 horizon: float, hold: bool = False):
        super().__init__()
        self._curve = QuinticPath(link_space_path(trajectory, rig), horizon + window, period)
        # The certificate's bounds now, not inside the first step of a run.
        self._bound = self._curve.nearest_certificate(2.0 * window)
        self._window = window
        self._period = period
        # 1e-10 s on the path parameter is below 1e-10 m on the paper's paths.
        self._tol = 1e-10
        self._hold = hold
        legs = mechanism(rig).legs
        self._measured = self.DeclareVectorInputPort("measured_lengths", legs)
        self._evaluate_measured = self._measured.Eval
        self._output = self.DeclareVectorOutputPort(
            "contour_error", legs, self._calc,
            prerequisites_of_calc={self._measured.ticket(), self.time_ticket()})

    def get_input_port_measured_lengths(self):
        return self._measured

    def get_output_port_contour_error(self):
        return self._output

    def _solve(self, context) -> tuple[float, list]:
        """``(s*, E_r)`` for the input and time in ``context``, as floats."""
        m = self._evaluate_measured(context).tolist()
        t = context.get_time()
        if self._hold:
            t = math.floor(t / self._period + 1e-9) * self._period  # sample_time, without the calls
        start = t - self._window
        s, p = _nearest_point_and_value(self._curve, m, None, 0.0 if 0.0 > start else start,
                                        t + self._window, self._tol, bound=self._bound)
        return s, [pi - mi for pi, mi in zip(p, m)]

    def compute(self, context) -> tuple[float, np.ndarray]:
        """``(s*, E_r)`` for the input and time in ``context`` (this block's)."""
        s, error = self._solve(context)
        return s, np.array(error)

    def _calc(self, context, output):
        # Floats, and the output written through its numpy view: after a
        # plant step every call into Drake and every numpy call costs
        # several microseconds.
        output.get_mutable_value()[:] = self._solve(context)[1]
