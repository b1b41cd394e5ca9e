"""Exact kinematics of any rig of N legs between a base and a platform (the
paper's Section 2, eqs. 5-18, for its support; the same construction for a
free platform).

A rig's :class:`Mechanism` (:func:`mechanism`) holds what the kinematics need:
the legs' joints, the support's coordinates and how they place the platform.
The paper's support leaves ``q = (z, alpha, beta)`` with ``R = R_y(beta)
R_x(alpha)`` (eq. 5); no support leaves a free platform, ``q = (x, y, z,
roll, pitch, yaw)`` with ``R = R_z(yaw) R_y(pitch) R_x(roll)``; ``q_dot`` is
the rate of those numbers (not the angular velocity). Leg ``i`` runs from its
base joint ``B_i`` (world) to its platform joint ``c + R P_i``.

Every function takes the mechanism (or the :class:`~hpm.plant.parameters.Rig`,
whose mechanism is built once and kept) and broadcasts over leading axes:
``q`` may be ``(k,)`` or ``(..., k)``; results gain the same leading axes.
"""

from __future__ import annotations

import math

import numpy as np

from .errors import KinematicsError
from .parameters import COORDINATES, Geometry, NoSupport, Rig, per_leg

__all__ = [
    "KinematicsError",
    "Mechanism",
    "ForwardSolution",
    "mechanism",
    "rotation",
    "rotation_rpy",
    "orientation",
    "platform_points",
    "base_points",
    "angular_velocity",
    "angular_acceleration",
    "leg_vectors",
    "inverse_kinematics",
    "jacobian",
    "scaled_jacobian",
    "condition_number",
    "length_rates",
    "joint_accelerations",
    "length_accelerations",
    "link_motion",
    "forward_kinematics",
    "solve_forward_kinematics",
    "workspace_margins",
    "singularity",
]


def _unit(v) -> np.ndarray:
    return np.asarray(v, float) / np.linalg.norm(v)


def _joint_frame(axis, leg) -> np.ndarray:
    """The universal joint's frame at the base: x its first axis, z the leg's
    home direction made perpendicular to it, y = z x x."""
    x = _unit(axis)
    z = _unit(leg - (leg @ x) * x)
    return np.stack([x, np.cross(z, x), z], axis=-1)


class Mechanism:
    """What the kinematics need of a rig: the legs' joints, their strokes and
    universal joints, the support's coordinates. Read-only; build it with
    :func:`mechanism`.

    Attributes: ``base`` (N, 3) [m, world], ``platform`` (N, 3) [m, platform
    frame], ``legs``, ``coordinates`` and ``units`` (names), ``home`` (the home
    pose), ``min_lengths``/``max_lengths`` (N,) [m], ``joint_frames`` (N, 3, 3)
    (each universal joint's frame in world; None when every one is the world's
    own axes, as on the paper's rig), ``radius`` [m] (the platform joints' mean
    distance from the platform frame's origin: the length the Jacobian's
    angular columns are scaled by), ``free`` (no support)."""

    def __init__(self, rig: Rig):
        geometry = rig.geometry
        self.geometry = geometry
        self.base = np.array(geometry.base_points(), float).reshape(-1, 3)
        self.platform = np.array(geometry.platform_points(), float).reshape(-1, 3)
        if isinstance(geometry, Geometry):  # the paper's: the same points (eq. 5b)
            self.base = self.platform
        self.legs = len(self.base)
        self.free = isinstance(rig.support, NoSupport)
        self.coordinates = tuple(n for n, _ in COORDINATES[type(rig.support)])
        self.units = tuple(u for _, u in COORDINATES[type(rig.support)])
        # (coordinate, world axis) of each translation; the angles follow them.
        self.translations = ((0, 0), (1, 1), (2, 2)) if self.free else ((0, 2),)
        self.home = np.array(rig.support.home_pose, float)
        self.min_lengths = np.array(per_leg(geometry.min_length_m, self.legs))
        self.max_lengths = np.array(per_leg(geometry.max_length_m, self.legs))
        self.radius = float(np.mean(np.linalg.norm(self.platform, axis=-1)))
        for array in (self.base, self.platform, self.home, self.min_lengths, self.max_lengths):
            array.setflags(write=False)
        self._frames = None

    @property
    def dof(self) -> int:
        return len(self.coordinates)

    def first_axes(self) -> np.ndarray:
        """Each universal joint's first axis in world (N, 3), unit: as the
        geometry gives them, else ``unit(e_z x n_home)``, world x where the
        home leg is vertical."""
        _, legs = leg_vectors(self.home, self)
        given = np.array(self.geometry.universal_axes, float).reshape(-1, 3)
        axes = []
        for i, leg in enumerate(legs):
            if len(given):
                axis = given[i]
            else:
                across = np.cross([0.0, 0.0, 1.0], leg)
                axis = across if np.linalg.norm(across) > 1e-9 * np.linalg.norm(leg) else \
                    np.array([1.0, 0.0, 0.0])
            axes.append(_unit(axis))
        return np.array(axes)

    @property
    def joint_frames(self):
        """Each universal joint's frame in world (N, 3, 3): x its first axis,
        z the home leg made perpendicular to it; None when every one is the
        world's axes (the paper's rig)."""
        if self._frames is None:
            _, legs = leg_vectors(self.home, self)
            frames = np.array([_joint_frame(a, leg) for a, leg in zip(self.first_axes(), legs)])
            identity = np.array_equal(frames, np.broadcast_to(np.eye(3), frames.shape))
            frames.setflags(write=False)
            self._frames = (None if identity else frames,)
        return self._frames[0]

    def translation_columns(self, q) -> np.ndarray:
        """The platform frame's origin ``c`` in world, ``(..., 3)``."""
        q = np.asarray(q, float)
        centre = np.zeros(q.shape[:-1] + (3,))
        for index, axis in self.translations:
            centre[..., axis] = q[..., index]
        return centre


