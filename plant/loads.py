"""Static loads on the cylinders that the rig's description alone gives: the
supply's stall force and the forces holding the platform level, which the
scenario checks and the orifice law's constants both need."""

from __future__ import annotations

import numpy as np

from .kinematics import base_points
from .parameters import GRAVITY, Cylinder, Rig
from .valves import piston_area

__all__ = ["stall_force", "level_holding_forces", "calibration_loads"]


def stall_force(cylinder: Cylinder) -> float:
    """``A_p P_s`` [N]: the largest force the supply can hold."""
    return piston_area(cylinder) * cylinder.supply_pressure_Pa


def level_holding_forces(rig: Rig, payload_mass_kg: float) -> np.ndarray:
    """Cylinder forces [N] holding the platform still at any level pose
    with a payload of ``payload_mass_kg``.

    Level, the legs are vertical (the joint circles are alike, eq. 5), so
    each piston's weight is its own cylinder's and the platform's weight less
    the counterbalance is shared so that the moments about the support's
    axes vanish (both centres of mass lie on the axis).
    """
    points = base_points(rig)
    shared = (rig.platform.mass_kg + payload_mass_kg) * GRAVITY - \
        rig.support.counterbalance_force_N
    balance = np.vstack([np.ones(3), points[:, 0], points[:, 1]])
    return np.linalg.solve(balance, [shared, 0.0, 0.0]) + rig.leg.piston_mass_kg * GRAVITY


def calibration_loads(rig: Rig) -> np.ndarray:
    """(2, 3) [N]: the cylinder loads of the loaded and the unloaded
    calibration runs, the level holding forces with
    ``rig.actuator.calibration_payload_kg`` (an :class:`OrificeActuator`;
    else the rig's payload) and with none."""
    payload = getattr(rig.actuator, "calibration_payload_kg", rig.payload.mass_kg)
    return np.array([level_holding_forces(rig, payload), level_holding_forces(rig, 0.0)])
