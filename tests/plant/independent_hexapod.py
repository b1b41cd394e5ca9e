"""Independent reference: kinematics and inverse dynamics of an N-leg Stewart-Gough platform.

A second formulation, written from first principles in plain numpy, for tests to
check the simulation's own kinematics and dynamics against. It imports nothing
from the project.

Conventions (a contract; everything is SI: m, kg, s, N, rad)
-----------------------------------------------------------
World frame
    Fixed to the base, z up. Gravity is ``-rig.gravity * e_z`` (9.81 m/s^2 by
    default).

Pose ``q = (x, y, z, roll, pitch, yaw)``
    The platform frame's origin is at ``c = (x, y, z)`` in world; its
    orientation is ``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)`` (columns: the
    platform axes in world). ``qd`` and ``qdd`` are the plain time derivatives
    of these six numbers (Euler-angle rates, not angular velocity). The
    platform's angular velocity in world is ``omega = E(q) @ qd[3:]`` with
    ``E = [Rz Ry e_x | Rz e_y | e_z]`` (see :func:`euler_rate_matrix`).

Legs (``i = 0 .. N-1``; N >= 6, one free platform)
    Leg i joins the base joint ``B_i`` (world, fixed) to the platform joint
    ``P_i`` (platform frame; in world ``c + R P_i``). Leg vector
    ``L_i = c + R P_i - B_i``, length ``l_i = |L_i|``, unit axis
    ``n_i = L_i / l_i`` pointing from base to platform.

Universal joint at B_i
    First axis ``a1_i`` fixed in the base: ``unit(e_z x n_home_i)``, with
    ``n_home_i`` the leg axis at ``rig.home``; world x if the home leg is
    vertical. Fixed joint frame ``R_F_i`` with columns ``(a1, n_home x a1,
    n_home)`` (right-handed, orthonormal). The barrel's orientation is
    ``R_barrel = R_F @ Rx(theta0) @ Ry(theta1)``; its z axis is the leg axis
    ``n``. Solving ``R_F^T n = (sin t1, -sin t0 cos t1, cos t0 cos t1)``:
    ``theta1 = asin(u_x)``, ``theta0 = atan2(-u_y, u_z)`` with ``u = R_F^T n``
    (valid for |theta1| < 90 deg). The second axis ``a2 = R_barrel e_y`` is
    fixed in the barrel, perpendicular to a1 and to the leg. The barrel's
    angular velocity is ``omega = theta0_dot a1 + theta1_dot a2``; its
    component along the leg, ``omega . n = theta0_dot sin(theta1)``, is the
    joint-driven spin, not zero away from home. The universal joint carries a
    reaction force and a reaction torque only about ``a1 x a2``.

Bodies of a leg
    * barrel: turns with the universal joint; centre of mass at
      ``B + barrel_com * n``;
    * rod: slides in the barrel along n (prismatic joint: it has the barrel's
      angular velocity exactly); centre of mass at ``B + (l - rod_com) * n``
      (``rod_com`` measured from P toward B); its tip is joined to the
      platform by a ball joint at P.
    Both are uniform solid cylinders on the leg axis: inertia about their own
    centre of mass ``m (3 r^2 + len^2) / 12`` transverse, ``m r^2 / 2`` axial.

Platform (with payload)
    Mass ``platform_mass``, centre of mass ``platform_com`` (platform frame),
    inertia about it ``platform_inertia`` (platform axes).

Leg force ``F_i``
    The actuator force along the leg between barrel and rod, positive
    extending: the barrel pushes the rod with ``+F_i n_i`` (toward the
    platform), the rod pushes the barrel with ``-F_i n_i``. Power delivered to
    the mechanism is ``sum_i F_i l_i_dot``; at rest ``J^T F = dV/dq``.

Inverse dynamics
    Newton-Euler on every rigid body (barrel, rod per leg; the platform), with
    every joint reaction an unknown: 12 N + 6 equations, 13 N unknowns (per leg:
    universal-joint force 3 and torque about a1 x a2 1; prismatic transverse
    force 2, couple 3 and axial force F 1; ball force 3). Solved leg by leg
    (each leg's 12 equations leave the ball force along the leg free), then the
    platform's 6; or, as a cross-check, as one assembled system. For N = 6 the
    solution is unique. For N > 6 the mechanism is redundantly actuated; the
    solution returned is the one with the least ``sum F_i^2`` (the other
    reactions follow from it).
    Body accelerations are analytic: platform ``alpha = E qdd + Edot qd``; leg
    ``alpha = th0dd a1 + th1dd a2 + th0d th1d (a1 x a2)``, the joint rates from
    ``n_dot = omega x n`` and ``n_ddot = alpha x n + omega x n_dot``.

Reference mechanism (:func:`reference_rig`)
    Base joints on a 0.80 m circle in z = 0 at 120 k +- 15 deg, platform joints
    on a 0.50 m circle in the platform's z = 0 at 60 + 120 k +- 10 deg; legs 1-6
    from base angles -15, 15, 105, 135, 225, 255 deg to platform angles 310, 50,
    70, 170, 190, 290 deg. Home pose (0, 0, 1.00 m, 0, 0, 0), where every leg is
    ``sqrt(1.89 - 0.8 cos 35 deg) = 1.111160...`` m. Stroke 0.80-1.30 m.
    Barrel 12 kg, 0.70 m, r 0.05 m, centre of mass 0.35 m from B; rod 6 kg,
    0.70 m, r 0.02 m, centre of mass 0.35 m from P; platform 250 kg, centre of
    mass (0, 0, 0.10) m, inertia diag(20, 20, 35) kg m^2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

E_X = np.array([1.0, 0.0, 0.0])
E_Y = np.array([0.0, 1.0, 0.0])
E_Z = np.array([0.0, 0.0, 1.0])


# --------------------------------------------------------------------------
# Rotations
# --------------------------------------------------------------------------

def rot_x(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rotation(roll, pitch, yaw):
    """Platform orientation R = Rz(yaw) Ry(pitch) Rx(roll)."""
    return rot_z(yaw) @ rot_y(pitch) @ rot_x(roll)


def rotation_rate(angles, rates):
    """dR/dt for R = Rz(yaw) Ry(pitch) Rx(roll), by the product rule."""
    r, p, y = angles
    rd, pd, yd = rates
    # d/da of Rk(a) = Rk(a) [e_k]x
    Rx, Ry, Rz = rot_x(r), rot_y(p), rot_z(y)
    return (Rz @ skew(E_Z) @ Ry @ Rx * yd
            + Rz @ Ry @ skew(E_Y) @ Rx * pd
            + Rz @ Ry @ Rx @ skew(E_X) * rd)


def euler_rate_matrix(angles):
    """E with omega_world = E @ (roll_dot, pitch_dot, yaw_dot)."""
    _, p, y = angles
    cp, sp, cy, sy = math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array([[cy * cp, -sy, 0.0],
                     [sy * cp, cy, 0.0],
                     [-sp, 0.0, 1.0]])


def euler_rate_matrix_dot(angles, rates):
    """dE/dt."""
    _, p, y = angles
    _, pd, yd = rates
    cp, sp, cy, sy = math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array([[-sy * yd * cp - cy * sp * pd, -cy * yd, 0.0],
                     [cy * yd * cp - sy * sp * pd, -sy * yd, 0.0],
                     [-cp * pd, 0.0, 0.0]])


def skew(v):
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def _skew_batch(v):
    """(..., 3, 3) skew matrices of (..., 3) vectors."""
    S = np.zeros(v.shape + (3,))
    S[..., 0, 1], S[..., 0, 2] = -v[..., 2], v[..., 1]
    S[..., 1, 0], S[..., 1, 2] = v[..., 2], -v[..., 0]
    S[..., 2, 0], S[..., 2, 1] = -v[..., 1], v[..., 0]
    return S


def _cross(a, b):
    """a x b over the last axis (broadcasting), without np.cross's overhead."""
    a, b = np.asarray(a), np.asarray(b)
    return np.stack([a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1],
                     a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
                     a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]], axis=-1)