_MECHANISMS: dict = {}


def mechanism(rig) -> Mechanism:
    """The :class:`Mechanism` of ``rig`` (a Rig, or a Mechanism as it is),
    built once per rig object and kept while the rig lives."""
    if isinstance(rig, Mechanism):
        return rig
    if not isinstance(rig, Rig):
        raise TypeError(f"kinematics need the rig (hpm.plant.parameters.Rig) or its "
                        f"Mechanism, not {type(rig).__name__}: the support decides the "
                        f"coordinates")
    key = id(rig)
    kept = _MECHANISMS.get(key)
    if kept is not None and kept[0] is rig:
        return kept[1]
    built = Mechanism(rig)
    if len(_MECHANISMS) > 64:
        _MECHANISMS.clear()
    _MECHANISMS[key] = (rig, built)
    return built


def platform_points(rig) -> np.ndarray:
    """Joint points on the platform in the platform frame, eq. 5a: ``(N, 3)``."""
    return mechanism(rig).platform


def base_points(rig) -> np.ndarray:
    """Joint points on the base in world, eq. 5b: ``(N, 3)``."""
    return mechanism(rig).base


def rotation(alpha, beta) -> np.ndarray:
    """``R_y(beta) R_x(alpha)`` (eq. 5), shape ``(..., 3, 3)``."""
    ca, sa, cb, sb = np.cos(alpha), np.sin(alpha), np.cos(beta), np.sin(beta)
    zero = np.zeros_like(ca)
    return np.stack([
        np.stack([cb, sb * sa, sb * ca], axis=-1),
        np.stack([zero, ca, -sa], axis=-1),
        np.stack([-sb, cb * sa, cb * ca], axis=-1),
    ], axis=-2)


def rotation_rpy(roll, pitch, yaw) -> np.ndarray:
    """``R_z(yaw) R_y(pitch) R_x(roll)``, shape ``(..., 3, 3)``."""
    cr, sr, cp, sp = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch)
    cy, sy = np.cos(yaw), np.sin(yaw)
    return np.stack([
        np.stack([cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr], axis=-1),
        np.stack([sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr], axis=-1),
        np.stack([-sp, cp * sr, cp * cr], axis=-1),
    ], axis=-2)


def orientation(q, rig) -> np.ndarray:
    """The platform's orientation ``R`` at ``q``, ``(..., 3, 3)``."""
    q = np.asarray(q, float)
    if mechanism(rig).free:
        return rotation_rpy(q[..., 3], q[..., 4], q[..., 5])
    return rotation(q[..., 1], q[..., 2])


