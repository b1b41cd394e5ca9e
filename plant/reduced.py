"""The rig's forward dynamics in its own coordinates, compiled (numba).

``M(q) q_ddot + h(q, q_dot) = J(q)^T F`` (eq. 19) for any rig of N legs on the
paper's support or none: the formulation of :mod:`hpm.plant.dynamics`
(Newton-Euler per body projected on the rig's coordinates by virtual power,
the universal joints' spin kept), evaluated at one state in plain loops, so
that a plant step costs microseconds. :mod:`hpm.plant.dynamics` stays the
vectorised form the controllers' tables use; the tests hold this one to it
and to Drake's open tree.

Per body ``b`` (the platform with its payload, each barrel, each piston):
``M += m Jv^T Jv + Jw^T I Jw`` and ``h += Jv^T m (a0 - g) + Jw^T (I w0_dot + w
x I w)``, where ``Jv = d v / d q_dot``, ``Jw = d w / d q_dot`` and ``a0``,
``w0_dot`` are the accelerations at ``q_ddot = 0``. A leg's axis ``n``
(unit, base joint to platform joint) turns at ``n_dot = (I - n n^T) a_dot /
l``; its barrel's angular velocity is ``n x n_dot`` plus the spin the
universal joint imposes, ``(u.n)(u.(n x n_dot)) / (1 - (u.n)^2)`` about ``n``
for the joint's first axis ``u`` (:mod:`hpm.plant.legs`).

The step (:func:`step_from_terms`) is the one Drake's SAP takes for the
MultibodyPlant: forces at the step's start, the stroke damping ``D`` the
plant applies on the legs' rates over the step (the MultibodyPlant's stroke
joints move at those, its ball constraints holding their lengths to the
platform's), ``(M + dt J^T D J)(v - q_dot) = dt (J^T (F - D (J q_dot + dt/2
J_dot q_dot)) - h)``, then the end stops, then ``q += dt v``.
"""

from __future__ import annotations

import dataclasses as dc
import math

import numpy as np
from numba import njit

from .dynamics import RigDynamicsModel
from .kinematics import Mechanism
from .parameters import GRAVITY, Geometry

__all__ = ["ReducedRig", "reduced_rig", "mass_and_bias", "forward_dynamics", "step",
           "step_from_terms", "limit_compliance", "dynamics_terms", "joint_state",
           "singularity_measure", "warm"]

_CACHE = True  # compiled once per machine, then loaded from __pycache__

# Drake's SAP limit constraints (sap_driver.cc): a limit joins the problem
# when it lies within this many steps' travel of the stroke.
LIMIT_WINDOW_STEPS = 2.0
# ... their stiffness [N/m], whose bound on the compliance R is far below
# the near-rigid one at a 1 ms step.
LIMIT_STIFFNESS = 1.0e12


@dc.dataclass(frozen=True)
class ReducedRig:
    """A rig as the compiled kernels take it: ``data``, a tuple of arrays
    (the legs' joints and universal-joint frames, every body's mass,
    centre of mass and inertia, the counterbalance, gravity), and the sizes.
    Build it with :func:`reduced_rig`."""

    data: tuple
    dof: int
    legs: int
    free: bool
    # The singularity limit: |det J| below it on the paper's geometry, the
    # scaled Jacobian's condition number above it on another.
    singular_limit: float
    by_determinant: bool
    mechanism: Mechanism = dc.field(repr=False, compare=False, default=None)

    @property
    def piston_masses(self) -> np.ndarray:
        """Each leg's piston mass [kg] (N)."""
        return self.data[7][:, 1]

    @property
    def axisymmetric(self) -> bool:
        """Whether every barrel and piston is symmetric about its leg (the
        kernel then needs no joint angles for their inertia)."""
        return bool(self.data[13])


def _axisymmetric(inertia) -> bool:
    """``diag(t, t, a)``: a body symmetric about its z axis (the leg's), whose
    inertia in world is ``t I + (a - t) n n^T`` whatever it spins by."""
    return bool(inertia[0, 0] == inertia[1, 1] and not np.any(inertia - np.diag(np.diag(inertia))))


