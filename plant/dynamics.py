"""Exact inverse dynamics of the closed-chain rig (the paper's "force
computation", eqs. 13-16), in plain numpy, vectorised over time samples, for
any rig of N legs.

Newton-Euler per body, projected on the rig's coordinates by virtual
power: the leg forces ``F`` satisfy

``J^T F = sum_b [ Jv_b^T m_b (a_b - g) + Jw_b^T (I_b w_dot_b + w_b x I_b w_b) ] - Q_cb``

over the platform (with payload), each barrel and each piston, where
``Jv_b = d v_b / d q_dot`` and ``Jw_b = d w_b / d q_dot`` are exact (every
velocity is linear in ``q_dot``) and ``Q_cb`` is the counterbalance on the
paper's support (on ``z``). Legs follow from :mod:`hpm.plant.legs`, which
keeps the universal joints' spin, so the result matches the MultibodyPlant.
The same sum gives the rig's mass matrix and bias, ``M(q) q_ddot + h(q,
q_dot) = J^T F`` (:func:`mass_matrix`, :func:`bias`).
"""

from __future__ import annotations

import dataclasses as dc
import functools

import numpy as np

from .inertia import BodyMass, cylinder_masses, piston_masses, platform_mass
from .kinematics import (Mechanism, angular_acceleration, angular_velocity, base_points,
                         jacobian, mechanism, orientation)
from .legs import leg_motion
from .parameters import GRAVITY, Rig, Support

__all__ = ["RigDynamicsModel", "inverse_dynamics", "generalized_inertial_forces",
           "mass_matrix", "bias", "kinetic_energy", "potential_energy"]


@dc.dataclass
class RigDynamicsModel:
    """What the inverse dynamics needs to know of a rig (optionally mis-estimated)."""

    rig: Rig
    platform: BodyMass
    cylinders: list      # BodyMass per leg
    pistons: list        # BodyMass per leg
    counterbalance_force: float
    mechanism: Mechanism = dc.field(default=None, repr=False)

    def __post_init__(self):
        if self.mechanism is None:
            self.mechanism = mechanism(self.rig)

    @classmethod
    def from_rig(cls, rig: Rig, mass_factor: float = 1.0,
                 counterbalance_error: float = 0.0) -> "RigDynamicsModel":
        """The rig's bodies, with every mass and inertia scaled by ``mass_factor``
        and the counterbalance off by ``counterbalance_error`` [N] (a
        controller's estimate; 1 and 0 = exact). A rig without the paper's
        support has no counterbalance."""
        support = (rig.support.counterbalance_force_N + counterbalance_error
                   if isinstance(rig.support, Support) else 0.0)
        return cls(rig, platform_mass(rig).scaled(mass_factor),
                   [b.scaled(mass_factor) for b in cylinder_masses(rig)],
                   [b.scaled(mass_factor) for b in piston_masses(rig)], support)


def _sum(terms):
    """``t0 + t1 + ...`` without a leading zero (which could turn a -0.0 to +0.0)."""
    return functools.reduce(lambda a, b: a + b, terms)


def _body_kinematics(model: RigDynamicsModel, q, q_dot, q_ddot):
    """For each body: (v_com, a_com, omega, omega_dot, R) with leading axes
    ``(..., body)``; bodies are the platform, the N barrels, the N pistons."""
    m = model.mechanism
    rot = orientation(q, m)
    omega = angular_velocity(q, q_dot, m)
    omega_dot = angular_acceleration(q, q_dot, q_ddot, m)
    r_com = np.einsum("...jk,k->...j", rot, model.platform.com)
    axes = np.eye(3)
    v_centre = _sum(q_dot[..., index, None] * axes[axis] for index, axis in m.translations)
    a_centre = _sum(q_ddot[..., index, None] * axes[axis] for index, axis in m.translations)
    v_plat = v_centre + np.cross(omega, r_com)
    a_plat = a_centre + np.cross(omega_dot, r_com) + np.cross(omega, np.cross(omega, r_com))

    legs = leg_motion(q, q_dot, q_ddot, m)
    n, nd, ndd = legs.axes, legs.axes_dot, legs.axes_ddot
    l, ld, ldd = legs.lengths[..., None], legs.length_rates[..., None], legs.length_accels[..., None]
    d_cyl = np.array([b.com[2] for b in model.cylinders])[:, None]
    v_cyl, a_cyl = d_cyl * nd, d_cyl * ndd
    arm = l + np.array([b.com[2] for b in model.pistons])[:, None]  # piston COM from the base
    v_pis = ld * n + arm * nd
    a_pis = ldd * n + 2.0 * ld * nd + arm * ndd
    r_leg = legs.rotations

    v = np.concatenate([v_plat[..., None, :], v_cyl, v_pis], axis=-2)
    a = np.concatenate([a_plat[..., None, :], a_cyl, a_pis], axis=-2)
    w = np.concatenate([omega[..., None, :], legs.omega, legs.omega], axis=-2)
    wd = np.concatenate([omega_dot[..., None, :], legs.omega_dot, legs.omega_dot], axis=-2)
    r = np.concatenate([rot[..., None, :, :], r_leg, r_leg], axis=-3)
    return v, a, w, wd, r


def _masses(model: RigDynamicsModel):
    bodies = [model.platform, *model.cylinders, *model.pistons]
    return np.array([b.mass for b in bodies]), np.stack([b.inertia for b in bodies])


def _broadcast(q, q_dot, q_ddot):
    q = np.asarray(q, float)
    q_dot = np.zeros_like(q) if q_dot is None else np.asarray(q_dot, float)
    q_ddot = np.zeros_like(q) if q_ddot is None else np.asarray(q_ddot, float)
    return np.broadcast_arrays(q, q_dot, q_ddot)