def _axes(q, m: Mechanism):
    """World axes of the angular rates: ``omega = sum_j q_dot_j e_j`` over the
    angle coordinates. The paper's: d alpha turns about ``R_y(beta) e_x``, d
    beta about ``e_y``; a free platform's: d roll about ``R_z R_y e_x``, d
    pitch about ``R_z e_y``, d yaw about ``e_z``."""
    q = np.asarray(q, float)
    if m.free:
        pitch, yaw = q[..., 4], q[..., 5]
        cp, sp, cy, sy = np.cos(pitch), np.sin(pitch), np.cos(yaw), np.sin(yaw)
        zero, one = np.zeros_like(cp), np.ones_like(cp)
        return (np.stack([cy * cp, sy * cp, -sp], axis=-1), np.stack([-sy, cy, zero], axis=-1),
                np.stack([zero, zero, one], axis=-1))
    beta = q[..., 2]
    zero, one = np.zeros_like(beta), np.ones_like(beta)
    e_alpha = np.stack([np.cos(beta), zero, -np.sin(beta)], axis=-1)
    e_beta = np.stack([zero, one, zero], axis=-1)
    return e_alpha, e_beta


def angular_velocity(q, q_dot, rig) -> np.ndarray:
    """Exact world angular velocity of the platform.

    The paper's support: ``omega = beta_dot e_y + R_y(beta) alpha_dot e_x =
    [alpha_dot cos(beta), beta_dot, -alpha_dot sin(beta)]``; the paper's
    ``[alpha_dot, beta_dot, 0]`` is its small-``beta`` approximation.
    """
    m = mechanism(rig)
    q, q_dot = np.asarray(q, float), np.asarray(q_dot, float)
    if m.free:
        rates = q_dot[..., 3:]
        return sum(rates[..., j, None] * e for j, e in enumerate(_axes(q, m)))
    beta = q[..., 2]
    ad, bd = q_dot[..., 1], q_dot[..., 2]
    return np.stack([ad * np.cos(beta), bd, -ad * np.sin(beta)], axis=-1)


def angular_acceleration(q, q_dot, q_ddot, rig) -> np.ndarray:
    """Time derivative of :func:`angular_velocity`."""
    m = mechanism(rig)
    q, q_dot, q_ddot = (np.asarray(a, float) for a in (q, q_dot, q_ddot))
    if m.free:
        pitch, yaw = q[..., 4], q[..., 5]
        rd, pd, yd = q_dot[..., 3], q_dot[..., 4], q_dot[..., 5]
        cp, sp, cy, sy = np.cos(pitch), np.sin(pitch), np.cos(yaw), np.sin(yaw)
        zero = np.zeros_like(cp)
        e_roll_dot = np.stack([-sy * cp * yd - cy * sp * pd, cy * cp * yd - sy * sp * pd,
                               -cp * pd], axis=-1)
        e_pitch_dot = np.stack([-cy * yd, -sy * yd, zero], axis=-1)
        accels = q_ddot[..., 3:]
        return (sum(accels[..., j, None] * e for j, e in enumerate(_axes(q, m)))
                + rd[..., None] * e_roll_dot + pd[..., None] * e_pitch_dot)
    beta = q[..., 2]
    ad, bd = q_dot[..., 1], q_dot[..., 2]
    add, bdd = q_ddot[..., 1], q_ddot[..., 2]
    cb, sb = np.cos(beta), np.sin(beta)
    return np.stack([add * cb - ad * bd * sb, bdd, -add * sb - ad * bd * cb], axis=-1)


def leg_vectors(q, rig):
    """Platform joint offsets and leg vectors (eqs. 6-7).

    Returns ``(p, L)``: ``p[..., i, :] = R P_i`` (world, from the platform
    frame's origin) and ``L[..., i, :] = c + R P_i - B_i``.
    """
    m = mechanism(rig)
    q = np.asarray(q, float)
    p = np.einsum("...jk,ik->...ij", orientation(q, m), m.platform)
    legs = m.translation_columns(q)[..., None, :] + p - m.base
    return p, legs