def vee(S):
    """The vector of a skew matrix (its skew-symmetric part)."""
    return 0.5 * np.array([S[2, 1] - S[1, 2], S[0, 2] - S[2, 0], S[1, 0] - S[0, 1]])


def _rows_dot(a, b):
    return np.einsum("ij,ij->i", a, b)


def _barrel_frames(frames, theta0, theta1):
    """(N, 3, 3) R_F_i Rx(theta0_i) Ry(theta1_i), for all legs at once."""
    k = theta0.shape[0]
    c0, s0, c1, s1 = np.cos(theta0), np.sin(theta0), np.cos(theta1), np.sin(theta1)
    Rx = np.zeros((k, 3, 3))
    Rx[:, 0, 0] = 1.0
    Rx[:, 1, 1], Rx[:, 1, 2], Rx[:, 2, 1], Rx[:, 2, 2] = c0, -s0, s0, c0
    Ry = np.zeros((k, 3, 3))
    Ry[:, 1, 1] = 1.0
    Ry[:, 0, 0], Ry[:, 0, 2], Ry[:, 2, 0], Ry[:, 2, 2] = c1, s1, -s1, c1
    return frames @ Rx @ Ry


# --------------------------------------------------------------------------
# The mechanism's parameters
# --------------------------------------------------------------------------