def reduced_rig(model: RigDynamicsModel) -> ReducedRig:
    """The compiled kernels' view of ``model`` (its rig's exact bodies, or a
    controller's estimate of them)."""
    m: Mechanism = model.mechanism
    legs = m.legs
    frames = m.joint_frames
    frames = np.broadcast_to(np.eye(3), (legs, 3, 3)) if frames is None else frames
    leg_mass = np.array([[c.mass, p.mass] for c, p in zip(model.cylinders, model.pistons)])
    leg_com = np.array([[c.com[2], p.com[2]] for c, p in zip(model.cylinders, model.pistons)])
    leg_inertia = np.array([[c.inertia, p.inertia]
                            for c, p in zip(model.cylinders, model.pistons)])
    scale = np.ones(m.dof)
    scale[len(m.translations):] = 1.0 / m.radius
    data = (np.int64(1 if m.free else 0), np.ascontiguousarray(m.base, float),
            np.ascontiguousarray(m.platform, float), np.ascontiguousarray(frames, float),
            float(model.platform.mass), np.ascontiguousarray(model.platform.com, float),
            np.ascontiguousarray(model.platform.inertia, float), leg_mass, leg_com,
            np.ascontiguousarray(leg_inertia, float),
            0.0 if m.free else float(model.counterbalance_force), float(GRAVITY), scale,
            np.int64(1 if all(_axisymmetric(i) for i in leg_inertia.reshape(-1, 3, 3)) else 0))
    geometry = m.geometry
    by_determinant = isinstance(geometry, Geometry)
    limit = (geometry.min_abs_det_jacobian if by_determinant
             else geometry.max_condition_number)
    return ReducedRig(data, m.dof, legs, m.free, float(limit), by_determinant, m)


@njit(cache=_CACHE)
def _platform(free, q, qd, rot, centre, jc, jw, omega, omega_dot0):
    """The platform's orientation ``rot`` and origin ``centre``, the
    Jacobians of the origin's velocity ``jc`` and of the angular velocity
    ``jw`` (3, k), the angular velocity and the angular acceleration at
    ``q_ddot = 0``."""
    jc[:, :] = 0.0
    jw[:, :] = 0.0
    if free == 0:
        centre[0], centre[1], centre[2] = 0.0, 0.0, q[0]
        # q = (z, alpha, beta), R = R_y(beta) R_x(alpha) (eq. 5).
        ca, sa, cb, sb = math.cos(q[1]), math.sin(q[1]), math.cos(q[2]), math.sin(q[2])
        rot[0, 0], rot[0, 1], rot[0, 2] = cb, sb * sa, sb * ca
        rot[1, 0], rot[1, 1], rot[1, 2] = 0.0, ca, -sa
        rot[2, 0], rot[2, 1], rot[2, 2] = -sb, cb * sa, cb * ca
        jc[2, 0] = 1.0
        jw[0, 1], jw[2, 1] = cb, -sb       # d alpha turns about R_y(beta) e_x
        jw[1, 2] = 1.0                     # d beta about e_y
        ad, bd = qd[1], qd[2]
        omega_dot0[0], omega_dot0[1], omega_dot0[2] = -ad * bd * sb, 0.0, -ad * bd * cb
    else:
        # q = (x, y, z, roll, pitch, yaw), R = R_z(yaw) R_y(pitch) R_x(roll).
        centre[0], centre[1], centre[2] = q[0], q[1], q[2]
        cr, sr = math.cos(q[3]), math.sin(q[3])
        cp, sp = math.cos(q[4]), math.sin(q[4])
        cy, sy = math.cos(q[5]), math.sin(q[5])
        rot[0, 0], rot[0, 1], rot[0, 2] = cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr
        rot[1, 0], rot[1, 1], rot[1, 2] = sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr
        rot[2, 0], rot[2, 1], rot[2, 2] = -sp, cp * sr, cp * cr
        jc[0, 0], jc[1, 1], jc[2, 2] = 1.0, 1.0, 1.0
        jw[0, 3], jw[1, 3], jw[2, 3] = cy * cp, sy * cp, -sp   # d roll about R_z R_y e_x
        jw[0, 4], jw[1, 4] = -sy, cy                            # d pitch about R_z e_y
        jw[2, 5] = 1.0                                          # d yaw about e_z
        rd, pd, yd = qd[3], qd[4], qd[5]
        omega_dot0[0] = rd * (-sy * cp * yd - cy * sp * pd) - pd * cy * yd
        omega_dot0[1] = rd * (cy * cp * yd - sy * sp * pd) - pd * sy * yd
        omega_dot0[2] = -rd * cp * pd
    k = q.shape[0]
    for r in range(3):
        s = 0.0
        for j in range(k):
            s += jw[r, j] * qd[j]
        omega[r] = s


@njit(cache=_CACHE)
def _cross(a, b, out):
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


@njit(cache=_CACHE)
def _point(jc, jw, omega, omega_dot0, p, jp, a0, work):
    """A point at offset ``p`` from the platform's origin: ``jp = jc + jw x p``
    (3, k) and its acceleration at ``q_ddot = 0``, ``w0_dot x p + w x (w x p)``."""
    k = jc.shape[1]
    for j in range(k):
        wx, wy, wz = jw[0, j], jw[1, j], jw[2, j]
        jp[0, j] = jc[0, j] + wy * p[2] - wz * p[1]
        jp[1, j] = jc[1, j] + wz * p[0] - wx * p[2]
        jp[2, j] = jc[2, j] + wx * p[1] - wy * p[0]
    _cross(omega, p, work)
    _cross(omega, work, a0)
    _cross(omega_dot0, p, work)
    a0[0] += work[0]
    a0[1] += work[1]
    a0[2] += work[2]