def inverse_kinematics(q, rig) -> np.ndarray:
    """Leg lengths ``l_i = |c + R P_i - B_i|`` (eq. 7), shape ``(..., N)``."""
    _, legs = leg_vectors(q, rig)
    return np.linalg.norm(legs, axis=-1)


def jacobian(q, rig) -> np.ndarray:
    """``J[..., i, j] = d l_i / d q_j`` so that ``l_dot = J q_dot`` (eqs. 8-9, 16)."""
    m = mechanism(rig)
    p, legs = leg_vectors(q, m)
    n = legs / np.linalg.norm(legs, axis=-1, keepdims=True)
    columns = [n[..., axis] for _, axis in m.translations]
    columns += [np.einsum("...ik,...ik->...i", n, np.cross(e[..., None, :], p))
                for e in _axes(q, m)]
    return np.stack(columns, axis=-1)


def scaled_jacobian(q, rig) -> np.ndarray:
    """:func:`jacobian` with its angular columns divided by the mechanism's
    ``radius`` (the platform joints' mean radius): every column in m/m."""
    m = mechanism(rig)
    scale = np.ones(m.dof)
    scale[len(m.translations):] = 1.0 / m.radius
    return jacobian(q, m) * scale


def condition_number(q, rig) -> np.ndarray:
    """The condition number of :func:`scaled_jacobian` (inf where singular),
    ``(...)``: how near a singularity a pose is."""
    return np.linalg.cond(scaled_jacobian(q, rig))


def _joint_velocities(q, q_dot, p, m: Mechanism):
    q_dot = np.asarray(q_dot, float)
    omega = angular_velocity(q, q_dot, m)
    return m.translation_columns(q_dot)[..., None, :] + np.cross(omega[..., None, :], p), omega


def length_rates(q, q_dot, rig) -> np.ndarray:
    """``l_dot_i = a_dot_i . n_i`` with the exact angular velocity (eqs. 8-9)."""
    m = mechanism(rig)
    p, legs = leg_vectors(q, m)
    n = legs / np.linalg.norm(legs, axis=-1, keepdims=True)
    a_dot, _ = _joint_velocities(q, q_dot, p, m)
    return np.einsum("...ik,...ik->...i", a_dot, n)


def joint_accelerations(q, q_dot, q_ddot, rig):
    """World velocity and acceleration of each platform joint point."""
    m = mechanism(rig)
    p, _ = leg_vectors(q, m)
    a_dot, omega = _joint_velocities(q, q_dot, p, m)
    omega_dot = angular_acceleration(q, q_dot, q_ddot, m)
    w = omega[..., None, :]
    a_ddot = (m.translation_columns(q_ddot)[..., None, :] + np.cross(omega_dot[..., None, :], p)
              + np.cross(w, np.cross(w, p)))
    return a_dot, a_ddot


def link_motion(q, q_dot, q_ddot, rig):
    """Lengths, rates and accelerations ``(l, l_dot, l_ddot)`` in one pass."""
    m = mechanism(rig)
    p, legs = leg_vectors(q, m)
    lengths = np.linalg.norm(legs, axis=-1)
    n = legs / lengths[..., None]
    a_dot, omega = _joint_velocities(q, q_dot, p, m)
    omega_dot = angular_acceleration(q, q_dot, q_ddot, m)
    w = omega[..., None, :]
    a_ddot = np.cross(omega_dot[..., None, :], p) + np.cross(w, np.cross(w, p))
    q_ddot = np.asarray(q_ddot, float)
    for index, axis in m.translations:
        a_ddot[..., axis] += q_ddot[..., index, None]
    l_dot = np.einsum("...ik,...ik->...i", a_dot, n)
    l_ddot = (np.einsum("...ik,...ik->...i", a_ddot, n)
              + (np.einsum("...ik,...ik->...i", a_dot, a_dot) - l_dot**2) / lengths)
    return lengths, l_dot, l_ddot


def length_accelerations(q, q_dot, q_ddot, rig) -> np.ndarray:
    """``l_ddot_i = n_i . a_ddot_i + (|a_dot_i|^2 - l_dot_i^2) / l_i`` (eq. 11).

    The second term is ``l_i |omega_i|^2`` for the leg's swing rate
    ``omega_i = n_i x a_dot_i / l_i`` (eq. 12).
    """
    m = mechanism(rig)
    _, legs = leg_vectors(q, m)
    lengths = np.linalg.norm(legs, axis=-1)
    n = legs / lengths[..., None]
    a_dot, a_ddot = joint_accelerations(q, q_dot, q_ddot, m)
    l_dot = np.einsum("...ik,...ik->...i", a_dot, n)
    return (np.einsum("...ik,...ik->...i", a_ddot, n)
            + (np.einsum("...ik,...ik->...i", a_dot, a_dot) - l_dot**2) / lengths)