_PER_LEG = ("barrel_mass", "barrel_length", "barrel_radius", "barrel_com",
            "rod_mass", "rod_length", "rod_radius", "rod_com")


@dataclass
class Rig:
    """Geometry and inertia. Per-leg fields take a scalar (all legs) or (N,)."""

    base_joints: np.ndarray       # (N, 3) B_i in world [m]
    platform_joints: np.ndarray   # (N, 3) P_i in the platform frame [m]
    home: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0]))
    barrel_mass: np.ndarray = 12.0     # [kg]
    barrel_length: np.ndarray = 0.70   # [m]
    barrel_radius: np.ndarray = 0.05   # [m]
    barrel_com: np.ndarray = 0.35      # [m] from B_i along n_i
    rod_mass: np.ndarray = 6.0         # [kg]
    rod_length: np.ndarray = 0.70      # [m]
    rod_radius: np.ndarray = 0.02      # [m]
    rod_com: np.ndarray = 0.35         # [m] from P_i toward B_i
    platform_mass: float = 250.0       # [kg], with payload
    platform_com: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 0.10]))
    platform_inertia: np.ndarray = field(default_factory=lambda: np.diag([20.0, 20.0, 35.0]))
    gravity: float = 9.81              # [m/s^2], along -z
    stroke: tuple = (0.80, 1.30)       # [m] leg length range
    joint_frames: np.ndarray = field(init=False, repr=False)  # (N, 3, 3) R_F_i

    def __post_init__(self):
        self.base_joints = np.array(self.base_joints, dtype=float)
        self.platform_joints = np.array(self.platform_joints, dtype=float)
        n = self.base_joints.shape[0]
        if self.base_joints.shape != (n, 3) or self.platform_joints.shape != (n, 3):
            raise ValueError("base_joints and platform_joints must both be (N, 3)")
        if n < 6:
            raise ValueError("a free platform needs N >= 6 legs")
        self.home = np.array(self.home, dtype=float)
        for name in _PER_LEG:
            value = np.broadcast_to(np.asarray(getattr(self, name), dtype=float), (n,)).copy()
            setattr(self, name, value)
        self.platform_mass = float(self.platform_mass)
        self.platform_com = np.array(self.platform_com, dtype=float)
        self.platform_inertia = np.array(self.platform_inertia, dtype=float)
        self.gravity = float(self.gravity)
        # The universal joints' fixed frames, from the legs at home.
        c, R = platform_pose(self.home)
        frames = np.empty((n, 3, 3))
        for i in range(n):
            z = c + R @ self.platform_joints[i] - self.base_joints[i]
            z = z / np.linalg.norm(z)
            x = _cross(E_Z, z)
            if np.linalg.norm(x) < 1e-12:
                x = E_X.copy()
            x = x / np.linalg.norm(x)
            y = _cross(z, x)
            frames[i] = np.column_stack([x, y, z])
        self.joint_frames = frames

    @property
    def n_legs(self):
        return self.base_joints.shape[0]

    @property
    def barrel_inertia(self):
        """(transverse, axial) about the barrel's centre of mass, each (N,)."""
        m, L, r = self.barrel_mass, self.barrel_length, self.barrel_radius
        return m * (3 * r**2 + L**2) / 12.0, m * r**2 / 2.0

    @property
    def rod_inertia(self):
        """(transverse, axial) about the rod's centre of mass, each (N,)."""
        m, L, r = self.rod_mass, self.rod_length, self.rod_radius
        return m * (3 * r**2 + L**2) / 12.0, m * r**2 / 2.0

    @property
    def gravity_vector(self):
        return np.array([0.0, 0.0, -self.gravity])


def reference_geometry():
    """(base_joints, platform_joints) of the reference hexapod, legs 1-6 in order."""
    base_deg = np.array([-15.0, 15.0, 105.0, 135.0, 225.0, 255.0])
    plat_deg = np.array([310.0, 50.0, 70.0, 170.0, 190.0, 290.0])
    b, p = np.radians(base_deg), np.radians(plat_deg)
    base = np.column_stack([0.80 * np.cos(b), 0.80 * np.sin(b), np.zeros(6)])
    plat = np.column_stack([0.50 * np.cos(p), 0.50 * np.sin(p), np.zeros(6)])
    return base, plat