@njit(cache=_CACHE)
def _rotate_inertia(rot, inertia, out, work):
    """``R I R^T`` into ``out`` (3, 3)."""
    for r in range(3):
        for c in range(3):
            s = 0.0
            for t in range(3):
                s += rot[r, t] * inertia[t, c]
            work[r, c] = s
    for r in range(3):
        for c in range(3):
            s = 0.0
            for t in range(3):
                s += work[r, t] * rot[c, t]
            out[r, c] = s


@njit(cache=_CACHE)
def _add_body(mass_matrix, bias, jv, jw, a0, omega, omega_dot0, mass, inertia, gravity, ij):
    """One body's share of ``M`` and ``h``; ``inertia`` in world axes about
    its centre of mass; ``ij`` (3, k) work."""
    k = jv.shape[1]
    for r in range(3):
        for j in range(k):
            ij[r, j] = inertia[r, 0] * jw[0, j] + inertia[r, 1] * jw[1, j] + inertia[r, 2] * jw[2, j]
    for a in range(k):
        for b in range(a, k):
            s = mass * (jv[0, a] * jv[0, b] + jv[1, a] * jv[1, b] + jv[2, a] * jv[2, b])
            s += jw[0, a] * ij[0, b] + jw[1, a] * ij[1, b] + jw[2, a] * ij[2, b]
            mass_matrix[a, b] += s
            if b != a:
                mass_matrix[b, a] += s
    # Torque I w0_dot + w x (I w); force m (a0 - g) with g = -gravity e_z.
    iw0 = inertia[0, 0] * omega[0] + inertia[0, 1] * omega[1] + inertia[0, 2] * omega[2]
    iw1 = inertia[1, 0] * omega[0] + inertia[1, 1] * omega[1] + inertia[1, 2] * omega[2]
    iw2 = inertia[2, 0] * omega[0] + inertia[2, 1] * omega[1] + inertia[2, 2] * omega[2]
    t0 = (inertia[0, 0] * omega_dot0[0] + inertia[0, 1] * omega_dot0[1]
          + inertia[0, 2] * omega_dot0[2] + omega[1] * iw2 - omega[2] * iw1)
    t1 = (inertia[1, 0] * omega_dot0[0] + inertia[1, 1] * omega_dot0[1]
          + inertia[1, 2] * omega_dot0[2] + omega[2] * iw0 - omega[0] * iw2)
    t2 = (inertia[2, 0] * omega_dot0[0] + inertia[2, 1] * omega_dot0[1]
          + inertia[2, 2] * omega_dot0[2] + omega[0] * iw1 - omega[1] * iw0)
    f0, f1, f2 = mass * a0[0], mass * a0[1], mass * (a0[2] + gravity)
    for a in range(k):
        bias[a] += (jv[0, a] * f0 + jv[1, a] * f1 + jv[2, a] * f2
                    + jw[0, a] * t0 + jw[1, a] * t1 + jw[2, a] * t2)


@njit(cache=_CACHE)
def _leg_inertia(axisymmetric, rot, inertia, n, out, work):
    """A leg body's inertia in world axes: ``R I R^T``, or for an
    axisymmetric body ``t I + (a - t) n n^T``."""
    if axisymmetric == 0:
        _rotate_inertia(rot, inertia, out, work)
        return
    t, a = inertia[0, 0], inertia[2, 2]
    for r in range(3):
        for c in range(3):
            out[r, c] = (a - t) * n[r] * n[c]
        out[r, r] += t


@njit(cache=_CACHE)
def _leg_frame(frame, n, rot):
    """The barrel's orientation ``F R_x(t0) R_y(t1)`` whose z axis is ``n``,
    ``F`` the universal joint's frame (legs.py), without angles."""
    nf0 = frame[0, 0] * n[0] + frame[1, 0] * n[1] + frame[2, 0] * n[2]
    nf1 = frame[0, 1] * n[0] + frame[1, 1] * n[1] + frame[2, 1] * n[2]
    nf2 = frame[0, 2] * n[0] + frame[1, 2] * n[1] + frame[2, 2] * n[2]
    c1 = math.sqrt(nf1 * nf1 + nf2 * nf2)
    s1 = nf0
    s0, c0 = -nf1 / c1, nf2 / c1
    # R_x(t0) R_y(t1) = [[c1, 0, s1], [s0 s1, c0, -s0 c1], [-c0 s1, s0, c0 c1]].
    u00, u01, u02 = c1, 0.0, s1
    u10, u11, u12 = s0 * s1, c0, -s0 * c1
    u20, u21, u22 = -c0 * s1, s0, c0 * c1
    for r in range(3):
        f0, f1, f2 = frame[r, 0], frame[r, 1], frame[r, 2]
        rot[r, 0] = f0 * u00 + f1 * u10 + f2 * u20
        rot[r, 1] = f0 * u01 + f1 * u11 + f2 * u21
        rot[r, 2] = f0 * u02 + f1 * u12 + f2 * u22