def _lengths_and_jacobian(q, m: Mechanism):
    """The paper rig's :func:`inverse_kinematics` and :func:`jacobian` at one
    pose, in Python floats: ``(lengths [3], J [3][3])``. Newton's
    per-iteration cost on a 3-vector is numpy's call overhead, so the paper's
    forward kinematics uses this."""
    z, alpha, beta = (float(x) for x in q)
    ca, sa, cb, sb = math.cos(alpha), math.sin(alpha), math.cos(beta), math.sin(beta)
    lengths, jac = [], []
    for px, py, _ in m.platform.tolist():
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


def _paper_forward(target, m: Mechanism, q_guess, tol, max_iterations):
    q = ([sum(target) / 3.0, 0.0, 0.0] if q_guess is None
         else [float(x) for x in np.asarray(q_guess, dtype=float).reshape(3)])

    def residual_at(pose):
        lengths_at, jac = _lengths_and_jacobian(pose, m)
        return [a - b for a, b in zip(lengths_at, target)], jac

    def norm(r):
        return math.sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2])

    residual, jac = residual_at(q)
    iterations = 0
    for iterations in range(1, max_iterations + 1):
        if _worst(residual) <= tol:
            return np.array(q), residual, iterations - 1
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
    return np.array(q), residual, iterations


def _worst(r) -> float:
    # nan compares false, so max() alone could pass it as converged.
    return max(abs(x) for x in r) if all(math.isfinite(x) for x in r) else math.inf


def _general_forward(target, m: Mechanism, q_guess, tol, max_iterations):
    """Newton on ``l(q) = lengths`` from ``q_guess`` (the home pose by
    default), the step backtracked so a far guess cannot jump to another
    assembly mode."""
    target = np.asarray(target, float)
    q = (m.home if q_guess is None else np.asarray(q_guess, float).reshape(m.dof)).copy()
    residual = inverse_kinematics(q, m) - target
    iterations = 0
    for iterations in range(1, max_iterations + 1):
        if _worst(residual.tolist()) <= tol:
            return q, residual.tolist(), iterations - 1
        try:
            step = np.linalg.solve(jacobian(q, m), residual)
        except np.linalg.LinAlgError:
            break
        scale = 1.0
        while True:
            trial = q - scale * step
            trial_residual = inverse_kinematics(trial, m) - target
            if np.linalg.norm(trial_residual) < np.linalg.norm(residual) or scale <= 2e-3:
                break
            scale *= 0.5
        q, residual = trial, trial_residual
        if not np.all(np.isfinite(q)):
            break
    return q, residual.tolist(), iterations


class ForwardSolution:
    """What forward kinematics found: ``q``, whether it ``converged`` (every
    length within ``tol``), the ``residual`` [m], the ``iterations``, and the
    scaled Jacobian's ``condition`` number at ``q`` (inf where singular;
    :func:`condition_number`), against the rig's limit ``max_condition``
    (``rig.geometry.max_condition_number``; inf for the paper's geometry, which
    bounds ``|det J|`` instead): ``near_singular`` when it is past it."""

    def __init__(self, q, converged, residual, iterations, mech, max_condition):
        self.q, self.converged, self.residual = q, converged, residual
        self.iterations, self.max_condition = iterations, max_condition
        self._mechanism = mech

    @property
    def condition(self) -> float:
        if not np.all(np.isfinite(self.q)):
            return math.inf
        return float(condition_number(self.q, self._mechanism))

    @property
    def near_singular(self) -> bool:
        return math.isfinite(self.max_condition) and not self.condition <= self.max_condition

    def __repr__(self) -> str:
        return (f"ForwardSolution(q={np.round(self.q, 9).tolist()}, converged={self.converged}, "
                f"iterations={self.iterations}, condition={self.condition:.3g})")


