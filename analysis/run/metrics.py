"""Error indices of a run, as pure functions of its log."""

from __future__ import annotations

import numpy as np

from .log import RunLog

__all__ = ["tracking_errors", "pose_errors", "pose_iae", "iae_mm_s", "max_abs_error_mm", "contour_iae_mm_s",
           "max_contour_error_mm", "rms_command_V", "saturated_share", "end_stop_contact",
           "run_metrics", "IDENTITY_FIELDS", "METRIC_FIELDS", "PER_LEG"]

# A length within this of a stroke limit [m] counts as touching the end stop:
# SAP's limit constraint is stiff but compliant, a contact settles within
# micrometres of the limit, and no tracked path comes this close.
END_STOP_TOLERANCE_M = 1e-4

# What run_metrics gives: the run's identity, then each metric, one value per
# leg (PER_LEG) or one, and its type.
PER_LEG = "per leg"
IDENTITY_FIELDS = ("controller", "trajectory", "scenario", "duration_s")
METRIC_FIELDS = {
    "iae_mm_s": (PER_LEG, float), "max_abs_error_mm": (PER_LEG, float),
    "contour_iae_mm_s": (1, float), "max_contour_error_mm": (1, float),
    "max_abs_command_V": (PER_LEG, float), "rms_command_V": (PER_LEG, float),
    "saturated_share": (PER_LEG, float), "end_stop_contact": (PER_LEG, bool),
}


def tracking_errors(log: RunLog) -> np.ndarray:
    """``e = l_ref - l`` [m] per leg at every logged row."""
    return log.per_leg("l{i}_ref_m") - log.per_leg("l{i}_m")


def _sample_period(log: RunLog) -> float:
    return float(np.median(np.diff(log.t)))


def iae_mm_s(log: RunLog) -> np.ndarray:
    """eq. 31: ``sum_{k=1..N} |e(t_k)| T_s`` per cylinder [mm s], rows after t = 0."""
    return np.abs(tracking_errors(log)[1:]).sum(axis=0) * _sample_period(log) * 1e3


def pose_errors(log: RunLog) -> np.ndarray:
    """The platform's tracking error in its own coordinates, desired less
    actual, at every logged row (units of the coordinates: m, rad)."""
    return log.columns(*log.desired_pose_columns) - log.columns(*log.pose_columns)


def pose_iae(log: RunLog) -> np.ndarray:
    """eq. 31's sum on :func:`pose_errors`, per coordinate [m s, rad s], rows
    after t = 0."""
    return np.abs(pose_errors(log)[1:]).sum(axis=0) * _sample_period(log)


def max_abs_error_mm(log: RunLog) -> np.ndarray:
    return np.abs(tracking_errors(log)).max(axis=0) * 1e3


def contour_iae_mm_s(log: RunLog) -> float:
    """``sum_{k=1..N} |E_r(t_k)| T_s`` [mm s]: the IAE of the contour error's length."""
    return float(np.linalg.norm(log.per_leg("er{i}_m")[1:], axis=1).sum() * _sample_period(log)
                 * 1e3)


def max_contour_error_mm(log: RunLog) -> float:
    return float(np.linalg.norm(log.per_leg("er{i}_m"), axis=1).max() * 1e3)


def rms_command_V(log: RunLog) -> np.ndarray:
    """Per cylinder, the RMS valve command [V] over the rows after t = 0
    (those eq. 31 sums): the valve effort."""
    u = log.per_leg("u{i}_V")[1:]
    return np.sqrt(np.mean(u ** 2, axis=0))


def saturated_share(log: RunLog) -> np.ndarray:
    """Per cylinder, the share of logged samples whose controller command
    lay beyond the valve's range, so the valve got the clipped one."""
    command = log.per_leg("u{i}_cmd_V")
    return np.mean(np.abs(command) > log.command_limit_V, axis=0)


def end_stop_contact(log: RunLog) -> np.ndarray:
    """Per cylinder, whether its length reached an end stop (within
    ``END_STOP_TOLERANCE_M``) at any logged sample."""
    lengths = log.per_leg("l{i}_m")
    low, high = (np.asarray(limit, float) for limit in log.stroke_limits_m)
    return np.any((lengths <= low + END_STOP_TOLERANCE_M)
                  | (lengths >= high - END_STOP_TOLERANCE_M), axis=0)


def run_metrics(log: RunLog) -> dict:
    """The run's identity and every metric of :data:`METRIC_FIELDS`, in that order."""
    u = log.per_leg("u{i}_V")
    return {
        "controller": log.controller,
        "trajectory": log.trajectory,
        "scenario": log.scenario,
        "plant_model": log.plant,
        "duration_s": log.duration_s,
        "iae_mm_s": iae_mm_s(log).tolist(),
        "max_abs_error_mm": max_abs_error_mm(log).tolist(),
        "contour_iae_mm_s": contour_iae_mm_s(log),
        "max_contour_error_mm": max_contour_error_mm(log),
        "max_abs_command_V": np.abs(u).max(axis=0).tolist(),
        "rms_command_V": rms_command_V(log).tolist(),
        "saturated_share": saturated_share(log).tolist(),
        "end_stop_contact": end_stop_contact(log).tolist(),
    }