@njit(cache=_CACHE)
def _leg_axis(vector, ja, acc, qd, i, jac, lengths, rates, axes, axes_dot, accels, jn, ndd0):
    """Leg ``i`` of vector ``L`` (base joint to platform joint), whose joint
    point moves by ``ja`` (3, k) and accelerates by ``acc`` at ``q_ddot = 0``:
    its length, axis ``n``, J's row (eqs. 8-9, 16), rate, ``n_dot`` and its
    Jacobian ``jn = (I - n n^T) Ja / l``, and at ``q_ddot = 0`` ``l_ddot``
    (eq. 11) and ``n_ddot`` (``ndd0``)."""
    k = qd.shape[0]
    length = math.sqrt(vector[0] * vector[0] + vector[1] * vector[1] + vector[2] * vector[2])
    n0, n1, n2 = vector[0] / length, vector[1] / length, vector[2] / length
    axes[i, 0], axes[i, 1], axes[i, 2] = n0, n1, n2
    lengths[i] = length
    rate = 0.0
    for j in range(k):
        row = n0 * ja[0, j] + n1 * ja[1, j] + n2 * ja[2, j]
        jac[i, j] = row
        rate += row * qd[j]
        jn[0, j] = (ja[0, j] - n0 * row) / length
        jn[1, j] = (ja[1, j] - n1 * row) / length
        jn[2, j] = (ja[2, j] - n2 * row) / length
    rates[i] = rate
    nd = axes_dot[i]
    for r in range(3):
        s = 0.0
        for j in range(k):
            s += jn[r, j] * qd[j]
        nd[r] = s
    # The joint point's acceleration less what the length and the turn of
    # the axis take.
    l_ddot0 = (n0 * acc[0] + n1 * acc[1] + n2 * acc[2]
               + length * (nd[0] * nd[0] + nd[1] * nd[1] + nd[2] * nd[2]))
    accels[i] = l_ddot0
    ndd0[0] = (acc[0] - l_ddot0 * n0 - 2.0 * rate * nd[0]) / length
    ndd0[1] = (acc[1] - l_ddot0 * n1 - 2.0 * rate * nd[1]) / length
    ndd0[2] = (acc[2] - l_ddot0 * n2 - 2.0 * rate * nd[2]) / length


@njit(cache=_CACHE)
def _leg_body(body, offset, length, rate, accel, n, nd, row, jn, ndd0, jv, a0):
    """A leg's barrel (``body`` 0: its centre of mass ``offset`` along the
    axis ``n`` from the fixed base joint) or piston (1: at ``l + offset``,
    ``offset < 0`` from the rod tip): its velocity Jacobian ``jv`` (3, k) and
    its acceleration ``a0`` at ``q_ddot = 0``; ``row`` is the leg's row of J."""
    k = jn.shape[1]
    if body == 0:
        for r in range(3):
            for j in range(k):
                jv[r, j] = offset * jn[r, j]
            a0[r] = offset * ndd0[r]
        return
    arm = length + offset
    for r in range(3):
        for j in range(k):
            jv[r, j] = n[r] * row[j] + arm * jn[r, j]
        a0[r] = accel * n[r] + 2.0 * rate * nd[r] + arm * ndd0[r]