def solve_forward_kinematics(lengths, rig, q_guess=None, *, tol: float = 1e-12,
                             max_iterations: int = 50) -> ForwardSolution:
    """Pose from the leg lengths by Newton-Raphson (eqs. 17-18), saying
    whether it converged and how near a singularity the pose is; never
    raises for lengths that cannot be reached."""
    m = mechanism(rig)
    target = [float(x) for x in np.asarray(lengths, dtype=float).reshape(m.legs)]
    solve = _paper_forward if isinstance(m.geometry, Geometry) and m.legs == 3 else \
        _general_forward
    q, residual, iterations = solve(target, m, q_guess, tol, max_iterations)
    converged = _worst(residual) <= tol
    limit = getattr(m.geometry, "max_condition_number", math.inf)
    return ForwardSolution(np.asarray(q, float), converged, residual, iterations, m, limit)


def forward_kinematics(lengths, rig, q_guess=None, *, tol: float = 1e-12,
                       max_iterations: int = 50) -> np.ndarray:
    """Pose from the leg lengths by Newton-Raphson (eqs. 17-18).

    ``q <- q - J(q)^-1 (l(q) - l_measured)``, from ``q_guess`` (the previous
    solution when tracking; default level at the mean length on the paper's
    rig, the home pose on another). Converges when ``max |l(q) - lengths|
    <= tol`` [m], else raises :class:`KinematicsError` naming the lengths and
    the residual; a pose past the rig's ``max_condition_number`` raises too
    (near a singularity the pose the lengths give is not to be trusted).
    """
    solution = solve_forward_kinematics(lengths, rig, q_guess, tol=tol,
                                        max_iterations=max_iterations)
    target = np.asarray(lengths, float).ravel()
    if not solution.converged:
        raise KinematicsError(
            f"forward kinematics did not converge for lengths {np.round(target, 6).tolist()} m: "
            f"residual max |l(q) - l| = {max(abs(x) for x in solution.residual):.3e} m after "
            f"{solution.iterations} iterations (tolerance {tol:.1e} m); the lengths may be "
            f"unreachable")
    if solution.near_singular:
        raise KinematicsError(
            f"forward kinematics for lengths {np.round(target, 6).tolist()} m ends near a "
            f"singular pose: condition number {solution.condition:.3g} > "
            f"rig.geometry.max_condition_number = {solution.max_condition:g}")
    return solution.q


def workspace_margins(q, rig) -> dict[str, np.ndarray]:
    """Distances to the workspace boundary at poses ``q``.

    ``stroke_low``/``stroke_high`` [m] per leg (negative = outside the
    stroke), ``det_jacobian`` (its sign is the assembly mode; near 0 =
    singular) and ``condition_number`` (:func:`condition_number`).
    """
    m = mechanism(rig)
    lengths = inverse_kinematics(q, m)
    jac = jacobian(q, m)
    return {
        "lengths": lengths,
        "stroke_low": lengths - m.min_lengths,
        "stroke_high": m.max_lengths - lengths,
        "det_jacobian": np.linalg.det(jac),
        "condition_number": condition_number(q, m),
    }


def singularity(q, rig):
    """How near a singularity poses ``q`` are, against the rig's limit:
    ``(bad, value, text)``. On the paper's geometry ``value = |det J|``,
    bad below ``rig.geometry.min_abs_det_jacobian``; on another the scaled
    Jacobian's condition number (:func:`condition_number`), bad above
    ``rig.geometry.max_condition_number``. ``text(v)`` says it for a message:
    ``"|det J| = 0.0412 is below rig.geometry.min_abs_det_jacobian = 0.1"``."""
    m = mechanism(rig)
    g = m.geometry
    if isinstance(g, Geometry):
        value = np.abs(np.linalg.det(jacobian(q, m)))
        limit = g.min_abs_det_jacobian
        return value < limit, value, lambda v: (f"|det J| = {v:.4f} is below "
                                                f"rig.geometry.min_abs_det_jacobian = {limit:g}")
    value = condition_number(q, m)
    limit = g.max_condition_number
    return (~(value <= limit), value,
            lambda v: (f"the scaled Jacobian's condition number {v:.4g} is above "
                       f"rig.geometry.max_condition_number = {limit:g}"))
