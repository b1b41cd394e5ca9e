"""The valve's linear law (eq. 23), ``u = k1 v + k2 F``, from whichever way
the scenario describes the valve: the paper's calibrated constants
(:class:`~hpm.plant.parameters.Valve`) or a rated flow with its pressure drop
(:class:`~hpm.plant.parameters.RatedValve`, whose docstring gives the
derivation and its assumption). Every user of the valve's constants (the
plant's actuator, the calibration, the feasibility of a motion) takes them
from :func:`linear_valve`."""

from __future__ import annotations

import dataclasses as dc
import math

import numpy as np

from .parameters import Cylinder, RatedValve, Rig, Valve, per_leg

__all__ = ["LinearValve", "piston_area", "linear_valve", "rig_valve"]

MM = 1e-3  # [m] per mm
L_MIN = 1e-3 / 60.0  # [m^3/s] per l/min


@dc.dataclass(frozen=True)
class LinearValve:
    """Eq. 23's constants per leg and what bounds the law: ``k1`` [V s/m],
    ``k2`` [V/N] (also as the scenario writes them, ``k1_V_per_mm_s``),
    the command range ``command_limit`` [V] and the piston ``area`` [m^2]."""

    k1_V_per_mm_s: np.ndarray
    k2: np.ndarray
    command_limit: float
    area: float

    @property
    def k1(self) -> np.ndarray:
        """[V s/m]"""
        return self.k1_V_per_mm_s / MM

    @property
    def flow_limit(self) -> np.ndarray:
        """The valve's flow at full command against no load [m^3/s] per leg,
        ``A u_max / k1``: what it is rated for at this supply (a
        :class:`RatedValve`'s ``Q_N sqrt(P_s / dp_N)``)."""
        return self.area * self.command_limit / self.k1

    def command(self, rates, forces) -> np.ndarray:
        """Eq. 23's command [V] for leg rates [m/s] and forces [N] ``(..., N)``."""
        return self.k1 * rates + self.k2 * forces


def piston_area(cylinder: Cylinder) -> float:
    """The equal-area piston's area ``A = pi bore^2 / 4`` [m^2]."""
    return math.pi * cylinder.bore_m**2 / 4.0


def linear_valve(valve, cylinder: Cylinder, legs: int) -> LinearValve:
    """Eq. 23's constants of ``valve`` (a :class:`Valve` or a
    :class:`RatedValve`) on ``cylinder``, for ``legs`` legs. A rated valve's
    are the chord of its full-command orifice characteristic
    (:class:`RatedValve`): ``k1 = A u_max / Q_0`` with ``Q_0 = Q_N sqrt(P_s
    / dp_N)``, ``k2 = u_max / (A P_s)``."""
    area = piston_area(cylinder)
    if isinstance(valve, Valve):
        k1 = np.asarray(valve.k1_V_per_mm_s, float)
        k2 = np.asarray(valve.k2_V_per_N, float)
    elif isinstance(valve, RatedValve):
        limit, supply = valve.command_limit_V, cylinder.supply_pressure_Pa
        no_load_flow = (np.array(per_leg(valve.rated_flow_l_min, legs)) * L_MIN
                        * math.sqrt(supply / valve.rated_pressure_drop_Pa))
        k1 = area * limit / no_load_flow * MM
        k2 = np.full(legs, limit / (area * supply))
    else:
        raise TypeError(f"a valve is a Valve or a RatedValve, not {type(valve).__name__}")
    for array in (k1, k2):
        array.setflags(write=False)
    return LinearValve(k1, k2, float(valve.command_limit_V), area)


def rig_valve(rig: Rig) -> LinearValve:
    """:func:`linear_valve` of the rig's own valve and cylinders."""
    return linear_valve(rig.valve, rig.cylinder, rig.legs)