@njit(cache=_CACHE)
def _leg_spin(frame, n, nd, ndd0, jn, wl, wl_dot0, jwl, work):
    """The barrel's angular velocity ``wl``, its Jacobian ``jwl`` (3, k) and
    its acceleration at ``q_ddot = 0``: ``n x n_dot`` plus the universal
    joint's spin ``s n``, ``s = (u.n)(u.w) / (1 - (u.n)^2)``, ``u`` the
    joint's first axis (the first column of its ``frame``)."""
    k = jn.shape[1]
    n0, n1, n2 = n[0], n[1], n[2]
    ux, uy, uz = frame[0, 0], frame[1, 0], frame[2, 0]
    un = ux * n0 + uy * n1 + uz * n2
    den = 1.0 - un * un
    _cross(n, nd, wl)
    uw = ux * wl[0] + uy * wl[1] + uz * wl[2]
    spin = un * uw / den
    for j in range(k):
        cx = n1 * jn[2, j] - n2 * jn[1, j]
        cy = n2 * jn[0, j] - n0 * jn[2, j]
        cz = n0 * jn[1, j] - n1 * jn[0, j]
        scale = un * (ux * cx + uy * cy + uz * cz) / den
        jwl[0, j] = cx + n0 * scale
        jwl[1, j] = cy + n1 * scale
        jwl[2, j] = cz + n2 * scale
    _cross(n, ndd0, work)  # d(n x n_dot)/dt at q_ddot = 0
    und = ux * nd[0] + uy * nd[1] + uz * nd[2]
    spin_dot0 = ((und * uw + un * (ux * work[0] + uy * work[1] + uz * work[2])) / den
                 + 2.0 * un * un * und * uw / (den * den))
    for r in range(3):
        wl_dot0[r] = work[r] + spin_dot0 * n[r] + spin * nd[r]
        wl[r] += spin * n[r]


@njit(cache=_CACHE)
def dynamics_terms(data, q, qd, mass_matrix, bias, jac, lengths, rates, axes, axes_dot,
                   accels):
    """``M`` (k, k), ``h`` (k), ``J`` (N, k), the legs' lengths and rates (N),
    their axes ``n`` and ``n_dot`` (N, 3) and their accelerations at ``q_ddot
    = 0`` (N, ``J_dot q_dot``) at ``(q, q_dot)``, written into the arrays
    given."""
    (free, base, plat, frames, p_mass, p_com, p_inertia, leg_mass, leg_com, leg_inertia,
     counterbalance, gravity, _, axisymmetric) = data
    k = q.shape[0]
    legs = base.shape[0]
    rot = np.empty((3, 3))
    centre = np.empty(3)
    jc = np.empty((3, k))
    jw = np.empty((3, k))
    omega = np.empty(3)
    omega_dot0 = np.empty(3)
    _platform(free, q, qd, rot, centre, jc, jw, omega, omega_dot0)
    mass_matrix[:, :] = 0.0
    bias[:] = 0.0
    jv = np.empty((3, k))
    ij = np.empty((3, k))
    a0 = np.empty(3)
    p = np.empty(3)
    work = np.empty(3)
    m33 = np.empty((3, 3))
    w33 = np.empty((3, 3))
    rl = np.empty((3, 3))

    # The platform and its payload: one body, its centre of mass at R c.
    for r in range(3):
        p[r] = rot[r, 0] * p_com[0] + rot[r, 1] * p_com[1] + rot[r, 2] * p_com[2]
    _point(jc, jw, omega, omega_dot0, p, jv, a0, work)
    _rotate_inertia(rot, p_inertia, m33, w33)
    _add_body(mass_matrix, bias, jv, jw, a0, omega, omega_dot0, p_mass, m33, gravity, ij)

    ja = np.empty((3, k))
    jn = np.empty((3, k))
    acc = np.empty(3)
    ndd0 = np.empty(3)
    wl = np.empty(3)
    wl_dot0 = np.empty(3)
    jwl = np.empty((3, k))
    for i in range(legs):
        for r in range(3):
            p[r] = rot[r, 0] * plat[i, 0] + rot[r, 1] * plat[i, 1] + rot[r, 2] * plat[i, 2]
        _point(jc, jw, omega, omega_dot0, p, ja, acc, work)
        for r in range(3):
            p[r] += centre[r] - base[i, r]  # the leg's vector L
        _leg_axis(p, ja, acc, qd, i, jac, lengths, rates, axes, axes_dot, accels, jn, ndd0)
        ax = axes[i]
        _leg_spin(frames[i], ax, axes_dot[i], ndd0, jn, wl, wl_dot0, jwl, work)
        if axisymmetric == 0:
            _leg_frame(frames[i], ax, rl)
        for body in range(2):  # the barrel, then the piston
            _leg_body(body, leg_com[i, body], lengths[i], rates[i], accels[i], ax, axes_dot[i],
                      jac[i], jn, ndd0, jv, a0)
            _leg_inertia(axisymmetric, rl, leg_inertia[i, body], ax, m33, w33)
            _add_body(mass_matrix, bias, jv, jwl, a0, wl, wl_dot0, leg_mass[i, body], m33,
                      gravity, ij)
    if free == 0:
        bias[0] -= counterbalance
    return True