def reference_rig(**overrides):
    """The reference hexapod with the reference inertia; keyword overrides any field."""
    base, plat = reference_geometry()
    return Rig(base_joints=overrides.pop("base_joints", base),
               platform_joints=overrides.pop("platform_joints", plat), **overrides)


def reference_home_length():
    """The exact home leg length of the reference hexapod [m]."""
    return math.sqrt(0.80**2 + 0.50**2 - 2 * 0.80 * 0.50 * math.cos(math.radians(35.0)) + 1.0)


# --------------------------------------------------------------------------
# Kinematics
# --------------------------------------------------------------------------

def platform_pose(q):
    """(c, R): platform origin in world and its orientation."""
    q = np.asarray(q, dtype=float)
    return q[:3].copy(), rotation(q[3], q[4], q[5])


def leg_vectors(q, rig):
    """(N, 3) L_i = c + R P_i - B_i."""
    c, R = platform_pose(q)
    return c + rig.platform_joints @ R.T - rig.base_joints


def inverse_kinematics(q, rig):
    """(N,) leg lengths l_i [m] at pose q."""
    return np.linalg.norm(leg_vectors(q, rig), axis=1)


def jacobian(q, rig):
    """(N, 6) dl/dq, with respect to (x, y, z, roll, pitch, yaw).

    l_dot = n . (c_dot + omega x R P) = n . c_dot + ((R P) x n) . (E @ euler_dot).
    """
    c, R = platform_pose(q)
    r = rig.platform_joints @ R.T
    L = c + r - rig.base_joints
    n = L / np.linalg.norm(L, axis=1)[:, None]
    E = euler_rate_matrix(q[3:])
    return np.hstack([n, _cross(r, n) @ E])


def forward_kinematics(lengths, rig, guess=None, tol=1e-13, max_iter=50):
    """Pose q with inverse_kinematics(q) == lengths, by Newton from guess (default home).

    For N > 6 the lengths are met in the least-squares sense (Gauss-Newton).
    Raises RuntimeError if it does not converge.
    """
    lengths = np.asarray(lengths, dtype=float)
    q = np.array(rig.home if guess is None else guess, dtype=float)
    for _ in range(max_iter):
        residual = inverse_kinematics(q, rig) - lengths
        step = np.linalg.lstsq(jacobian(q, rig), -residual, rcond=None)[0]
        q = q + step
        if np.max(np.abs(step)) < tol:
            break
    else:
        raise RuntimeError("forward kinematics: Newton did not converge")
    if rig.n_legs == 6 and np.max(np.abs(inverse_kinematics(q, rig) - lengths)) > 1e-9:
        raise RuntimeError("forward kinematics: converged to a point that misses the lengths")
    return q


def universal_joint_angles(n, rig):
    """(N, 2) (theta0, theta1) of each universal joint for leg axes n (N, 3)."""
    u = np.einsum("nji,nj->ni", rig.joint_frames, n)   # R_F^T n
    theta1 = np.arcsin(np.clip(u[:, 0], -1.0, 1.0))
    theta0 = np.arctan2(-u[:, 1], u[:, 2])
    return np.column_stack([theta0, theta1])


def barrel_rotation(q, rig):
    """(N, 3, 3) R_barrel_i = R_F_i Rx(theta0_i) Ry(theta1_i) at pose q."""
    L = leg_vectors(q, rig)
    n = L / np.linalg.norm(L, axis=1)[:, None]
    theta = universal_joint_angles(n, rig)
    return _barrel_frames(rig.joint_frames, theta[:, 0], theta[:, 1])


@dataclass
class PlatformMotion:
    position: np.ndarray        # c (3,)
    rotation: np.ndarray        # R (3, 3)
    omega: np.ndarray           # angular velocity, world (3,)
    alpha: np.ndarray           # angular acceleration, world (3,)
    com: np.ndarray             # centre of mass, world (3,)
    com_acc: np.ndarray         # its acceleration (3,)
    joints: np.ndarray          # P_i in world (N, 3)
    joint_vel: np.ndarray       # (N, 3)
    joint_acc: np.ndarray       # (N, 3)


