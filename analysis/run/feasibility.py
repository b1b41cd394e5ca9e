"""Runs that finish but could not do what was asked: warnings, not errors.

A desired path can ask for more than the valves can command (the paper's own
trajectory 2 does on cylinder 1), and a finished run can spend much of its
time saturated or on an end stop. Neither is refused; each is reported.
"""

from __future__ import annotations

import numpy as np

from hpm.plant.dynamics import RigDynamicsModel, inverse_dynamics
from hpm.plant.kinematics import length_rates
from hpm.plant.parameters import Scenario

from .metrics import end_stop_contact, saturated_share

__all__ = ["WARN_SHARE", "desired_command_share", "trajectory_warnings", "run_warnings"]

# Share of samples above which a saturated command is worth a warning.
WARN_SHARE = 0.05


def desired_command_share(trajectory, scenario: Scenario, duration: float,
                          chunk: int = 4096, max_samples: int = 20_001) -> np.ndarray:
    """Per cylinder, the share of controller samples at which following the
    desired path exactly needs a valve command beyond its limit: eq. 23's
    ``|k1 l_dot + k2 F|`` with the exact inverse-dynamics force ``F``.

    Runs longer than ``max_samples`` samples are judged on that many evenly
    spaced instants (an estimate within about 1 % of the share)."""
    c, valve = scenario.controller, scenario.rig.valve
    samples = int(np.floor(duration / c.sample_period_s + 1e-9)) + 1
    t = (np.arange(samples) * c.sample_period_s if samples <= max_samples
         else np.linspace(0.0, duration, max_samples))
    model = RigDynamicsModel.from_rig(scenario.rig)
    k1 = np.asarray(valve.k1_V_per_mm_s) * 1e3  # V per m/s
    k2 = np.asarray(valve.k2_V_per_N)
    over = np.zeros(3)
    for start in range(0, len(t), chunk):
        q, q_dot, q_ddot = trajectory.evaluate(t[start:start + chunk])
        rates = length_rates(q, q_dot, scenario.rig)
        force = inverse_dynamics(model, q, q_dot, q_ddot)
        over += (np.abs(k1 * rates + k2 * force) > valve.command_limit_V).sum(axis=0)
    return over / len(t)


def _cylinders(shares) -> tuple[str, str]:
    """("cylinders 1, 3", "20 %, 8 %") of the cylinders above :data:`WARN_SHARE`."""
    over = [(i, s) for i, s in enumerate(shares) if s is not None and s > WARN_SHARE]
    word = "cylinder" if len(over) == 1 else "cylinders"
    return (f"{word} {', '.join(str(i + 1) for i, _ in over)}",
            ", ".join(f"{s:.0%}" for _, s in over)) if over else ("", "")


def trajectory_warnings(trajectory, scenario: Scenario, duration: float) -> list[str]:
    """A line when the desired path asks more than the valves can command
    of some cylinder in more than :data:`WARN_SHARE` of its samples."""
    which, shares = _cylinders(desired_command_share(trajectory, scenario, duration))
    if not which:
        return []
    return [f"trajectory '{trajectory.name}' on '{scenario.name}' needs more than the valve's "
            f"{scenario.rig.valve.command_limit_V:g} V on {which} ({shares} of samples): "
            "the run will lag there"]


def run_warnings(metrics: dict, log) -> list[str]:
    """Lines for a finished run that was saturated in more than
    :data:`WARN_SHARE` of its samples or touched an end stop (from
    ``metrics``, else from the log)."""
    share = metrics.get("saturated_share")
    share = saturated_share(log).tolist() if share is None else share
    contact = metrics.get("end_stop_contact")
    contact = end_stop_contact(log).tolist() if contact is None else contact
    name = f"{log.controller} on trajectory {log.trajectory} ({log.scenario})"
    lines = []
    which, shares = _cylinders(share)
    if which:
        lines.append(f"{name}: the valve command of {which} was saturated in {shares} of samples")
    hits = [str(i + 1) for i, hit in enumerate(contact) if hit]
    if hits:
        lines.append(f"{name}: {'cylinder' if len(hits) == 1 else 'cylinders'} "
                     f"{', '.join(hits)} reached an end stop")
    return lines