@njit(cache=_CACHE)
def _cholesky_solve(a, b, x, low):
    """``a x = b`` for symmetric positive definite ``a`` (k, k) by Cholesky;
    False (``x`` untouched) when ``a`` is not positive definite."""
    k = a.shape[0]
    for i in range(k):
        for j in range(i + 1):
            s = a[i, j]
            for t in range(j):
                s -= low[i, t] * low[j, t]
            if i == j:
                if not s > 0.0:
                    return False
                low[i, i] = math.sqrt(s)
            else:
                low[i, j] = s / low[j, j]
    for i in range(k):
        s = b[i]
        for t in range(i):
            s -= low[i, t] * x[t]
        x[i] = s / low[i, i]
    for i in range(k - 1, -1, -1):
        s = x[i]
        for t in range(i + 1, k):
            s -= low[t, i] * x[t]
        x[i] = s / low[i, i]
    return True


@njit(cache=_CACHE)
def _limit_cost(a, v_star, v, jac, signs, legs_of, v_hat, compliance, active):
    """SAP's cost of the end stops' problem: ``(v - v*)^T A (v - v*) / 2 +
    sum R gamma^2 / 2``, ``gamma = max(0, (v_hat - s J_i v) / R)``."""
    k = v.shape[0]
    cost = 0.0
    for r in range(k):
        s = 0.0
        for c in range(k):
            s += a[r, c] * (v[c] - v_star[c])
        cost += 0.5 * (v[r] - v_star[r]) * s
    for c in range(active):
        impulse = _impulse(jac, v, legs_of[c], signs[c], v_hat[c], compliance[c])
        cost += 0.5 * compliance[c] * impulse * impulse
    return cost


@njit(cache=_CACHE)
def _impulse(jac, v, i, sign, v_hat, compliance):
    """An end stop's impulse ``max(0, (v_hat - s J_i v) / R)`` (SAP's limit)."""
    rate = 0.0
    for j in range(v.shape[0]):
        rate += jac[i, j] * v[j]
    return max(0.0, (v_hat - sign * rate) / compliance)


@njit(cache=_CACHE)
def _solve_limits(a, v_star, jac, signs, legs_of, v_hat, compliance, active, v):
    """Newton on SAP's convex cost with the end stops ``active`` (the limit
    of leg ``legs_of[c]``, sign ``+1`` below, ``-1`` above), from ``v*``, with
    a backtracking line search; ``v`` holds the result. The cost is a
    piecewise quadratic: once the set of stops pushing is right, one Newton
    step is exact."""
    k = v.shape[0]
    v[:] = v_star
    hessian = np.empty((k, k))
    gradient = np.empty(k)
    delta = np.empty(k)
    trial = np.empty(k)
    low = np.empty((k, k))
    scale = 0.0
    for r in range(k):
        scale = max(scale, abs(a[r, r]))
    for _ in range(100):
        for r in range(k):
            s = 0.0
            for c in range(k):
                s += a[r, c] * (v[c] - v_star[c])
                hessian[r, c] = a[r, c]
            gradient[r] = s
        for c in range(active):
            i = legs_of[c]
            impulse = _impulse(jac, v, i, signs[c], v_hat[c], compliance[c])
            if impulse > 0.0:
                for r in range(k):
                    gradient[r] -= signs[c] * jac[i, r] * impulse
                    for s_ in range(k):
                        hessian[r, s_] += jac[i, r] * jac[i, s_] / compliance[c]
        norm = 0.0
        for r in range(k):
            norm = max(norm, abs(gradient[r]))
        if norm <= 1e-14 * scale * (1.0 + max(np.max(np.abs(v)), np.max(np.abs(v_star)))):
            return True
        for r in range(k):
            gradient[r] = -gradient[r]
        if not _cholesky_solve(hessian, gradient, delta, low):
            return False
        base_cost = _limit_cost(a, v_star, v, jac, signs, legs_of, v_hat, compliance, active)
        step_size = 1.0
        for _ in range(40):
            for r in range(k):
                trial[r] = v[r] + step_size * delta[r]
            if _limit_cost(a, v_star, trial, jac, signs, legs_of, v_hat, compliance,
                           active) <= base_cost:
                break
            step_size *= 0.5
        moved = 0.0
        for r in range(k):
            moved = max(moved, abs(trial[r] - v[r]))
            v[r] = trial[r]
        if moved == 0.0:
            return True
    return True