@dataclass
class LegMotion:
    length: np.ndarray          # l (N,)
    length_rate: np.ndarray     # l_dot (N,)
    length_acc: np.ndarray      # l_ddot (N,)
    axis: np.ndarray            # n (N, 3)
    axis_rate: np.ndarray       # n_dot (N, 3)
    axis_acc: np.ndarray        # n_ddot (N, 3)
    theta: np.ndarray           # (theta0, theta1) (N, 2)
    theta_rate: np.ndarray      # (N, 2)
    theta_acc: np.ndarray       # (N, 2)
    barrel_rotation: np.ndarray # (N, 3, 3)
    a1: np.ndarray              # first joint axis, world (N, 3)
    a2: np.ndarray              # second joint axis, world (N, 3)
    omega: np.ndarray           # barrel and rod angular velocity (N, 3)
    alpha: np.ndarray           # barrel and rod angular acceleration (N, 3)
    barrel_com: np.ndarray      # (N, 3)
    barrel_com_acc: np.ndarray  # (N, 3)
    rod_com: np.ndarray         # (N, 3)
    rod_com_acc: np.ndarray     # (N, 3)


def platform_motion(q, qd, qdd, rig):
    """The platform's velocities and accelerations, analytic."""
    q, qd, qdd = (np.asarray(v, dtype=float) for v in (q, qd, qdd))
    c, R = platform_pose(q)
    E = euler_rate_matrix(q[3:])
    Ed = euler_rate_matrix_dot(q[3:], qd[3:])
    omega = E @ qd[3:]
    alpha = E @ qdd[3:] + Ed @ qd[3:]
    r = rig.platform_joints @ R.T
    joint_vel = qd[:3] + _cross(omega, r)
    joint_acc = qdd[:3] + _cross(alpha, r) + _cross(omega, _cross(omega, r))
    rc = R @ rig.platform_com
    com_acc = qdd[:3] + _cross(alpha, rc) + _cross(omega, _cross(omega, rc))
    return PlatformMotion(c, R, omega, alpha, c + rc, com_acc, c + r, joint_vel, joint_acc)


def leg_motion(q, qd, qdd, rig, platform=None):
    """Every leg's kinematics, analytic: axis, joint angles, rates, accelerations."""
    pm = platform_motion(q, qd, qdd, rig) if platform is None else platform
    L = pm.joints - rig.base_joints
    l = np.linalg.norm(L, axis=1)
    n = L / l[:, None]
    v, a = pm.joint_vel, pm.joint_acc
    ld = _rows_dot(n, v)
    nd = (v - ld[:, None] * n) / l[:, None]
    ldd = _rows_dot(nd, v) + _rows_dot(n, a)
    ndd = (a - ldd[:, None] * n - 2 * ld[:, None] * nd) / l[:, None]

    theta = universal_joint_angles(n, rig)
    Rb = _barrel_frames(rig.joint_frames, theta[:, 0], theta[:, 1])
    bx, by = Rb[:, :, 0], Rb[:, :, 1]
    a1 = rig.joint_frames[:, :, 0]
    a2 = by
    c1 = np.cos(theta[:, 1])
    # n_dot = omega x n = -theta0_dot cos(theta1) b_y + theta1_dot b_x
    th1d = _rows_dot(bx, nd)
    th0d = -_rows_dot(by, nd) / c1
    omega = th0d[:, None] * a1 + th1d[:, None] * a2
    # alpha = th0dd a1 + th1dd a2 + th0d th1d (a1 x a2); n_ddot = alpha x n + omega x n_dot
    w12 = _cross(a1, a2)
    rhs = ndd - _cross(omega, nd) - (th0d * th1d)[:, None] * _cross(w12, n)
    th1dd = _rows_dot(bx, rhs)
    th0dd = -_rows_dot(by, rhs) / c1
    alpha = th0dd[:, None] * a1 + th1dd[:, None] * a2 + (th0d * th1d)[:, None] * w12

    db = rig.barrel_com[:, None]
    sr = (l - rig.rod_com)[:, None]
    barrel_com = rig.base_joints + db * n
    barrel_com_acc = db * ndd
    rod_com = rig.base_joints + sr * n
    rod_com_acc = ldd[:, None] * n + 2 * ld[:, None] * nd + sr * ndd
    return LegMotion(l, ld, ldd, n, nd, ndd, theta,
                     np.column_stack([th0d, th1d]), np.column_stack([th0dd, th1dd]),
                     Rb, a1, a2, omega, alpha, barrel_com, barrel_com_acc, rod_com, rod_com_acc)


# --------------------------------------------------------------------------
# Newton-Euler inverse dynamics
# --------------------------------------------------------------------------