def _velocity_jacobians(model: RigDynamicsModel, q):
    """``(jv, jw, r)``: the bodies' velocities and angular velocities at unit
    ``q_dot`` (every velocity is linear in it), ``jv[..., j, b, :] = d v_b /
    d q_dot_j``, and the bodies' orientations."""
    dof = model.mechanism.dof
    unit = np.broadcast_to(np.eye(dof), q.shape[:-1] + (dof, dof))
    q_rep = np.broadcast_to(q[..., None, :], unit.shape)
    jv, _, jw, _, r = _body_kinematics(model, q_rep, unit, np.zeros_like(unit))
    return jv, jw, r


def generalized_inertial_forces(model: RigDynamicsModel, q, q_dot=None, q_ddot=None) -> np.ndarray:
    """``Q = M(q) q_ddot + N(q, q_dot) + G(q) - Q_cb`` on the rig's coordinates (eq. 19)."""
    q, q_dot, q_ddot = _broadcast(q, q_dot, q_ddot)
    v, a, w, wd, r = _body_kinematics(model, q, q_dot, q_ddot)
    del v
    m, inertia_body = _masses(model)
    inertia = np.einsum("...bij,bjk,...blk->...bil", r, inertia_body, r)
    gravity = np.array([0.0, 0.0, -GRAVITY])
    force = m[:, None] * (a - gravity)
    torque = (np.einsum("...bij,...bj->...bi", inertia, wd)
              + np.cross(w, np.einsum("...bij,...bj->...bi", inertia, w)))
    jv, jw, _ = _velocity_jacobians(model, q)
    gen = (np.einsum("...jbk,...bk->...j", jv, force) + np.einsum("...jbk,...bk->...j", jw, torque))
    if not model.mechanism.free:
        gen[..., 0] -= model.counterbalance_force
    return gen


def mass_matrix(model: RigDynamicsModel, q) -> np.ndarray:
    """The rig's mass matrix ``M(q)`` in its coordinates, ``(..., k, k)``:
    ``sum_b Jv_b^T m_b Jv_b + Jw_b^T I_b Jw_b`` over the platform and the legs'
    bodies (the kinetic energy is ``q_dot^T M q_dot / 2``)."""
    q = np.asarray(q, float)
    jv, jw, r = _velocity_jacobians(model, q)
    m, inertia_body = _masses(model)
    r = r[..., 0, :, :, :]  # the same at every unit speed
    inertia = np.einsum("...bij,bjk,...blk->...bil", r, inertia_body, r)
    return (np.einsum("...ibk,b,...jbk->...ij", jv, m, jv)
            + np.einsum("...ibk,...bkl,...jbl->...ij", jw, inertia, jw))


def bias(model: RigDynamicsModel, q, q_dot=None) -> np.ndarray:
    """The rig's bias ``h(q, q_dot)``: velocity products, gravity and the
    counterbalance, so that ``M(q) q_ddot + h = J^T F``."""
    return generalized_inertial_forces(model, q, q_dot, None)


def inverse_dynamics(model: RigDynamicsModel, q, q_dot=None, q_ddot=None) -> np.ndarray:
    """Leg forces ``F [N]`` (along each leg, extending positive) that make
    the platform follow ``(q, q_dot, q_ddot)``: ``F = J^-T Q`` (eqs. 13-16, 19)."""
    q, q_dot, q_ddot = _broadcast(q, q_dot, q_ddot)
    gen = generalized_inertial_forces(model, q, q_dot, q_ddot)
    jac_t = np.swapaxes(jacobian(q, model.mechanism), -1, -2)
    return np.linalg.solve(jac_t, gen[..., None])[..., 0]


def kinetic_energy(model: RigDynamicsModel, q, q_dot) -> np.ndarray:
    """Total kinetic energy [J] of platform and legs."""
    q, q_dot, q_ddot = _broadcast(q, q_dot, None)
    v, _, w, _, r = _body_kinematics(model, q, q_dot, q_ddot)
    m, inertia_body = _masses(model)
    inertia = np.einsum("...bij,bjk,...blk->...bil", r, inertia_body, r)
    return 0.5 * (np.einsum("b,...bk,...bk->...", m, v, v)
                  + np.einsum("...bi,...bij,...bj->...", w, inertia, w))


def potential_energy(model: RigDynamicsModel, q) -> np.ndarray:
    """Gravity plus counterbalance potential [J] (zero with every centre of
    mass at z = 0)."""
    q = np.asarray(q, float)
    m = model.mechanism
    rot = orientation(q, m)
    z_plat = (m.translation_columns(q)[..., 2]
              + np.einsum("...k,k->...", rot[..., 2, :], model.platform.com))
    legs = leg_motion(q, None, None, m)
    z_base = base_points(m)[:, 2]
    d_cyl = np.array([b.com[2] for b in model.cylinders])
    d_pis = np.array([b.com[2] for b in model.pistons])
    z_cyl = z_base + d_cyl * legs.axes[..., 2]
    z_pis = z_base + (legs.lengths + d_pis) * legs.axes[..., 2]
    m_cyl = np.array([b.mass for b in model.cylinders])
    m_pis = np.array([b.mass for b in model.pistons])
    counterbalance = 0.0 if m.free else model.counterbalance_force * q[..., 0]
    return (GRAVITY * (model.platform.mass * z_plat + (m_cyl * z_cyl).sum(-1)
                       + (m_pis * z_pis).sum(-1)) - counterbalance)