@njit(cache=_CACHE)
def step_from_terms(mass_matrix, bias, jac, lengths, rates, accels, stroke_rates, forces, damping,
                    dt, min_lengths, max_lengths, limit_compliance, q, qd, q_next, qd_next):
    """One plant step from ``(q, q_dot)``, whose :func:`dynamics_terms` are
    given (``mass_matrix`` is overwritten; ``rates = J q_dot``, ``accels =
    J_dot q_dot``), with the leg forces ``forces`` (N) [N] held and the
    stroke damping ``damping`` (N) [N s/m] on the legs' rates over the step,
    as SAP steps the MultibodyPlant; ``stroke_rates`` (N) are those of the
    step before, which SAP's window for the end stops reads, and
    ``limit_compliance`` (N) the end stops' ``R`` [m/(N s)]. Writes
    ``q_next`` and ``q_dot_next``. Returns 0, or 1 where the mass matrix is
    not positive definite (the coordinates' own singularity).

    A leg's rate over the step is ``(l(q + dt v) - l(q)) / dt = J v + dt/2
    J_dot q_dot + O(dt^2)``: what a damper takes over a step, and what the
    MultibodyPlant's stroke joint moves at, the ball constraints holding its
    length to the platform's."""
    k = q.shape[0]
    legs = forces.shape[0]
    # (M + dt J^T D J) (v* - q_dot) = dt (J^T (F - D (J q_dot + dt/2 J_dot q_dot)) - h)
    a = mass_matrix
    rhs = np.empty(k)
    for r in range(k):
        s = -bias[r]
        for i in range(legs):
            s += jac[i, r] * (forces[i] - damping[i] * (rates[i] + 0.5 * dt * accels[i]))
        rhs[r] = dt * s
        for c in range(k):
            t = 0.0
            for i in range(legs):
                t += jac[i, r] * damping[i] * jac[i, c]
            a[r, c] += dt * t
    low = np.empty((k, k))
    change = np.empty(k)
    if not _cholesky_solve(a, rhs, change, low):
        return 1
    v_star = np.empty(k)
    for r in range(k):
        v_star[r] = qd[r] + change[r]
    # The end stops within reach of this step (SAP's window), each a
    # near-rigid limit constraint.
    signs = np.empty(2 * legs)
    legs_of = np.empty(2 * legs, np.int64)
    v_hat = np.empty(2 * legs)
    compliance = np.empty(2 * legs)
    active = 0
    for i in range(legs):
        rate_star = 0.0
        for j in range(k):
            rate_star += jac[i, j] * v_star[j]
        reach = LIMIT_WINDOW_STEPS * dt * max(abs(stroke_rates[i]), abs(rate_star))
        for side in range(2):
            gap = lengths[i] - min_lengths[i] if side == 0 else max_lengths[i] - lengths[i]
            if gap <= reach:
                signs[active], legs_of[active] = 1.0 - 2.0 * side, i
                v_hat[active] = -gap / (2.0 * dt)  # dissipation time scale = dt
                compliance[active] = limit_compliance[i]
                active += 1
    if active == 0:
        for r in range(k):
            qd_next[r] = v_star[r]
    elif not _solve_limits(a, v_star, jac, signs, legs_of, v_hat, compliance, active, qd_next):
        return 1
    for r in range(k):
        q_next[r] = q[r] + dt * qd_next[r]
    return 0


def limit_compliance(piston_masses, damping, dt: float, beta: float) -> np.ndarray:
    """The end stops' compliance ``R`` [m/(N s)] per leg, as SAP sets it for
    the MultibodyPlant's stroke joints: the near-rigid ``beta^2 / (4 pi^2)
    w`` with ``w = 1 / (m_piston + dt d)`` the stroke's own Delassus entry in
    its leg's tree (the piston slides on the barrel's axis through its
    centre of mass, so nothing else of the leg couples to it), bounded below
    by ``1 / (dt k (dt + dt))`` of the limit's stiffness ``k``."""
    w = 1.0 / (np.asarray(piston_masses, float) + dt * np.asarray(damping, float))
    return np.maximum(beta**2 / (4.0 * math.pi**2) * w,
                      1.0 / (dt * LIMIT_STIFFNESS * (2.0 * dt)))


def step(rig: "ReducedRig", q, q_dot, forces, damping, dt: float, *, beta: float = 0.1):
    """One plant step (:func:`step_from_terms`) from ``(q, q_dot)``, the end
    stops' window reading the legs' rates ``J q_dot``, with the leg
    ``forces`` (N) [N] and the stroke ``damping`` (N) [N s/m] the step applies:
    ``(q_next, q_dot_next)``; raises ``FloatingPointError`` where the mass
    matrix is not positive definite."""
    q, q_dot = np.asarray(q, float), np.asarray(q_dot, float)
    terms = _terms(rig, q, q_dot)
    m = rig.mechanism
    out = np.empty(rig.dof), np.empty(rig.dof)
    damping = np.broadcast_to(np.asarray(damping, float), rig.legs).copy()
    compliance = limit_compliance(rig.piston_masses, damping, dt, beta)
    status = step_from_terms(*terms[:5], terms[7], terms[4], np.asarray(forces, float), damping,
                             dt, m.min_lengths, m.max_lengths, compliance, q, q_dot, *out)
    if status:
        raise FloatingPointError(f"the mass matrix is not positive definite at q = {q.tolist()}")
    return out


