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
    """The desired motion ``(q, q_dot, q_ddot)`` (9 columns) of ``trajectory``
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
        # Per-row Python lists: a block compares its input to the row it
        # expects with one list comparison, no numpy call per sample.
        self.rows = self.motions.tolist()

    def __len__(self) -> int:
        return len(self.times)

    def row_at(self, time: float) -> int | None:
        """The row of the latest sample instant at or before ``time``, or
        None past the horizon."""
        k = sample_index(time, self.period)
        return k if 0 <= k < len(self.rows) else None


def _sliding(reduce, values: np.ndarray, size: int) -> np.ndarray:
    """``reduce`` over a window of ``size`` samples centred on each sample,
    the ends padded with the end values."""
    half = size // 2
    padded = np.concatenate([np.full(half, values[0]), values, np.full(half, values[-1])])
    return reduce(np.lib.stride_tricks.sliding_window_view(padded, 2 * half + 1), axis=-1)


class QuinticPath:
    """A curve ``s -> (P, P', P'')`` replaced on ``[0, horizon]`` by its quintic
    Hermite interpolant through ``(P, P', P'')`` at nodes ``step`` apart.

    The interpolation error is at most ``max|P^(6)| step^6 / 46080``: below
    1e-14 m for the paper's paths at a 10 ms step. Outside the horizon the
    exact curve is used.
    """

    def __init__(self, curve, horizon: float, step: float):
        self._curve = curve
        n = max(1, int(np.ceil(horizon / step)))
        self.step = float(step)
        self.horizon = n * self.step
        nodes = np.arange(n + 1) * self.step
        p, dp, ddp = curve(nodes)
        # The path at the nodes ``k * step``, exact: a grid for the contour
        # search, with its speed and acceleration there for the certificate.
        self.nodes = np.ascontiguousarray(p)
        self._speeds = np.linalg.norm(dp, axis=-1)
        self._accelerations = np.linalg.norm(ddp, axis=-1)
        self._certificates = {}
        h = self.step
        p0, p1, d0, d1, a0, a1 = p[:-1], p[1:], dp[:-1] * h, dp[1:] * h, ddp[:-1] * h * h, ddp[1:] * h * h
        # Coefficients of p(u) = sum c_k u^k on u in [0, 1] matching value,
        # first and second derivative at both ends.
        c0, c1, c2 = p0, d0, 0.5 * a0
        c3 = 10 * (p1 - p0) - 6 * d0 - 4 * d1 - 1.5 * a0 + 0.5 * a1
        c4 = -15 * (p1 - p0) + 8 * d0 + 7 * d1 + 1.5 * a0 - a1
        c5 = 6 * (p1 - p0) - 3 * d0 - 3 * d1 - 0.5 * a0 + 0.5 * a1
        self._coeffs = np.stack([c0, c1, c2, c3, c4, c5], axis=1)  # (n, 6, 3)
        # The same coefficients as Python floats, per segment and axis, for
        # one-point queries (numpy's per-call cost dominates at size 3).
        self._rows = np.swapaxes(self._coeffs, 1, 2).tolist()  # [n][3][6]
        # Flat per segment, axes in turn, for the Newton loop of `newton`.
        self._flat = [tuple(c for axis in row for c in axis) for row in self._rows]

    def nearest_certificate(self, reach: float, basin: float):
        """Per node ``k``, as lists: ``chord[k]``, a lower bound on
        ``|P(s') - P(s)|`` for ``s`` within half a step of node ``k`` and
        ``basin < |s' - s| <= reach``; ``speed[k]`` and ``curvature[k]``,
        bounds on ``|P'|`` from below and ``|P''|`` from above within
        ``basin`` of it; ``local_speed[k]``, the largest ``|P'|`` within
        ``reach``. Cached per ``(reach, basin)``; see
        :func:`hpm.systems.contour._is_nearest_by_certificate`."""
        key = (float(reach), float(basin))
        if key not in self._certificates:
            h, nodes = self.step, self.nodes
            n = len(nodes)
            near, far = int(np.ceil(basin / h)) - 1, int(np.ceil(reach / h)) + 1
            chord = np.full(n, np.inf)
            for offset in range(max(near, 1), min(far, n - 1) + 1):
                d = np.linalg.norm(nodes[offset:] - nodes[:-offset], axis=1)
                chord[:-offset] = np.minimum(chord[:-offset], d)
                chord[offset:] = np.minimum(chord[offset:], d)
            # Between nodes P moves at most the local speed times h, |P'| drops
            # by at most |P''| h; the curvature bound carries a 1.5 margin.
            size = 2 * (int(np.ceil(basin / h)) + 1) + 1
            local_speed = _sliding(np.max, self._speeds, 2 * far + 1)
            chord = chord - 2.0 * local_speed * h
            speed = (_sliding(np.min, self._speeds, size)
                     - _sliding(np.max, self._accelerations, size) * h)
            curvature = _sliding(np.max, self._accelerations, size) * 1.5
            self._certificates[key] = (chord.tolist(), speed.tolist(), curvature.tolist(),
                                       local_speed.tolist())
        return self._certificates[key]

    def at(self, s: float):
        """``(P, P', P'')`` at one parameter ``s``, as three 3-tuples of floats."""
        if not 0.0 <= s <= self.horizon:
            return tuple(tuple(float(x) for x in v) for v in self._curve(s))
        x = s / self.step
        k = min(int(x), len(self._rows) - 1)
        u = x - k
        h1, h2 = 1.0 / self.step, 1.0 / (self.step * self.step)
        value, d1, d2 = [], [], []
        for c0, c1, c2, c3, c4, c5 in self._rows[k]:
            value.append(c0 + u * (c1 + u * (c2 + u * (c3 + u * (c4 + u * c5)))))
            d1.append((c1 + u * (2 * c2 + u * (3 * c3 + u * (4 * c4 + u * 5 * c5)))) * h1)
            d2.append((2 * c2 + u * (6 * c3 + u * (12 * c4 + u * 20 * c5))) * h2)
        return tuple(value), tuple(d1), tuple(d2)

    def newton(self, point, s: float, s_low: float, s_high: float, tol: float,
               iterations: int = 30):
        """Safeguarded Newton on ``g'(s) = (P(s) - point) . P'(s) = 0`` within
        ``[s_low, s_high]``, all on Python floats: ``(s, converged, P(s))``.

        The arithmetic is that of :meth:`at` and :func:`hpm.systems.contour._newton_one`,
        operation for operation (the same result to the bit), written out in
        one function: this runs once per controller sample, right after a
        plant step has left the caches cold, where each call and tuple costs."""
        if s_low < 0.0 or s_high > self.horizon:
            return None
        a0, a1, a2 = point
        step, rows, last = self.step, self._flat, len(self._flat) - 1
        h1, h2 = 1.0 / step, 1.0 / (step * step)
        s = min(max(s, s_low), s_high)
        converged = False
        for _ in range(iterations):
            x = s / step
            k = min(int(x), last)
            u = x - k
            (b0, b1, b2, b3, b4, b5, c0, c1, c2, c3, c4, c5,
             e0, e1, e2, e3, e4, e5) = rows[k]
            p0 = b0 + u * (b1 + u * (b2 + u * (b3 + u * (b4 + u * b5))))
            p1 = c0 + u * (c1 + u * (c2 + u * (c3 + u * (c4 + u * c5))))
            p2 = e0 + u * (e1 + u * (e2 + u * (e3 + u * (e4 + u * e5))))
            d0 = (b1 + u * (2 * b2 + u * (3 * b3 + u * (4 * b4 + u * 5 * b5)))) * h1
            d1 = (c1 + u * (2 * c2 + u * (3 * c3 + u * (4 * c4 + u * 5 * c5)))) * h1
            d2 = (e1 + u * (2 * e2 + u * (3 * e3 + u * (4 * e4 + u * 5 * e5)))) * h1
            f0 = (2 * b2 + u * (6 * b3 + u * (12 * b4 + u * 20 * b5))) * h2
            f1 = (2 * c2 + u * (6 * c3 + u * (12 * c4 + u * 20 * c5))) * h2
            f2 = (2 * e2 + u * (6 * e3 + u * (12 * e4 + u * 20 * e5))) * h2
            r0, r1, r2 = p0 - a0, p1 - a1, p2 - a2
            g2 = d0 * d0 + d1 * d1 + d2 * d2 + r0 * f0 + r1 * f1 + r2 * f2
            if g2 <= 0.0:
                break
            s_new = min(max(s - (r0 * d0 + r1 * d1 + r2 * d2) / g2, s_low), s_high)
            if abs(s_new - s) <= tol * max(1.0, abs(s)):
                s, converged = s_new, True
                break
            s = s_new
        return s, converged, self.value(s)

    def value(self, s: float):
        """``P(s)`` alone as a 3-tuple of floats (as :meth:`at`, to the bit)."""
        if not 0.0 <= s <= self.horizon:
            return self.at(s)[0]
        x = s / self.step
        k = min(int(x), len(self._flat) - 1)
        u = x - k
        (b0, b1, b2, b3, b4, b5, c0, c1, c2, c3, c4, c5, e0, e1, e2, e3, e4, e5) = self._flat[k]
        return (b0 + u * (b1 + u * (b2 + u * (b3 + u * (b4 + u * b5)))),
                c0 + u * (c1 + u * (c2 + u * (c3 + u * (c4 + u * c5)))),
                e0 + u * (e1 + u * (e2 + u * (e3 + u * (e4 + u * e5)))))

    def __call__(self, s):
        s = np.asarray(s, float)
        inside = (s >= 0.0) & (s <= self.horizon)
        if not np.all(inside):
            if s.ndim == 0:
                return self._curve(s)
            out = [np.empty(s.shape + (3,)) for _ in range(3)]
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
