"""Exact kinematics of the 3-DOF platform (the paper's Section 2, eqs. 5-18).

``q = (z [m], alpha [rad], beta [rad])``, orientation ``R = R_y(beta) R_x(alpha)``
(eq. 5). Every function broadcasts over leading axes: ``q`` may be ``(3,)`` or
``(..., 3)``; results gain the same leading axes.
"""

from __future__ import annotations

import math

import numpy as np

from .errors import KinematicsError
from .parameters import Geometry

__all__ = [
    "KinematicsError",
    "rotation",
    "platform_points",
    "base_points",
    "angular_velocity",
    "angular_acceleration",
    "leg_vectors",
    "inverse_kinematics",
    "jacobian",
    "length_rates",
    "joint_accelerations",
    "length_accelerations",
    "link_motion",
    "forward_kinematics",
    "workspace_margins",
]


_POINTS: dict = {}


def platform_points(geometry: Geometry) -> np.ndarray:
    """Joint points on the platform in the platform frame, eq. 5a: ``(3 legs, 3)``."""
    key = (geometry.radius_m, *geometry.joint_angles_rad)
    points = _POINTS.get(key)
    if points is None:
        th = np.asarray(geometry.joint_angles_rad, dtype=float)
        r = geometry.radius_m
        points = np.stack([r * np.cos(th), r * np.sin(th), np.zeros(3)], axis=-1)
        points.setflags(write=False)
        if len(_POINTS) > 64:
            _POINTS.clear()
        _POINTS[key] = points
    return points


def base_points(geometry: Geometry) -> np.ndarray:
    """Joint points on the base in world, eq. 5b: same radius as the platform."""
    return platform_points(geometry)


def rotation(alpha, beta) -> np.ndarray:
    """``R_y(beta) R_x(alpha)`` (eq. 5), shape ``(..., 3, 3)``."""
    ca, sa, cb, sb = np.cos(alpha), np.sin(alpha), np.cos(beta), np.sin(beta)
    zero = np.zeros_like(ca)
    return np.stack([
        np.stack([cb, sb * sa, sb * ca], axis=-1),
        np.stack([zero, ca, -sa], axis=-1),
        np.stack([-sb, cb * sa, cb * ca], axis=-1),
    ], axis=-2)


def _split(q):
    q = np.asarray(q, dtype=float)
    return q, q[..., 0], q[..., 1], q[..., 2]


def angular_velocity(q, q_dot) -> np.ndarray:
    """Exact world angular velocity of ``R_y(beta) R_x(alpha)``.

    ``omega = beta_dot e_y + R_y(beta) alpha_dot e_x
    = [alpha_dot cos(beta), beta_dot, -alpha_dot sin(beta)]``; the paper's
    ``[alpha_dot, beta_dot, 0]`` is its small-``beta`` approximation.
    """
    _, _, _, beta = _split(q)
    q_dot = np.asarray(q_dot, dtype=float)
    ad, bd = q_dot[..., 1], q_dot[..., 2]
    return np.stack([ad * np.cos(beta), bd, -ad * np.sin(beta)], axis=-1)


def angular_acceleration(q, q_dot, q_ddot) -> np.ndarray:
    """Time derivative of :func:`angular_velocity`."""
    _, _, _, beta = _split(q)
    q_dot, q_ddot = np.asarray(q_dot, float), np.asarray(q_ddot, float)
    ad, bd = q_dot[..., 1], q_dot[..., 2]
    add, bdd = q_ddot[..., 1], q_ddot[..., 2]
    cb, sb = np.cos(beta), np.sin(beta)
    return np.stack([add * cb - ad * bd * sb, bdd, -add * sb - ad * bd * cb], axis=-1)


def leg_vectors(q, geometry: Geometry):
    """Platform joint offsets and leg vectors (eqs. 6-7).

    Returns ``(p, L)``: ``p[..., i, :] = R P_a_i`` (world, from the platform
    centre) and ``L[..., i, :] = W_a_i - W_b_i``.
    """
    q, z, alpha, beta = _split(q)
    rot = rotation(alpha, beta)
    p = np.einsum("...jk,ik->...ij", rot, platform_points(geometry))
    centre = np.stack([np.zeros_like(z), np.zeros_like(z), z], axis=-1)
    legs = centre[..., None, :] + p - base_points(geometry)
    return p, legs


def inverse_kinematics(q, geometry: Geometry) -> np.ndarray:
    """Cylinder lengths ``l_i = |W_a_i - W_b_i|`` (eq. 7), shape ``(..., 3)``."""
    _, legs = leg_vectors(q, geometry)
    return np.linalg.norm(legs, axis=-1)


