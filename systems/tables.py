"""Precomputation for blocks whose outputs depend only on time.

The desired motion at the rig computer's sample instants is the same for
every run of a path, so the trajectory source, the inverse kinematics and the
inverse dynamics can evaluate it, vectorised, for a run's horizon before the
simulation starts (:class:`SampledMotion`); the desired link path is
tabulated for the contour search (:class:`QuinticPath`).
"""

from __future__ import annotations

import math

import numpy as np

from . import path_search

__all__ = ["QuinticPath", "SampledMotion", "sample_index", "sample_time", "chunked"]


def sample_index(time: float, period: float) -> int:
    """The index ``k`` of the latest sample instant ``k * period`` at or before ``time``."""
    return math.floor(time / period + 1e-9)


def sample_time(time: float, period: float) -> float:
    """The latest sample instant ``k * period`` at or before ``time``."""
    return sample_index(time, period) * period


def chunked(function, rows: np.ndarray, chunk: int = 4096) -> np.ndarray:
    """``function(rows)`` evaluated ``chunk`` rows at a time: a vectorised
    inverse dynamics holds several (n, 6, 6) arrays, about 870 MiB at once
    for a 1000 s run."""
    parts = [function(rows[start:start + chunk]) for start in range(0, len(rows), chunk)]
    return np.concatenate(parts) if parts else np.empty((0,) + np.shape(function(rows[:1]))[1:])


class SampledMotion:
    """The desired motion ``(q, q_dot, q_ddot)`` (3 k columns, k coordinates) of ``trajectory``
    at the sample instants ``k * period``, ``k = 0 .. n``, covering
    ``horizon`` [s]. One object is shared by the blocks that precompute from
    it, so they see the same floats as the source outputs."""

    def __init__(self, trajectory, period: float, horizon: float):
        if not (horizon > 0.0 and math.isfinite(horizon)):
            raise ValueError(f"horizon = {horizon!r}: must be a finite time > 0 [s]")
        self.trajectory = trajectory
        self.period = float(period)
        n = int(math.ceil(horizon / period - 1e-9))
        self.times = np.arange(n + 1) * self.period
        self.motions = np.ascontiguousarray(np.hstack(trajectory.evaluate(self.times)))
        # Per-row Python lists, and each row's index by its values: a block
        # finds the row its input is with one dictionary look-up, no numpy
        # call and no clock per sample.
        self.rows = self.motions.tolist()
        self.index = {tuple(row): k for k, row in enumerate(self.rows)}

    def __len__(self) -> int:
        return len(self.times)


def _segment_bounds(coeffs: np.ndarray, step: float):
    """Bounds over each segment of a quintic ``p(u) = sum c_k u^k``, ``u`` in
    [0, 1], ``s = (j + u) step`` (``coeffs`` (n, 6, 3)): the lowest and the
    highest ``|P'|`` [m/s], the highest ``|P''|`` [m/s^2] and ``|P'''|``
    [m/s^3], from the coefficients alone.

    In each derivative the part linear in ``u`` has a norm convex in ``u``
    (largest at an end, least at the foot of the perpendicular from 0); the
    rest is at most the sum of its coefficients' norms."""
    def norm(x):
        return np.linalg.norm(x, axis=-1)

    c1, c2, c3, c4, c5 = (coeffs[:, k] for k in range(1, 6))
    rest = 3 * norm(c3) + 4 * norm(c4) + 5 * norm(c5)
    line = 2 * c2
    length2 = np.einsum("ij,ij->i", line, line)
    foot = np.clip(-np.einsum("ij,ij->i", c1, line) / np.where(length2 > 0.0, length2, 1.0),
                   0.0, 1.0)
    low = norm(c1 + foot[:, None] * line) - rest
    high = np.maximum(norm(c1), norm(c1 + line)) + rest
    second = np.maximum(norm(2 * c2), norm(2 * c2 + 6 * c3)) + 12 * norm(c4) + 20 * norm(c5)
    third = np.maximum(norm(6 * c3), norm(6 * c3 + 24 * c4)) + 60 * norm(c5)
    # A relative 1e-12 covers the rounding of these sums.
    up, down = 1.0 + 1e-12, 1.0 - 1e-12
    return (low * down / step, high * up / step, second * up / step**2,
            third * up / step**3)