@njit(cache=_CACHE)
def joint_state(frames, q, qd, lengths, rates, axes, axes_dot, layout, out):
    """The MultibodyPlant's state at ``(q, q_dot)`` into ``out`` (its
    positions then velocities): the coordinates' joints, each universal
    joint's angles and rates (legs.py) and each stroke, at the indices
    ``layout`` holds (per coordinate its position and velocity index, then
    per leg the universal joint's two and the stroke's)."""
    k = q.shape[0]
    for j in range(k):
        out[layout[j, 0]] = q[j]
        out[layout[j, 1]] = qd[j]
    legs = lengths.shape[0]
    for i in range(legs):
        f = frames[i]
        n0 = f[0, 0] * axes[i, 0] + f[1, 0] * axes[i, 1] + f[2, 0] * axes[i, 2]
        n1 = f[0, 1] * axes[i, 0] + f[1, 1] * axes[i, 1] + f[2, 1] * axes[i, 2]
        n2 = f[0, 2] * axes[i, 0] + f[1, 2] * axes[i, 1] + f[2, 2] * axes[i, 2]
        d0 = f[0, 0] * axes_dot[i, 0] + f[1, 0] * axes_dot[i, 1] + f[2, 0] * axes_dot[i, 2]
        d1 = f[0, 1] * axes_dot[i, 0] + f[1, 1] * axes_dot[i, 1] + f[2, 1] * axes_dot[i, 2]
        d2 = f[0, 2] * axes_dot[i, 0] + f[1, 2] * axes_dot[i, 1] + f[2, 2] * axes_dot[i, 2]
        # n in the joint's frame is (s1, -s0 c1, c0 c1).
        t1 = math.asin(min(1.0, max(-1.0, n0)))
        t0 = math.atan2(-n1, n2)
        c1 = math.sqrt(n1 * n1 + n2 * n2)
        s1, s0, c0 = n0, -n1 / c1, n2 / c1
        # n_dot = td0 (0, -c0 c1, -s0 c1) + td1 (c1, s0 s1, -c0 s1), columns
        # orthogonal of norms c1 and 1.
        td0 = (-c0 * d1 - s0 * d2) / c1
        td1 = c1 * d0 + s0 * s1 * d1 - c0 * s1 * d2
        row = layout[k + i]
        out[row[0]], out[row[1]], out[row[2]] = t0, t1, lengths[i]
        out[row[3]], out[row[4]], out[row[5]] = td0, td1, rates[i]


@njit(cache=_CACHE)
def singularity_measure(data, jac, by_determinant):
    """``|det J|`` (the paper's geometry) or the condition number of ``J``
    with its angular columns scaled by the platform joints' mean radius
    (kinematics.condition_number)."""
    scale = data[12]  # the angular columns' 1 / radius
    scaled = jac * scale
    if by_determinant:
        return abs(np.linalg.det(jac))
    values = np.linalg.svd(scaled)[1]
    if values[-1] == 0.0:
        return np.inf
    return values[0] / values[-1]


def _terms(rig: ReducedRig, q, q_dot):
    k, legs = rig.dof, rig.legs
    out = (np.empty((k, k)), np.empty(k), np.empty((legs, k)), np.empty(legs), np.empty(legs),
           np.empty((legs, 3)), np.empty((legs, 3)), np.empty(legs))
    dynamics_terms(rig.data, np.asarray(q, float), np.asarray(q_dot, float), *out)
    return out


def mass_and_bias(rig: ReducedRig, q, q_dot=None) -> tuple[np.ndarray, np.ndarray]:
    """``(M (k, k), h (k))`` at one state (:func:`hpm.plant.dynamics.mass_matrix`,
    :func:`hpm.plant.dynamics.bias`), from the compiled kernel."""
    q = np.asarray(q, float)
    terms = _terms(rig, q, np.zeros_like(q) if q_dot is None else q_dot)
    return terms[0], terms[1]


def forward_dynamics(rig: ReducedRig, q, q_dot, forces) -> np.ndarray:
    """``q_ddot = M^-1 (J^T F - h)`` at one state for leg forces ``forces`` (N) [N]."""
    mass_matrix, bias, jac = _terms(rig, q, q_dot)[:3]
    return np.linalg.solve(mass_matrix, jac.T @ np.asarray(forces, float) - bias)


def warm(rig: ReducedRig) -> None:
    """Compile the kernels for ``rig``'s sizes, or load them from the cache."""
    q = np.zeros(rig.dof)
    q[0 if not rig.free else 2] = 1.0
    _terms(rig, q, q)