def _axes(q):
    """World directions of the generalised speeds: dz moves e_z, d alpha turns
    about R_y(beta) e_x, d beta about e_y."""
    _, z, _, beta = _split(q)
    zero, one = np.zeros_like(z), np.ones_like(z)
    e_alpha = np.stack([np.cos(beta), zero, -np.sin(beta)], axis=-1)
    e_beta = np.stack([zero, one, zero], axis=-1)
    return e_alpha, e_beta


def jacobian(q, geometry: Geometry) -> np.ndarray:
    """``J[..., i, j] = d l_i / d q_j`` so that ``l_dot = J q_dot`` (eqs. 8-9, 16)."""
    p, legs = leg_vectors(q, geometry)
    n = legs / np.linalg.norm(legs, axis=-1, keepdims=True)
    e_alpha, e_beta = _axes(q)
    col_z = n[..., 2]
    col_a = np.einsum("...ik,...ik->...i", n, np.cross(e_alpha[..., None, :], p))
    col_b = np.einsum("...ik,...ik->...i", n, np.cross(e_beta[..., None, :], p))
    return np.stack([col_z, col_a, col_b], axis=-1)


def _joint_velocities(q, q_dot, p):
    q_dot = np.asarray(q_dot, float)
    omega = angular_velocity(q, q_dot)
    v_centre = np.zeros_like(omega)
    v_centre[..., 2] = q_dot[..., 0]
    return v_centre[..., None, :] + np.cross(omega[..., None, :], p), omega


def length_rates(q, q_dot, geometry: Geometry) -> np.ndarray:
    """``l_dot_i = a_dot_i . n_i`` with the exact angular velocity (eqs. 8-9)."""
    p, legs = leg_vectors(q, geometry)
    n = legs / np.linalg.norm(legs, axis=-1, keepdims=True)
    a_dot, _ = _joint_velocities(q, q_dot, p)
    return np.einsum("...ik,...ik->...i", a_dot, n)


def joint_accelerations(q, q_dot, q_ddot, geometry: Geometry):
    """World velocity and acceleration of each platform joint point ``W_a_i``."""
    p, _ = leg_vectors(q, geometry)
    a_dot, omega = _joint_velocities(q, q_dot, p)
    omega_dot = angular_acceleration(q, q_dot, q_ddot)
    a_centre = np.zeros_like(omega)
    a_centre[..., 2] = np.asarray(q_ddot, float)[..., 0]
    w = omega[..., None, :]
    a_ddot = (a_centre[..., None, :] + np.cross(omega_dot[..., None, :], p)
              + np.cross(w, np.cross(w, p)))
    return a_dot, a_ddot


def link_motion(q, q_dot, q_ddot, geometry: Geometry):
    """Lengths, rates and accelerations ``(l, l_dot, l_ddot)`` in one pass."""
    p, legs = leg_vectors(q, geometry)
    lengths = np.linalg.norm(legs, axis=-1)
    n = legs / lengths[..., None]
    a_dot, omega = _joint_velocities(q, q_dot, p)
    omega_dot = angular_acceleration(q, q_dot, q_ddot)
    w = omega[..., None, :]
    a_ddot = np.cross(omega_dot[..., None, :], p) + np.cross(w, np.cross(w, p))
    a_ddot[..., 2] += np.asarray(q_ddot, float)[..., 0, None]
    l_dot = np.einsum("...ik,...ik->...i", a_dot, n)
    l_ddot = (np.einsum("...ik,...ik->...i", a_ddot, n)
              + (np.einsum("...ik,...ik->...i", a_dot, a_dot) - l_dot**2) / lengths)
    return lengths, l_dot, l_ddot


def length_accelerations(q, q_dot, q_ddot, geometry: Geometry) -> np.ndarray:
    """``l_ddot_i = n_i . a_ddot_i + (|a_dot_i|^2 - l_dot_i^2) / l_i`` (eq. 11).

    The second term is ``l_i |omega_i|^2`` for the leg's swing rate
    ``omega_i = n_i x a_dot_i / l_i`` (eq. 12).
    """
    _, legs = leg_vectors(q, geometry)
    lengths = np.linalg.norm(legs, axis=-1)
    n = legs / lengths[..., None]
    a_dot, a_ddot = joint_accelerations(q, q_dot, q_ddot, geometry)
    l_dot = np.einsum("...ik,...ik->...i", a_dot, n)
    return (np.einsum("...ik,...ik->...i", a_ddot, n)
            + (np.einsum("...ik,...ik->...i", a_dot, a_dot) - l_dot**2) / lengths)


