"""The per-sample contour search on a tabulated path, compiled.

The contour error block runs this once per controller sample, right after a
plant step, where each Python operation costs several times its cost in a
warm loop; compiled (numba), Newton's iterations and the certificates cost
about what one call into Drake does. The arithmetic is that of the Python
expressions it replaced operation for operation (no fused or reordered
floating point), so a run gives the same numbers to the bit.

A path is the arrays of :class:`hpm.systems.tables.QuinticPath`: ``rows``
(n, 11 m) for a path in m dimensions (a rig's legs), per segment and axis the
quintic's ``c0 .. c5`` on ``u`` in [0, 1] and the multiples ``2 c2, 3 c3,
4 c4, 6 c3, 12 c4`` its derivatives use; ``local_bounds`` (n, 4), ``nodes``
(n + 1, m) and the node margins, as described there.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["newton", "value", "first_derivative", "second_derivative", "nearest_by_bounds",
           "certified_newton", "nearest_node", "certified_search", "warm"]

_CACHE = True  # compiled once per machine, then loaded from __pycache__


@njit(cache=_CACHE)
def _segment(rows, step, s):
    """The row of the segment holding ``s`` and the local parameter ``u``."""
    x = s / step
    k = int(x)
    if k > rows.shape[0] - 1:
        k = rows.shape[0] - 1
    return rows[k], x - k


# One axis of a row, its coefficients from ``b`` (0, 11 or 22) on: the
# quintic, and its first and second derivatives in ``u`` (times 1 / step and
# 1 / step^2 they are P' and P'').
@njit(cache=_CACHE)
def _p(r, b, u):
    return r[b] + u * (r[b + 1] + u * (r[b + 2] + u * (r[b + 3] + u * (r[b + 4] + u * r[b + 5]))))


@njit(cache=_CACHE)
def _dp(r, b, u):
    return r[b + 1] + u * (r[b + 6] + u * (r[b + 7] + u * (r[b + 8] + (u * 5) * r[b + 5])))


@njit(cache=_CACHE)
def _ddp(r, b, u):
    return r[b + 6] + u * (r[b + 9] + u * (r[b + 10] + (u * 20) * r[b + 5]))


# A row holds each axis's 11 numbers one after the other: axis ``i``'s from
# ``11 i``. ``a`` is the point (one number per axis); the sums run over the
# axes in order, each from its first term, as the unrolled expressions of
# three axes did, so the floats are the same.
@njit(cache=_CACHE)
def value(rows, step, s):
    """``P(s)`` for ``s`` in ``[0, horizon]``."""
    r, u = _segment(rows, step, s)
    out = np.empty(rows.shape[1] // 11)
    for i in range(out.shape[0]):
        out[i] = _p(r, 11 * i, u)
    return out


@njit(cache=_CACHE)
def first_derivative(rows, step, s):
    """``P'(s)`` for ``s`` in ``[0, horizon]``."""
    r, u = _segment(rows, step, s)
    h1 = 1.0 / step
    out = np.empty(rows.shape[1] // 11)
    for i in range(out.shape[0]):
        out[i] = _dp(r, 11 * i, u) * h1
    return out


@njit(cache=_CACHE)
def second_derivative(rows, step, s):
    """``P''(s)`` for ``s`` in ``[0, horizon]``."""
    r, u = _segment(rows, step, s)
    h2 = 1.0 / (step * step)
    out = np.empty(rows.shape[1] // 11)
    for i in range(out.shape[0]):
        out[i] = _ddp(r, 11 * i, u) * h2
    return out


@njit(cache=_CACHE)
def _offset_dot(v, a, w):
    """``(v - a) . w``, summed over the axes in order."""
    total = (v[0] - a[0]) * w[0]
    for i in range(1, v.shape[0]):
        total += (v[i] - a[i]) * w[i]
    return total


@njit(cache=_CACHE)
def _squared_offset(v, a):
    """``|v - a|^2``, summed over the axes in order."""
    o = v[0] - a[0]
    total = o * o
    for i in range(1, v.shape[0]):
        o = v[i] - a[i]
        total += o * o
    return total


@njit(cache=_CACHE)
def newton(rows, step, a, s, s_low, s_high, tol, iterations):
    """Safeguarded Newton on ``g'(s) = (P(s) - a) . P'(s) = 0`` within
    ``[s_low, s_high]`` (inside ``[0, horizon]``): ``(s, converged)``. Stops
    without convergence where ``g''`` is not positive."""
    h1, h2 = 1.0 / step, 1.0 / (step * step)
    n = a.shape[0]
    if s < s_low:
        s = s_low
    if s > s_high:
        s = s_high
    for _ in range(iterations):
        r, u = _segment(rows, step, s)
        # |P'|^2 + (P - a) . P'', summed left to right as written, then (P - a) . P'.
        d = _dp(r, 0, u) * h1
        g2 = d * d
        for i in range(1, n):
            d = _dp(r, 11 * i, u) * h1
            g2 += d * d
        for i in range(n):
            g2 += (_p(r, 11 * i, u) - a[i]) * (_ddp(r, 11 * i, u) * h2)
        if g2 <= 0.0:
            return s, False
        g1 = (_p(r, 0, u) - a[0]) * (_dp(r, 0, u) * h1)
        for i in range(1, n):
            g1 += (_p(r, 11 * i, u) - a[i]) * (_dp(r, 11 * i, u) * h1)
        s_new = s - g1 / g2
        if s_new < s_low:
            s_new = s_low
        if s_new > s_high:
            s_new = s_high
        # tol * max(1.0, abs(s)), s >= 0 here.
        if abs(s_new - s) <= tol * (s if s > 1.0 else 1.0):
            return s_new, True
        s = s_new
    return s, False


@njit(cache=_CACHE)
def nearest_by_bounds(rows, step, local_bounds, nodes, node_margin, node_margin_per_m,
                      a, s, v, d_s, s_low, s_high):
    """:func:`hpm.systems.contour._is_nearest_by_bounds` for a window inside
    ``[0, horizon]``."""
    segments = local_bounds.shape[0]
    h = step
    j = int(s / h)
    if j >= segments:
        j = segments - 1
    low2, speed, acceleration, jerk = (local_bounds[j, 0], local_bounds[j, 1],
                                       local_bounds[j, 2], local_bounds[j, 3])
    curving = _offset_dot(v, a, second_derivative(rows, step, s))
    if low2 + curving - 2.0 * h * (math.sqrt(d_s) * jerk + speed * acceleration) <= 0.0:
        return False
    first = int(s_low / h)
    last = min(math.ceil(s_high / h), segments)
    # The nodes of the segments outside j - 1 .. j + 1, with a margin so
    # that rounding never decides.
    limit = d_s * (1.0 + 1e-9) + 1e-20
    for i in range(first, last + 1):
        if j <= i <= j + 1:
            continue
        squared = _squared_offset(nodes[i], a)
        bound = squared - node_margin[i] - node_margin_per_m[i] * math.sqrt(squared)
        if not bound > limit:
            return False
    return True


@njit(cache=_CACHE)
def certified_newton(rows, step, certificate, local_bounds, nodes, node_margin,
                     node_margin_per_m, a, s, s_low, s_high, tol, iterations):
    """Newton from ``s``, then whether its point is proved the nearest in
    ``[s_low, s_high]`` (inside ``[0, horizon]``): ``(s, converged, P(s),
    proof)``. Proved when converged inside the window, or at an end where
    the distance rises into it, and then ``proof`` is 1 below the
    ``certificate``'s squared distance for its segment, 2 by
    :func:`nearest_by_bounds`; 0 when not proved."""
    s, converged = newton(rows, step, a, s, s_low, s_high, tol, iterations)
    v = value(rows, step, s)
    if not converged:
        return s, False, v, 0
    if not s_low < s < s_high:
        if s != s_low and s != s_high:
            return s, True, v, 0
        slope = _offset_dot(v, a, first_derivative(rows, step, s))
        if not ((s != s_low or slope >= 0.0) and (s != s_high or slope <= 0.0)):
            return s, True, v, 0
    d_s = _squared_offset(v, a)
    k = int(s / step)
    if k >= certificate.shape[0]:
        k = certificate.shape[0] - 1
    if d_s < certificate[k]:
        return s, True, v, 1
    if nearest_by_bounds(rows, step, local_bounds, nodes, node_margin, node_margin_per_m,
                         a, s, v, d_s, s_low, s_high):
        return s, True, v, 2
    return s, True, v, 0


@njit(cache=_CACHE)
def nearest_node(nodes, step, a, s_low, s_high):
    """The parameter of the node nearest ``a`` among the nodes in
    ``[s_low, s_high]`` (``s_low`` when the window holds none): where Newton
    starts, in the basin of the window's nearest point but for a rare tie."""
    first = int(math.ceil(s_low / step))
    last = min(int(math.floor(s_high / step)), nodes.shape[0] - 1)
    best, s = math.inf, s_low
    for i in range(first, last + 1):
        squared = _squared_offset(nodes[i], a)
        if squared < best:
            best, s = squared, i * step
    return min(max(s, s_low), s_high)


@njit(cache=_CACHE)
def certified_search(rows, step, certificate, local_bounds, nodes, node_margin,
                     node_margin_per_m, a, s_low, s_high, tol, iterations):
    """:func:`certified_newton` started from :func:`nearest_node`."""
    s = nearest_node(nodes, step, a, s_low, s_high)
    return certified_newton(rows, step, certificate, local_bounds, nodes, node_margin,
                            node_margin_per_m, a, s, s_low, s_high, tol, iterations)


def warm() -> None:
    """Compile the kernels Python calls, or load them from the cache: a
    process that forks workers calls this first, so that they inherit the
    machine code instead of each paying numba's start (about 0.3 s)."""
    rows, certificate = np.zeros((2, 33)), np.zeros(2)
    local_bounds, nodes, margin = np.zeros((2, 4)), np.zeros((3, 3)), np.zeros(3)
    point = np.zeros(3)
    arrays = (rows, 0.01, certificate, local_bounds, nodes, margin, margin, point)
    certified_search(*arrays, 0.0, 0.02, 1e-10, 30)
    certified_newton(*arrays, 0.005, 0.0, 0.02, 1e-10, 30)
    nearest_by_bounds(rows, 0.01, local_bounds, nodes, margin, margin, point, 0.005,
                      np.zeros(3), 0.0, 0.0, 0.02)
