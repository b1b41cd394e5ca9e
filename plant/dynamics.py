"""Exact inverse dynamics of the closed-chain rig (the paper's "force
computation", eqs. 13-16), in plain numpy, vectorised over time samples.

Newton-Euler per body, projected on the platform coordinates by virtual
power: the cylinder forces ``F`` satisfy

``J^T F = sum_b [ Jv_b^T m_b (a_b - g) + Jw_b^T (I_b w_dot_b + w_b x I_b w_b) ] - Q_cb``

over the platform (with payload), each barrel and each piston, where
``Jv_b = d v_b / d q_dot`` and ``Jw_b = d w_b / d q_dot`` are exact (every
velocity is linear in ``q_dot``) and ``Q_cb = [F_cb, 0, 0]`` is the
counterbalance on the support. Legs follow from :mod:`hpm.plant.legs`, which keeps
the universal joints' spin, so the result matches the MultibodyPlant.
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np

from .inertia import BodyMass, cylinder_mass, piston_mass, platform_mass
from .kinematics import angular_acceleration, angular_velocity, base_points, jacobian, rotation
from .legs import leg_motion, universal_rotation
from .parameters import GRAVITY, Rig

__all__ = ["RigDynamicsModel", "inverse_dynamics", "generalized_inertial_forces",
           "kinetic_energy", "potential_energy"]


@dc.dataclass
class RigDynamicsModel:
    """What the inverse dynamics needs to know of a rig (optionally mis-estimated)."""

    rig: Rig
    platform: BodyMass
    cylinder: BodyMass
    piston: BodyMass
    counterbalance_force: float

    @classmethod
    def from_rig(cls, rig: Rig, mass_factor: float = 1.0,
                 counterbalance_error: float = 0.0) -> "RigDynamicsModel":
        """The rig's bodies, with every mass and inertia scaled by ``mass_factor``
        and the counterbalance off by ``counterbalance_error`` [N] (a
        controller's estimate; 1 and 0 = exact)."""
        return cls(rig, platform_mass(rig).scaled(mass_factor),
                   cylinder_mass(rig).scaled(mass_factor), piston_mass(rig).scaled(mass_factor),
                   rig.support.counterbalance_force_N + counterbalance_error)


def _body_kinematics(model: RigDynamicsModel, q, q_dot, q_ddot):
    """For each body: (v_com, a_com, omega, omega_dot, R) with leading axes
    ``(..., body)``; bodies are platform, 3 barrels, 3 pistons."""
    geometry = model.rig.geometry
    rot = rotation(q[..., 1], q[..., 2])
    omega = angular_velocity(q, q_dot)
    omega_dot = angular_acceleration(q, q_dot, q_ddot)
    r_com = np.einsum("...jk,k->...j", rot, model.platform.com)
    e_z = np.array([0.0, 0.0, 1.0])
    v_plat = q_dot[..., 0, None] * e_z + np.cross(omega, r_com)
    a_plat = (q_ddot[..., 0, None] * e_z + np.cross(omega_dot, r_com)
              + np.cross(omega, np.cross(omega, r_com)))

    legs = leg_motion(q, q_dot, q_ddot, geometry)
    n, nd, ndd = legs.axes, legs.axes_dot, legs.axes_ddot
    l, ld, ldd = legs.lengths[..., None], legs.length_rates[..., None], legs.length_accels[..., None]
    d_cyl = model.cylinder.com[2]
    v_cyl, a_cyl = d_cyl * nd, d_cyl * ndd
    arm = l + model.piston.com[2]  # piston COM distance from the base joint
    v_pis = ld * n + arm * nd
    a_pis = ldd * n + 2.0 * ld * nd + arm * ndd
    r_leg = universal_rotation(legs.angles)

    v = np.concatenate([v_plat[..., None, :], v_cyl, v_pis], axis=-2)
    a = np.concatenate([a_plat[..., None, :], a_cyl, a_pis], axis=-2)
    w = np.concatenate([omega[..., None, :], legs.omega, legs.omega], axis=-2)
    wd = np.concatenate([omega_dot[..., None, :], legs.omega_dot, legs.omega_dot], axis=-2)
    r = np.concatenate([rot[..., None, :, :], r_leg, r_leg], axis=-3)
    return v, a, w, wd, r


def _masses(model: RigDynamicsModel):
    m = np.array([model.platform.mass] + [model.cylinder.mass] * 3 + [model.piston.mass] * 3)
    inertia = np.stack([model.platform.inertia] + [model.cylinder.inertia] * 3
                       + [model.piston.inertia] * 3)
    return m, inertia


def _broadcast(q, q_dot, q_ddot):
    q = np.asarray(q, float)
    q_dot = np.zeros_like(q) if q_dot is None else np.asarray(q_dot, float)
    q_ddot = np.zeros_like(q) if q_ddot is None else np.asarray(q_ddot, float)
    return np.broadcast_arrays(q, q_dot, q_ddot)


def generalized_inertial_forces(model: RigDynamicsModel, q, q_dot=None, q_ddot=None) -> np.ndarray:
    """``Q = M(q) q_ddot + N(q, q_dot) + G(q) - Q_cb`` on ``(z, alpha, beta)`` (eq. 19)."""
    q, q_dot, q_ddot = _broadcast(q, q_dot, q_ddot)
    v, a, w, wd, r = _body_kinematics(model, q, q_dot, q_ddot)
    del v
    m, inertia_body = _masses(model)
    inertia = np.einsum("...bij,bjk,...blk->...bil", r, inertia_body, r)
    gravity = np.array([0.0, 0.0, -GRAVITY])
    force = m[:, None] * (a - gravity)
    torque = (np.einsum("...bij,...bj->...bi", inertia, wd)
              + np.cross(w, np.einsum("...bij,...bj->...bi", inertia, w)))
    # Velocity Jacobians: the body velocities at unit q_dot (they are linear in it).
    unit = np.broadcast_to(np.eye(3), q.shape[:-1] + (3, 3))
    q_rep = np.broadcast_to(q[..., None, :], unit.shape)
    jv, _, jw, _, _ = _body_kinematics(model, q_rep, unit, np.zeros_like(unit))
    # jv[..., j, b, :] = d v_b / d q_dot_j
    gen = (np.einsum("...jbk,...bk->...j", jv, force) + np.einsum("...jbk,...bk->...j", jw, torque))
    gen[..., 0] -= model.counterbalance_force
    return gen


def inverse_dynamics(model: RigDynamicsModel, q, q_dot=None, q_ddot=None) -> np.ndarray:
    """Cylinder forces ``F [N]`` (along each leg, extending positive) that make
    the platform follow ``(q, q_dot, q_ddot)``: ``F = J^-T Q`` (eqs. 13-16, 19)."""
    q, q_dot, q_ddot = _broadcast(q, q_dot, q_ddot)
    gen = generalized_inertial_forces(model, q, q_dot, q_ddot)
    jac_t = np.swapaxes(jacobian(q, model.rig.geometry), -1, -2)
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
    """Gravity plus counterbalance potential [J] (zero at z = 0, base joints)."""
    q = np.asarray(q, float)
    geometry = model.rig.geometry
    rot = rotation(q[..., 1], q[..., 2])
    z_plat = q[..., 0] + np.einsum("...k,k->...", rot[..., 2, :], model.platform.com)
    legs = leg_motion(q, None, None, geometry)
    z_base = base_points(geometry)[:, 2]
    z_cyl = z_base + model.cylinder.com[2] * legs.axes[..., 2]
    z_pis = z_base + (legs.lengths + model.piston.com[2]) * legs.axes[..., 2]
    return (GRAVITY * (model.platform.mass * z_plat + model.cylinder.mass * z_cyl.sum(-1)
                       + model.piston.mass * z_pis.sum(-1))
            - model.counterbalance_force * q[..., 0])