@dataclass
class Reactions:
    """Every joint reaction of a Newton-Euler solution, world components.

    leg_forces (N,)          F_i, positive extending.
    base_force (N, 3)        on the barrel from the base, applied at B_i.
    base_torque (N, 3)       on the barrel from the base (a couple); along a1 x a2.
    prismatic_force (N, 3)   on the rod from the barrel, through prismatic_point;
                             its component along n_i is F_i.
    prismatic_point (N, 3)   the rod's centre of mass (where the above is reduced).
    prismatic_torque (N, 3)  couple on the rod from the barrel, about prismatic_point.
    ball_force (N, 3)        on the rod from the platform, at P_i (the platform
                             gets minus this at P_i).
    """

    leg_forces: np.ndarray
    base_force: np.ndarray
    base_torque: np.ndarray
    prismatic_force: np.ndarray
    prismatic_point: np.ndarray
    prismatic_torque: np.ndarray
    ball_force: np.ndarray


# Unknowns per leg, in this order (13): base force (3), base torque about a1 x a2
# (1), prismatic transverse force along b_x, b_y (2), prismatic couple (3), F (1),
# ball force (3). Equations per leg (12): barrel force, barrel moment about its
# centre of mass, rod force, rod moment about its centre of mass. Then the
# platform's force and moment about its centre of mass (6), which involve only
# the ball forces.
_NU = 13
_F_INDEX = 9
_BALL = slice(10, 13)


def _newton_euler_blocks(q, qd, qdd, rig):
    """Per-leg blocks of the Newton-Euler equations.

    Returns (A_leg (N, 12, 13), b_leg (N, 12), C (N, 6, 13), b_platform (6,), lm):
    leg i's own equations are A_leg[i] x_i = b_leg[i]; the platform's are
    sum_i C[i] x_i = b_platform.
    """
    pm = platform_motion(q, qd, qdd, rig)
    lm = leg_motion(q, qd, qdd, rig, platform=pm)
    N = rig.n_legs
    g = rig.gravity_vector
    I3 = np.eye(3)
    n = lm.axis
    bx, by = lm.barrel_rotation[:, :, 0], lm.barrel_rotation[:, :, 1]
    w12 = _cross(lm.a1, lm.a2)
    w12 = w12 / np.linalg.norm(w12, axis=1)[:, None]
    B, P = rig.base_joints, pm.joints
    cb, cr = lm.barrel_com, lm.rod_com
    om, al = lm.omega, lm.alpha
    nn = n[:, :, None] * n[:, None, :]
    Ib_t, Ib_a = rig.barrel_inertia
    Ir_t, Ir_a = rig.rod_inertia
    Ib = Ib_t[:, None, None] * (I3 - nn) + Ib_a[:, None, None] * nn
    Ir = Ir_t[:, None, None] * (I3 - nn) + Ir_a[:, None, None] * nn
    # the force of the barrel on the rod in terms of the unknowns (t1, t2, F)
    Sp = np.stack([bx, by, n], axis=2)                         # (N, 3, 3)
    sp = [4, 5, _F_INDEX]

    A = np.zeros((N, 12, _NU))
    bl = np.zeros((N, 12))
    # barrel: force
    A[:, 0:3, 0:3] = I3
    A[:, 0:3, sp] = -Sp
    bl[:, 0:3] = rig.barrel_mass[:, None] * (lm.barrel_com_acc - g)
    # barrel: moment about its centre of mass
    A[:, 3:6, 0:3] = _skew_batch(B - cb)
    A[:, 3:6, 3] = w12
    A[:, 3:6, sp] = -_skew_batch(cr - cb) @ Sp
    A[:, 3:6, 6:9] = -I3
    bl[:, 3:6] = np.einsum("nij,nj->ni", Ib, al) + _cross(om, np.einsum("nij,nj->ni", Ib, om))
    # rod: force
    A[:, 6:9, sp] = Sp
    A[:, 6:9, _BALL] = I3
    bl[:, 6:9] = rig.rod_mass[:, None] * (lm.rod_com_acc - g)
    # rod: moment about its centre of mass
    A[:, 9:12, 6:9] = I3
    A[:, 9:12, _BALL] = _skew_batch(P - cr)
    bl[:, 9:12] = np.einsum("nij,nj->ni", Ir, al) + _cross(om, np.einsum("nij,nj->ni", Ir, om))
    # platform: minus each ball force at P_i
    C = np.zeros((N, 6, _NU))
    C[:, 0:3, _BALL] = -I3
    C[:, 3:6, _BALL] = -_skew_batch(P - pm.com)
    Ip = pm.rotation @ rig.platform_inertia @ pm.rotation.T
    bp = np.concatenate([rig.platform_mass * (pm.com_acc - g),
                         Ip @ pm.alpha + _cross(pm.omega, Ip @ pm.omega)])
    return A, bl, C, bp, lm


