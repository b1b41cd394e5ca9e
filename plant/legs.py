"""Leg joint coordinates from the platform motion.

Each leg is a barrel on a universal joint at its base point and a piston on a
prismatic joint along the barrel axis. Drake's ``UniversalJoint`` rotates
``R = R_x(theta_0) R_y(theta_1)`` from its frame ``F`` at the base (x the
joint's first axis, z the home leg; :attr:`Mechanism.joint_frames`, the
world's own axes on the paper's rig), so the leg axis in ``F`` (the barrel's z
axis) is ``n = [sin t1, -sin t0 cos t1, cos t0 cos t1]``; ``theta`` follows
from ``n`` and its rates from ``n_dot = (dn/dtheta) theta_dot``. The joint
also fixes the barrel's spin about its own axis, ``omega . n = theta_0_dot
sin t1``, which an exact inverse dynamics must keep.
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np

from .kinematics import joint_accelerations, leg_vectors, mechanism

__all__ = ["LegMotion", "leg_motion", "universal_rotation"]


@dc.dataclass
class LegMotion:
    """Per-leg motion, arrays shaped ``(..., N legs, ...)``."""

    lengths: np.ndarray        # (..., N)      l [m]
    length_rates: np.ndarray   # (..., N)      l_dot [m/s]
    length_accels: np.ndarray  # (..., N)      l_ddot [m/s^2]
    axes: np.ndarray           # (..., N, 3)   n (world)
    axes_dot: np.ndarray       # (..., N, 3)   n_dot
    axes_ddot: np.ndarray      # (..., N, 3)   n_ddot
    angles: np.ndarray         # (..., N, 2)   universal theta_0, theta_1 [rad]
    rates: np.ndarray          # (..., N, 2)   theta_dot [rad/s]
    accels: np.ndarray         # (..., N, 2)   theta_ddot [rad/s^2]
    omega: np.ndarray          # (..., N, 3)   barrel angular velocity (world)
    omega_dot: np.ndarray      # (..., N, 3)   barrel angular acceleration (world)
    # The barrels' orientation in world, (..., N, 3, 3): R_F R_x(t0) R_y(t1).
    rotations: np.ndarray | None = None


def universal_rotation(angles: np.ndarray) -> np.ndarray:
    """``R_x(theta_0) R_y(theta_1)`` for angles ``(..., 2)``: ``(..., 3, 3)``."""
    t0, t1 = angles[..., 0], angles[..., 1]
    c0, s0, c1, s1 = np.cos(t0), np.sin(t0), np.cos(t1), np.sin(t1)
    zero = np.zeros_like(c0)
    return np.stack([
        np.stack([c1, zero, s1], axis=-1),
        np.stack([s0 * s1, c0, -s0 * c1], axis=-1),
        np.stack([-c0 * s1, s0, c0 * c1], axis=-1),
    ], axis=-2)


def _dn_dtheta(c0, s0, c1, s1):
    """Columns dn/dtheta_0, dn/dtheta_1: ``(..., 3, 2)``."""
    zero = np.zeros_like(c0)
    d0 = np.stack([zero, -c0 * c1, -s0 * c1], axis=-1)
    d1 = np.stack([c1, s0 * s1, -c0 * s1], axis=-1)
    return np.stack([d0, d1], axis=-1)


def leg_motion(q, q_dot, q_ddot, rig) -> LegMotion:
    """Exact leg motion for platform motion ``(q, q_dot, q_ddot)`` of ``rig``
    (a Rig or its :class:`~hpm.plant.kinematics.Mechanism`)."""
    m = mechanism(rig)
    q = np.asarray(q, float)
    zeros = np.zeros_like(q)
    q_dot = zeros if q_dot is None else np.asarray(q_dot, float)
    q_ddot = zeros if q_ddot is None else np.asarray(q_ddot, float)
    _, legs = leg_vectors(q, m)
    lengths = np.linalg.norm(legs, axis=-1)
    n = legs / lengths[..., None]
    a_dot, a_ddot = joint_accelerations(q, q_dot, q_ddot, m)
    l_dot = np.einsum("...ik,...ik->...i", a_dot, n)
    n_dot = (a_dot - l_dot[..., None] * n) / lengths[..., None]
    l_ddot = np.einsum("...ik,...ik->...i", a_ddot, n) + lengths * np.einsum(
        "...ik,...ik->...i", n_dot, n_dot)
    n_ddot = (a_ddot - l_ddot[..., None] * n - 2.0 * l_dot[..., None] * n_dot) / lengths[..., None]
    frames = m.joint_frames
    if frames is None:
        motion = _universal_motion(n, n_dot, n_ddot)
    else:  # in each joint's frame, then back to world
        def local(v):
            return np.einsum("ikj,...ik->...ij", frames, v)

        motion = _universal_motion(local(n), local(n_dot), local(n_ddot))
        world = np.einsum("ijk,...ik->...ij", frames, motion["omega"]), \
            np.einsum("ijk,...ik->...ij", frames, motion["omega_dot"])
        motion["omega"], motion["omega_dot"] = world
    rotations = universal_rotation(motion["angles"])
    if frames is not None:
        rotations = np.einsum("ijk,...ikl->...ijl", frames, rotations)
    return LegMotion(lengths=lengths, length_rates=l_dot, length_accels=l_ddot, axes=n,
                     axes_dot=n_dot, axes_ddot=n_ddot, rotations=rotations, **motion)


def _universal_motion(n, n_dot, n_ddot) -> dict:
    """The universal joint's angles, rates, accelerations and the barrel's
    angular velocity and acceleration, from the leg axis and its derivatives
    in the joint's frame."""
    t1 = np.arcsin(np.clip(n[..., 0], -1.0, 1.0))
    t0 = np.arctan2(-n[..., 1], n[..., 2])
    c0, s0, c1, s1 = np.cos(t0), np.sin(t0), np.cos(t1), np.sin(t1)
    dn = _dn_dtheta(c0, s0, c1, s1)
    # dn/dtheta has orthogonal columns of norms cos t1 and 1: its pseudo-inverse
    # is exact because n_dot lies in its span (|n| = 1 on both sides).
    gram = np.einsum("...ki,...kj->...ij", dn, dn)
    rates = np.linalg.solve(gram, np.einsum("...ki,...k->...i", dn, n_dot)[..., None])[..., 0]
    td0, td1 = rates[..., 0], rates[..., 1]
    zero = np.zeros_like(c0)
    d0_dot = np.stack([zero, s0 * c1 * td0 + c0 * s1 * td1, -c0 * c1 * td0 + s0 * s1 * td1], -1)
    d1_dot = np.stack([-s1 * td1, c0 * s1 * td0 + s0 * c1 * td1, s0 * s1 * td0 - c0 * c1 * td1], -1)
    rhs = n_ddot - d0_dot * td0[..., None] - d1_dot * td1[..., None]
    accels = np.linalg.solve(gram, np.einsum("...ki,...k->...i", dn, rhs)[..., None])[..., 0]

    # omega = theta_0_dot e_x + theta_1_dot R_x(theta_0) e_y
    e_x = np.broadcast_to(np.array([1.0, 0.0, 0.0]), n.shape)
    e_y1 = np.stack([zero, c0, s0], axis=-1)
    omega = td0[..., None] * e_x + td1[..., None] * e_y1
    e_y1_dot = np.stack([zero, -s0, c0], axis=-1) * td0[..., None]
    omega_dot = (accels[..., 0, None] * e_x + accels[..., 1, None] * e_y1
                 + td1[..., None] * e_y1_dot)
    return {"angles": np.stack([t0, t1], -1), "rates": rates, "accels": accels,
            "omega": omega, "omega_dot": omega_dot}
