"""Mass properties of the rig's bodies, shared by the MultibodyPlant and the
plain inverse dynamics so both use the same numbers."""

from __future__ import annotations

import dataclasses as dc

import numpy as np

from .parameters import Rig

__all__ = ["BodyMass", "platform_mass", "cylinder_masses", "piston_masses", "solid_cylinder_inertia"]


@dc.dataclass
class BodyMass:
    """Mass [kg], centre of mass in the body frame [m], inertia about it [kg m^2]."""

    mass: float
    com: np.ndarray
    inertia: np.ndarray

    def scaled(self, factor: float) -> "BodyMass":
        return BodyMass(self.mass * factor, self.com.copy(), self.inertia * factor)


def solid_cylinder_inertia(mass: float, radius: float, length: float) -> np.ndarray:
    """Uniform solid cylinder about its centre, axis along z."""
    transverse = mass * (3.0 * radius**2 + length**2) / 12.0
    return np.diag([transverse, transverse, 0.5 * mass * radius**2])


def platform_mass(rig: Rig) -> BodyMass:
    """Platform (its inertia about its own centre of mass, Table 1 for the
    paper's) plus payload block, in the platform frame."""
    plat, pay = rig.platform, rig.payload
    m_p, m_l = plat.mass_kg, pay.mass_kg
    com_p = np.array(plat.com_m, float)
    com_l = np.array([0.0, 0.0, pay.com_height_m])
    sx, sy, sz = pay.size_m
    box = m_l / 12.0 * np.diag([sy**2 + sz**2, sx**2 + sz**2, sx**2 + sy**2])
    mass = m_p + m_l
    com = (m_p * com_p + com_l * m_l) / mass if com_p.any() else com_l * m_l / mass
    own = np.array([[plat.ixx_kg_m2, plat.ixy_kg_m2, plat.ixz_kg_m2],
                    [plat.ixy_kg_m2, plat.iyy_kg_m2, plat.iyz_kg_m2],
                    [plat.ixz_kg_m2, plat.iyz_kg_m2, plat.izz_kg_m2]])
    inertia_origin = (own + m_p * (com_p @ com_p * np.eye(3) - np.outer(com_p, com_p)) + box
                      + m_l * (com_l @ com_l * np.eye(3) - np.outer(com_l, com_l)))
    # Shift from the platform frame's origin to the composite centre of mass.
    inertia = inertia_origin - mass * (com @ com * np.eye(3) - np.outer(com, com))
    return BodyMass(mass, com, inertia)


def _leg_value(value, i: int) -> float:
    return float(value[i]) if isinstance(value, (list, tuple)) else float(value)


def cylinder_masses(rig: Rig) -> list[BodyMass]:
    """Each barrel in its frame: origin at the base joint, z along the leg."""
    leg = rig.leg
    bodies = []
    for i in range(rig.legs):
        mass = _leg_value(leg.cylinder_mass_kg, i)
        bodies.append(BodyMass(mass, np.array([0.0, 0.0, _leg_value(leg.cylinder_com_m, i)]),
                               solid_cylinder_inertia(mass, _leg_value(leg.cylinder_radius_m, i),
                                                      _leg_value(leg.cylinder_length_m, i))))
    return bodies


def piston_masses(rig: Rig) -> list[BodyMass]:
    """Each piston with its rod in its frame: origin at the rod tip (ball
    joint), z along the leg."""
    leg = rig.leg
    bodies = []
    for i in range(rig.legs):
        mass = _leg_value(leg.piston_mass_kg, i)
        bodies.append(BodyMass(mass,
                               np.array([0.0, 0.0, -_leg_value(leg.piston_com_from_tip_m, i)]),
                               solid_cylinder_inertia(mass, _leg_value(leg.piston_radius_m, i),
                                                      _leg_value(leg.piston_length_m, i))))
    return bodies