def _solve_eliminated(A, bl, C, bp, lm):
    """Leg by leg: each leg's 12 equations leave one free number, the ball force
    along the leg, s_i; x_i = x0_i + z_i s_i. The platform's six equations then
    fix the s_i (least sum F_i^2 if N > 6)."""
    N = A.shape[0]
    aug = np.concatenate([A, np.zeros((N, 1, _NU))], axis=1)   # 13 x 13 per leg
    aug[:, 12, _BALL] = lm.axis                                # row: n . f_ball = s
    rhs = np.zeros((N, 13, 2))
    rhs[:, :12, 0] = bl
    rhs[:, 12, 1] = 1.0
    sol = np.linalg.solve(aug, rhs)
    x0, z = sol[:, :, 0], sol[:, :, 1]
    G = np.einsum("nij,nj->in", C, z)                          # (6, N)
    r = bp - np.einsum("nij,nj->i", C, x0)
    if N == 6:
        s = np.linalg.solve(G, r)
    else:
        f0, d = x0[:, _F_INDEX], z[:, _F_INDEX]                # F = f0 + d s
        H = G / d
        F = np.linalg.lstsq(H, r + H @ f0, rcond=None)[0]      # least-norm F
        s = (F - f0) / d
    return x0 + z * s[:, None]


def _solve_assembled(A, bl, C, bp, lm):
    """All 12 N + 6 equations in one matrix (least sum F_i^2 by KKT if N > 6)."""
    N = A.shape[0]
    M = np.zeros((12 * N + 6, _NU * N))
    for i in range(N):
        M[12 * i:12 * i + 12, _NU * i:_NU * i + _NU] = A[i]
        M[12 * N:, _NU * i:_NU * i + _NU] = C[i]
    b = np.concatenate([bl.ravel(), bp])
    if N == 6:
        return np.linalg.solve(M, b).reshape(N, _NU)
    m, k = M.shape
    K = np.zeros((k + m, k + m))
    sel = np.arange(N) * _NU + _F_INDEX
    K[sel, sel] = 1.0
    K[:k, k:] = M.T
    K[k:, :k] = M
    return np.linalg.solve(K, np.concatenate([np.zeros(k), b]))[:k].reshape(N, _NU)


def newton_euler(q, qd, qdd, rig, method="eliminate"):
    """Solve every body's Newton-Euler equations for the joint reactions and F.

    method: "eliminate" (leg by leg, then the platform) or "assembled" (one
    linear system of all bodies); they give the same answer.
    """
    A, bl, C, bp, lm = _newton_euler_blocks(q, qd, qdd, rig)
    X = {"eliminate": _solve_eliminated, "assembled": _solve_assembled}[method](A, bl, C, bp, lm)
    residual = max(np.max(np.abs(np.einsum("nij,nj->ni", A, X) - bl)),
                   np.max(np.abs(np.einsum("nij,nj->i", C, X) - bp)))
    if not residual <= 1e-8 * max(np.max(np.abs(bl)), np.max(np.abs(bp)), 1.0):
        raise np.linalg.LinAlgError("Newton-Euler equations not met (singular pose?)")
    bx, by = lm.barrel_rotation[:, :, 0], lm.barrel_rotation[:, :, 1]
    w12 = _cross(lm.a1, lm.a2)
    w12 = w12 / np.linalg.norm(w12, axis=1)[:, None]
    return Reactions(leg_forces=X[:, _F_INDEX].copy(),
                     base_force=X[:, 0:3].copy(),
                     base_torque=w12 * X[:, 3:4],
                     prismatic_force=bx * X[:, 4:5] + by * X[:, 5:6] + lm.axis * X[:, 9:10],
                     prismatic_point=lm.rod_com.copy(),
                     prismatic_torque=X[:, 6:9].copy(),
                     ball_force=X[:, _BALL].copy())


def inverse_dynamics(q, qd, qdd, rig):
    """(N,) leg forces F [N] that produce the motion (q, qd, qdd)."""
    return newton_euler(q, qd, qdd, rig).leg_forces


def static_reactions(q, rig):
    """Every joint reaction holding the mechanism at rest at pose q."""
    z = np.zeros(6)
    return newton_euler(q, z, z, rig)