def _window_max(values: np.ndarray, half: int) -> np.ndarray:
    """The largest of ``values[j - half .. j + half]`` (clipped to the array) per ``j``."""
    padded = np.concatenate([np.full(half, -np.inf), values, np.full(half, -np.inf)])
    return np.max(np.lib.stride_tricks.sliding_window_view(padded, 2 * half + 1), axis=-1)


def _window_min(values: np.ndarray, half: int) -> np.ndarray:
    """The least of ``values[j - half .. j + half]`` (clipped to the array) per ``j``."""
    return -_window_max(-values, half)


def _per_node(values: np.ndarray) -> np.ndarray:
    """Per node, the larger of the values of the (one or two) segments it bounds."""
    return np.concatenate([values[:1], np.maximum(values[:-1], values[1:]), values[-1:]])


class QuinticPath:
    """A curve ``s -> (P, P', P'')`` replaced on ``[0, horizon]`` by its quintic
    Hermite interpolant through ``(P, P', P'')`` at nodes ``step`` apart.

    The interpolation error is at most ``max|P^(6)| step^6 / 46080``: below
    1e-14 m for the paper's paths at a 10 ms step. Outside the horizon the
    exact curve is used.

    Attributes
    ----------
    nodes : ndarray (n + 1, m)
        The path at ``k * step`` [m], exact.
    low_speed, high_speed, high_acceleration, high_jerk : ndarray (n,)
        Per segment, bounds on ``|P'|`` [m/s] from below and above, on
        ``|P''|`` [m/s^2] and on ``|P'''|`` [m/s^3] from above.
    local_bounds : list
        Per segment ``j``, over segments ``j - 1 .. j + 1``: the lowest
        ``|P'|`` squared, the highest ``|P'|``, ``|P''|`` and ``|P'''|``.
    node_margin, node_margin_per_m : ndarray (n + 1,)
        Per node, ``A`` [m^2] and ``B`` [m]: on each segment it bounds,
        ``|P - a|^2`` is at least the least at the segment's ends less
        ``A + B D``, ``D`` the distance to ``a`` at the node.
    """

    def __init__(self, curve, horizon: float, step: float):
        self._curve = curve
        n = max(1, int(np.ceil(horizon / step)))
        self.step = float(step)
        self.horizon = n * self.step
        nodes = np.arange(n + 1) * self.step
        p, dp, ddp = curve(nodes)
        # The path at the nodes ``k * step``, exact: a grid for the contour search.
        self.nodes = np.ascontiguousarray(p)
        self._certificates = {}
        h = self.step
        p0, p1, d0, d1, a0, a1 = p[:-1], p[1:], dp[:-1] * h, dp[1:] * h, ddp[:-1] * h * h, ddp[1:] * h * h
        # Coefficients of p(u) = sum c_k u^k on u in [0, 1] matching value,
        # first and second derivative at both ends.
        c0, c1, c2 = p0, d0, 0.5 * a0
        c3 = 10 * (p1 - p0) - 6 * d0 - 4 * d1 - 1.5 * a0 + 0.5 * a1
        c4 = -15 * (p1 - p0) + 8 * d0 + 7 * d1 + 1.5 * a0 - a1
        c5 = 6 * (p1 - p0) - 3 * d0 - 3 * d1 - 0.5 * a0 + 0.5 * a1
        self._coeffs = np.stack([c0, c1, c2, c3, c4, c5], axis=1)  # (n, 6, m)
        # The same coefficients as Python floats, per segment and axis, for
        # one-point queries (numpy's per-call cost dominates at a rig's size).
        self._rows = np.swapaxes(self._coeffs, 1, 2).tolist()  # [n][m][6]
        # Per segment, each axis's c0..c5 then the multiples 2 c2, 3 c3, 4 c4,
        # 6 c3, 12 c4 its derivatives use (hpm.systems.path_search): the
        # floats the expressions give at run time, so results match to the bit.
        c = np.swapaxes(self._coeffs, 1, 2)  # (n, m, 6)
        self.rows = np.ascontiguousarray(np.concatenate(
            [c, 2 * c[..., 2:3], 3 * c[..., 3:4], 4 * c[..., 4:5], 6 * c[..., 3:4],
             12 * c[..., 4:5]], axis=2).reshape(len(c), 11 * c.shape[1]))
        bounds = _segment_bounds(self._coeffs, h)
        self.low_speed, self.high_speed, self.high_acceleration, self.high_jerk = bounds
        # Per segment j, over segments j - 1 .. j + 1: the lowest |P'| squared,
        # the highest |P'|, |P''| and |P'''| (for `_is_nearest_by_bounds`).
        low = np.maximum(_window_min(self.low_speed, 1), 0.0)
        self.local_bounds = np.ascontiguousarray(np.stack(
            [low * low, *(_window_max(b, 1) for b in bounds[1:])], axis=1))
        # Per node, the two terms of the bound between nodes: on a segment
        # |P - a|^2 >= (the least at its ends) - (V^2 + (D + V h) M) h^2 / 4,
        # V, M the segment's highest |P'|, |P''| and D the distance at an end.
        self.node_margin = _per_node(0.25 * h * h * self.high_speed
                                     * (self.high_speed + h * self.high_acceleration))
        self.node_margin_per_m = _per_node(0.25 * h * h * self.high_acceleration)

    def nearest_certificate(self, reach: float, basins=(0.05, 0.1, 0.2)) -> np.ndarray:
        """Per segment ``j``, a squared distance ``d2_max[j]`` [m^2]: a point at
        a squared distance below it from ``P(s)``, ``s`` in segment ``j`` a
        stationary point of the distance, has no nearer point of the path
        within ``reach`` [s] of ``s``; -1 where no basin gives one. Cached
        per ``reach``; see :func:`hpm.systems.path_search.certified_newton`.

        For a basin of ``B`` segments each side (one per entry of ``basins``
        [s]) with ``v``, ``V`` its lowest and highest ``|P'|``, ``M`` its
        highest ``|P''|`` and ``delta = (B + 1) step`` the farthest its points
        lie from ``s``:

        - the squared distance ``g`` is convex on the basin where
          ``g'' >= v^2 - (d + V delta) M > 0``, i.e. ``d < v^2 / M - V delta``,
          so ``s`` is its only minimum there;
        - beyond it every point of the path is at least ``chord`` from
          ``P(s)``, so at least ``chord - d >= d`` from the point when
          ``d <= chord / 2``; ``chord`` is the least distance between nodes of
          the two segments less their highest speeds times half a step.
        """
        key = float(reach)
        if key not in self._certificates:
            h, nodes = self.step, self.nodes
            segments = len(nodes) - 1
            far = int(np.ceil(reach / h)) + 1
            near = sorted({max(1, int(np.ceil(b / h))) for b in basins})
            speed = _per_node(self.high_speed)
            chords = {b: np.full(segments + 1, np.inf) for b in near}
            for offset in range(near[0], min(far + 1, segments) + 1):
                gap = (np.linalg.norm(nodes[offset:] - nodes[:-offset], axis=1)
                       - 0.5 * h * (speed[offset:] + speed[:-offset]))
                for b in near:
                    if offset >= b:
                        np.minimum(chords[b][:-offset], gap, out=chords[b][:-offset])
                        np.minimum(chords[b][offset:], gap, out=chords[b][offset:])
            best = np.full(segments, -np.inf)
            for b in near:
                low = _window_min(self.low_speed, b)
                curvature = _window_max(self.high_acceleration, b)
                with np.errstate(divide="ignore", invalid="ignore"):
                    convex = (np.where(curvature > 0.0, low * low / curvature, np.inf)
                              - _window_max(self.high_speed, b) * (b + 1) * h)
                convex = np.where(low > 0.0, convex, -np.inf)
                chord = np.minimum(chords[b][:-1], chords[b][1:])
                best = np.maximum(best, np.minimum(convex, 0.5 * chord))
            # Squared, 1e-9 below: rounding never decides.
            self._certificates[key] = np.where(best > 0.0, best * best * (1.0 - 1e-9), -1.0)
        return self._certificates[key]

    def _locate(self, s: float):
        """The segment of ``s`` in ``[0, horizon]`` and the local parameter ``u`` in it."""
        x = s / self.step
        k = min(int(x), len(self._rows) - 1)
        return k, x - k

    def at(self, s: float):
        """``(P, P', P'')`` at one parameter ``s``, as three tuples of floats."""
        if not 0.0 <= s <= self.horizon:
            return tuple(tuple(float(x) for x in v) for v in self._curve(s))
        k, u = self._locate(s)
        h1, h2 = 1.0 / self.step, 1.0 / (self.step * self.step)
        value, d1, d2 = [], [], []
        for c0, c1, c2, c3, c4, c5 in self._rows[k]:
            value.append(c0 + u * (c1 + u * (c2 + u * (c3 + u * (c4 + u * c5)))))
            d1.append((c1 + u * (2 * c2 + u * (3 * c3 + u * (4 * c4 + u * 5 * c5)))) * h1)
            d2.append((2 * c2 + u * (6 * c3 + u * (12 * c4 + u * 20 * c5))) * h2)
        return tuple(value), tuple(d1), tuple(d2)

    def certified_newton(self, point, s, s_low: float, s_high: float, tol: float,
                         certificate: np.ndarray, iterations: int = 30):
        """Safeguarded Newton on ``g'(s) = (P(s) - point) . P'(s) = 0`` from
        ``s`` (None: from the window's node nearest ``point``), the arithmetic
        of :meth:`at` and :func:`hpm.systems.contour._newton_one` operation for
        operation, then whether a certificate proves its point the nearest
        within ``[s_low, s_high]`` (the ``certificate`` of
        :meth:`nearest_certificate`, else the bounds between nodes):
        ``(s, converged, P(s), proof)`` in one compiled call, ``proof`` 0
        when not proved, 1 by the certificate, 2 by the bounds
        (:func:`hpm.systems.path_search.certified_newton`,
        :func:`~hpm.systems.path_search.certified_search`), or None when the
        interval leaves ``[0, horizon]``."""
        if s_low < 0.0 or s_high > self.horizon:
            return None
        arrays = (self.rows, self.step, certificate, self.local_bounds, self.nodes,
                  self.node_margin, self.node_margin_per_m, np.asarray(point, float))
        if s is None:
            found = path_search.certified_search(*arrays, s_low, s_high, tol, iterations)
        else:
            found = path_search.certified_newton(*arrays, s, s_low, s_high, tol, iterations)
        s, converged, value, proof = found
        return s, converged, tuple(value.tolist()), proof

    def __call__(self, s):
        s = np.asarray(s, float)
        inside = (s >= 0.0) & (s <= self.horizon)
        if not np.all(inside):
            if s.ndim == 0:
                return self._curve(s)
            out = [np.empty(s.shape + (self.nodes.shape[1],)) for _ in range(3)]
            for target, exact in zip(out, self._curve(s[~inside])):
                target[~inside] = exact
            for target, approx in zip(out, self(s[inside])):
                target[inside] = approx
            return tuple(out)
        x = s / self.step
        k = np.minimum(x.astype(int), len(self._coeffs) - 1)
        u = (x - k)[..., None]
        c = self._coeffs[k]
        value = c[..., 0, :] + u * (c[..., 1, :] + u * (c[..., 2, :] + u * (
            c[..., 3, :] + u * (c[..., 4, :] + u * c[..., 5, :]))))
        d1 = c[..., 1, :] + u * (2 * c[..., 2, :] + u * (3 * c[..., 3, :] + u * (
            4 * c[..., 4, :] + u * 5 * c[..., 5, :])))
        d2 = 2 * c[..., 2, :] + u * (6 * c[..., 3, :] + u * (12 * c[..., 4, :] + u * 20 * c[..., 5, :]))
        return value, d1 / self.step, d2 / self.step**2