def _lengths_and_jacobian(q, geometry: Geometry):
    """:func:`inverse_kinematics` and :func:`jacobian` at one pose, in Python
    floats: ``(lengths [3], J [3][3])``. Newton's per-iteration cost on a
    3-vector is numpy's call overhead, so forward kinematics uses this."""
    z, alpha, beta = (float(x) for x in q)
    ca, sa, cb, sb = math.cos(alpha), math.sin(alpha), math.cos(beta), math.sin(beta)
    lengths, jac = [], []
    for px, py, _ in platform_points(geometry).tolist():
        # p = R P with P_z = 0; the base point equals P (same radius, eq. 5b).
        p0, p1, p2 = cb * px + sb * sa * py, ca * py, -sb * px + cb * sa * py
        l0, l1, l2 = p0 - px, p1 - py, p2 + z
        length = math.sqrt(l0 * l0 + l1 * l1 + l2 * l2)
        n0, n1, n2 = l0 / length, l1 / length, l2 / length
        # n . (e_alpha x p) with e_alpha = (cb, 0, -sb); n . (e_y x p).
        col_a = n0 * (sb * p1) + n1 * (-sb * p0 - cb * p2) + n2 * (cb * p1)
        col_b = n0 * p2 - n2 * p0
        lengths.append(length)
        jac.append((n2, col_a, col_b))
    return lengths, jac


def _solve3(a, b):
    """``a x = b`` for 3x3 ``a`` by Cramer's rule; None when singular."""
    (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = a
    c0, c1, c2 = a11 * a22 - a12 * a21, a12 * a20 - a10 * a22, a10 * a21 - a11 * a20
    det = a00 * c0 + a01 * c1 + a02 * c2
    if det == 0.0 or not math.isfinite(det):
        return None
    b0, b1, b2 = b
    x0 = (b0 * c0 + a01 * (b2 * a12 - b1 * a22) + a02 * (b1 * a21 - b2 * a11)) / det
    x1 = (a00 * (b1 * a22 - b2 * a12) + b0 * c1 + a02 * (b2 * a10 - b1 * a20)) / det
    x2 = (a00 * (b2 * a11 - b1 * a21) + a01 * (b1 * a20 - b2 * a10) + b0 * c2) / det
    return x0, x1, x2


def forward_kinematics(lengths, geometry: Geometry, q_guess=None, *, tol: float = 1e-12,
                       max_iterations: int = 50) -> np.ndarray:
    """Pose from three cylinder lengths by Newton-Raphson (eqs. 17-18).

    ``q <- q - J(q)^-1 (l(q) - l_measured)``, from ``q_guess`` (the previous
    solution when tracking; default level at the mean length). Converges when
    ``max |l(q) - lengths| <= tol`` [m], else raises :class:`KinematicsError`
    naming the lengths and the residual.
    """
    target = [float(x) for x in np.asarray(lengths, dtype=float).reshape(3)]
    q = ([sum(target) / 3.0, 0.0, 0.0] if q_guess is None
         else [float(x) for x in np.asarray(q_guess, dtype=float).reshape(3)])

    def residual_at(pose):
        lengths_at, jac = _lengths_and_jacobian(pose, geometry)
        return [a - b for a, b in zip(lengths_at, target)], jac

    def norm(r):
        return math.sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2])

    def worst(r):
        # nan compares false, so max() alone could pass it as converged.
        return max(abs(x) for x in r) if all(math.isfinite(x) for x in r) else math.inf

    residual, jac = residual_at(q)
    for _ in range(max_iterations):
        if worst(residual) <= tol:
            return np.array(q)
        step = _solve3(jac, residual)
        if step is None:
            break
        # Backtrack so a far guess cannot jump to another assembly mode.
        scale = 1.0
        while scale > 1e-3:
            trial = [a - scale * b for a, b in zip(q, step)]
            trial_residual, trial_jac = residual_at(trial)
            if norm(trial_residual) < norm(residual) or scale <= 2e-3:
                break
            scale *= 0.5
        q, residual, jac = trial, trial_residual, trial_jac
        if not all(math.isfinite(x) for x in q):
            break
    if worst(residual) <= tol:
        return np.array(q)
    raise KinematicsError(
        f"forward kinematics did not converge for lengths {np.round(target, 6).tolist()} m: "
        f"residual max |l(q) - l| = {max(abs(x) for x in residual):.3e} m after {max_iterations} "
        f"iterations (tolerance {tol:.1e} m); the lengths may be unreachable")


def workspace_margins(q, geometry: Geometry) -> dict[str, np.ndarray]:
    """Distances to the workspace boundary at poses ``q``.

    ``stroke_low``/``stroke_high`` [m] per cylinder (negative = outside the
    stroke) and ``det_jacobian`` (its sign is the assembly mode; near 0 = singular).
    """
    lengths = inverse_kinematics(q, geometry)
    return {
        "lengths": lengths,
        "stroke_low": lengths - geometry.min_length_m,
        "stroke_high": geometry.max_length_m - lengths,
        "det_jacobian": np.linalg.det(jacobian(q, geometry)),
    }