def statics(q, rig):
    """(N,) leg forces [N] holding the mechanism at rest at pose q."""
    return static_reactions(q, rig).leg_forces


# --------------------------------------------------------------------------
# Energy (its own expressions: body-frame angular velocities from dR/dt and
# from the joint-angle rates by differentiating asin / atan2)
# --------------------------------------------------------------------------

@dataclass
class BodyVelocities:
    platform_com_vel: np.ndarray     # (3,)
    platform_omega_body: np.ndarray  # (3,) in platform axes
    barrel_com_vel: np.ndarray       # (N, 3)
    rod_com_vel: np.ndarray          # (N, 3)
    leg_omega_body: np.ndarray       # (N, 3) barrel (= rod) angular velocity in barrel axes
    barrel_rotation: np.ndarray      # (N, 3, 3)


def body_velocities(q, qd, rig):
    q, qd = np.asarray(q, dtype=float), np.asarray(qd, dtype=float)
    R = rotation(*q[3:])
    Rd = rotation_rate(q[3:], qd[3:])
    platform_omega_body = vee(R.T @ Rd)
    platform_com_vel = qd[:3] + Rd @ rig.platform_com
    P = q[:3] + rig.platform_joints @ R.T
    Pd = qd[:3] + rig.platform_joints @ Rd.T
    L = P - rig.base_joints
    l = np.linalg.norm(L, axis=1)
    n = L / l[:, None]
    ld = _rows_dot(n, Pd)
    nd = (Pd - ld[:, None] * n) / l[:, None]
    u = np.einsum("nji,nj->ni", rig.joint_frames, n)
    ud = np.einsum("nji,nj->ni", rig.joint_frames, nd)
    th1 = np.arcsin(u[:, 0])
    th0 = np.arctan2(-u[:, 1], u[:, 2])
    th1d = ud[:, 0] / np.sqrt(1.0 - u[:, 0] ** 2)
    th0d = (u[:, 1] * ud[:, 2] - u[:, 2] * ud[:, 1]) / (u[:, 1] ** 2 + u[:, 2] ** 2)
    # R_b = R_F Rx(th0) Ry(th1): body rate = Ry(th1)^T (th0d e_x) + th1d e_y
    leg_omega_body = np.column_stack([th0d * np.cos(th1), th1d, th0d * np.sin(th1)])
    Rb = _barrel_frames(rig.joint_frames, th0, th1)
    barrel_com_vel = rig.barrel_com[:, None] * nd
    rod_com_vel = ld[:, None] * n + (l - rig.rod_com)[:, None] * nd
    return BodyVelocities(platform_com_vel, platform_omega_body, barrel_com_vel, rod_com_vel,
                          leg_omega_body, Rb)


def energy(q, qd, rig):
    """(T, V): kinetic and potential energy [J] of the platform and every barrel and rod.

    V = g * sum(m z_com), zero at z = 0 for every body.
    """
    q = np.asarray(q, dtype=float)
    bv = body_velocities(q, qd, rig)
    Ib_t, Ib_a = rig.barrel_inertia
    Ir_t, Ir_a = rig.rod_inertia
    wb = bv.leg_omega_body
    T = 0.5 * rig.platform_mass * bv.platform_com_vel @ bv.platform_com_vel
    T += 0.5 * bv.platform_omega_body @ rig.platform_inertia @ bv.platform_omega_body
    T += 0.5 * np.sum(rig.barrel_mass * np.sum(bv.barrel_com_vel ** 2, axis=1))
    T += 0.5 * np.sum(rig.rod_mass * np.sum(bv.rod_com_vel ** 2, axis=1))
    T += 0.5 * np.sum((Ib_t + Ir_t) * (wb[:, 0] ** 2 + wb[:, 1] ** 2) + (Ib_a + Ir_a) * wb[:, 2] ** 2)

    R = rotation(*q[3:])
    z_platform = q[2] + (R @ rig.platform_com)[2]
    n_z = bv.barrel_rotation[:, 2, 2]            # z component of each leg axis
    l = inverse_kinematics(q, rig)
    z_barrel = rig.base_joints[:, 2] + rig.barrel_com * n_z
    z_rod = rig.base_joints[:, 2] + (l - rig.rod_com) * n_z
    V = rig.gravity * (rig.platform_mass * z_platform
                       + np.sum(rig.barrel_mass * z_barrel) + np.sum(rig.rod_mass * z_rod))
    return float(T), float(V)
