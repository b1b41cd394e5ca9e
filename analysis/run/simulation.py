"""Closed-loop simulation of one controller on one trajectory: returns its log."""

from __future__ import annotations

import dataclasses as dc
import time

import numpy as np

from hpm.diagrams.variants import build_controller, check_rig_and_path, controller_name
from hpm.plant.errors import KinematicsError, excerpt
from hpm.plant.kinematics import forward_kinematics, mechanism, singularity, workspace_margins
from hpm.plant.multibody import constraint_gaps
from hpm.plant.parameters import ReducedPlant, Scenario
from hpm.plant.scenario import validate_scenario
from hpm.systems.trajectories import Trajectory, TrajectoryError, resolve_trajectory

from ..errors import SimulationError
from ..output.drawing import figure_dot
from .log import RunLog, log_columns

__all__ = ["simulate", "run_log", "check_trajectory", "RunGuard"]

def check_trajectory(trajectory: Trajectory, scenario: Scenario, duration: float,
                     samples_per_second: int = 200) -> None:
    """Sample the whole desired path against the stroke limits, forward
    kinematics and the distance from singularity; raise naming the first
    violation (cylinder, time, length or margin)."""
    check_rig_and_path(scenario, trajectory)
    rig = mechanism(scenario.rig)
    t = np.linspace(0.0, duration, int(duration * samples_per_second) + 1)
    q, _, _ = trajectory.evaluate(t)
    if not np.all(np.isfinite(q)):
        k = int(np.argmax(~np.all(np.isfinite(q), axis=-1)))
        raise TrajectoryError(f"trajectory '{trajectory.name}': non-finite pose at t = {t[k]:.3f} s")
    m = workspace_margins(q, rig)
    # The first violation in time, whichever limit it is.
    outside = (m["stroke_low"] < 0.0) | (m["stroke_high"] < 0.0)
    singular, margin, says = singularity(q, rig)
    bad_time = np.any(outside, axis=-1) | singular
    if np.any(bad_time):
        k = int(np.argmax(bad_time))
        if np.any(outside[k]):
            i = int(np.argmax(outside[k]))
            low, high = rig.min_lengths[i], rig.max_lengths[i]
            bound = low if m["stroke_low"][k, i] < 0.0 else high
            raise TrajectoryError(
                f"trajectory '{trajectory.name}': cylinder {i + 1} length {m['lengths'][k, i]:.4f} m "
                f"at t = {t[k]:.3f} s is outside the stroke [{low:g}, {high:g}] m "
                f"(limit {bound:g} m)")
        raise TrajectoryError(f"trajectory '{trajectory.name}': at t = {t[k]:.3f} s "
                              f"{says(margin[k])} (too near a singularity)")
    # Forward kinematics must follow the path continuously, every 0.1 s.
    q_prev = q[0]
    for k in range(0, len(t), max(1, samples_per_second // 10)):
        q_fk = forward_kinematics(m["lengths"][k], rig, q_guess=q_prev)
        if np.max(np.abs(q_fk - q[k])) > 1e-6:
            raise TrajectoryError(f"trajectory '{trajectory.name}': forward kinematics at "
                                  f"t = {t[k]:.3f} s jumps to another assembly mode")
        q_prev = q_fk


def simulate(controller: str, trajectory, scenario: Scenario, duration: float | None = None, *,
             time_step: float | None = None, meshcat=None, progress=None) -> RunLog:
    """Run ``controller`` (a registered name or alias: ``velocity``,
    ``velocity_force``, ``ccpm``, ``ccpm_force`` or ``a``-``d``) on
    ``trajectory`` (1, 2 or a :class:`Trajectory`) for ``duration`` [s]
    (default the scenario's), in Drake's Simulator from the loop's default
    context: the platform at rest at the trajectory's first pose, the
    actuators balanced for the first command
    (:class:`hpm.diagrams.variants.ClosedLoop`). The scenario is checked
    first, as a scenario file is. The log keeps the drawings of the diagram
    that ran (``RunLog.figure_dot``, ``RunLog.diagram_dot``).
    ``progress(t, duration)``, when given, is called after each stretch of
    simulated time [s]."""
    validate_scenario(scenario, f"scenario '{excerpt(scenario.name)}'")
    name = controller_name(controller)
    traj = resolve_trajectory(trajectory)
    duration = scenario.simulation.duration_s if duration is None else float(duration)
    if not (np.isfinite(duration) and duration > 0):
        raise ValueError(f"duration = {duration!r}: must be a finite number of seconds > 0")
    start = time.perf_counter()
    check_trajectory(traj, scenario, duration)
    loop = build_controller(name, traj, scenario, time_step=time_step, duration=duration,
                            meshcat=meshcat)
    drawings = {"diagram_dot": loop.diagram.GetGraphvizString(max_depth=1),
                "figure_dot": figure_dot(loop.diagram)}
    simulator = loop.make_simulator()
    built = time.perf_counter()
    if loop.visualizer is not None:
        loop.visualizer.StartRecording()
    failure = _advance(simulator, loop, RunGuard(loop.rig.model, scenario), duration, progress)
    advanced = time.perf_counter()
    if loop.visualizer is not None:
        loop.visualizer.StopRecording()
        loop.visualizer.PublishRecording()
    log = dc.replace(run_log(loop, simulator.get_context()), **drawings)
    log.timings = {"build_s": built - start, "advance_s": advanced - built,
                   "total_s": time.perf_counter() - start}
    if failure is not None:
        log.partial = True
        raise SimulationError(log.duration_s, failure, log)
    log.duration_s = duration
    return log


def run_log(loop, context) -> RunLog:
    """The run log of ``loop`` (a :class:`~hpm.diagrams.variants.ClosedLoop`)
    from ``context`` (its diagram's, after Drake's Simulator ran it): the
    :func:`~hpm.analysis.run.log.log_columns` table of its rig up to the
    context's time, with the limits its metrics are judged against (the end
    stops as the geometry gives them: one pair for all legs, or per leg)."""
    s = loop.signals(context)
    rig = loop.scenario.rig
    geometry, m = rig.geometry, mechanism(rig)
    data = np.column_stack([s.time_s, s.desired_pose, s.pose, s.desired_lengths_m, s.lengths_m,
                            s.measured_lengths_m, s.valve_command_V, s.commanded_V,
                            s.computed_force_N, s.cylinder_force_N, s.contour_error_m])
    return RunLog(loop.name, loop.trajectory.name, loop.scenario.name, context.get_time(), data,
                  command_limit_V=rig.valve.command_limit_V,
                  stroke_limits_m=(geometry.min_length_m, geometry.max_length_m),
                  changes=tuple(loop.scenario.changes), resolved_scenario=loop.scenario,
                  path=loop.trajectory, names=log_columns(m.coordinates, m.units, m.legs),
                  plant=type(loop.scenario.simulation.plant).__name__)


def _advance(simulator, loop, guard: "RunGuard", duration: float, progress) -> str | None:
    """Advance to ``duration`` in stretches of the guard's interval, checking
    after each; what stopped the run, or None."""
    context = simulator.get_context()
    plant_context = loop.rig.model.plant.GetMyContextFromRoot(context)
    sensors = loop.rig.sensors
    # Check times k * interval, not a running sum: a sum of 0.1 s steps
    # falls short of 10 s and adds a check.
    n_checks = max(1, int(np.ceil(duration / guard.interval - 1e-9)))
    for k in range(1, n_checks + 1):
        t_check = duration if k == n_checks else k * guard.interval
        try:
            simulator.AdvanceTo(t_check)
        except RuntimeError as err:
            return f"the simulator stopped: {str(err).splitlines()[0]}"
        failure = guard.check(plant_context, sensors.get_output_port_measured_lengths()
                              .Eval(sensors.GetMyContextFromRoot(context)))
        if progress is not None:
            progress(t_check, duration)
        if failure is not None:
            return failure
    return None


class RunGuard:
    """Checks made every ``simulation.guard_interval_s`` of simulated time:
    a finite plant state, ball constraints closed within
    ``simulation.max_constraint_gap_m`` (the MultibodyPlant's; the reduced
    plant closes its chains exactly and stops itself near a singular pose),
    and forward kinematics of the measured lengths solvable."""

    def __init__(self, model, scenario: Scenario):
        self.model = model
        self.rig = mechanism(scenario.rig)
        self.max_gap = scenario.simulation.max_constraint_gap_m
        self.interval = scenario.simulation.guard_interval_s
        self.constrained = not isinstance(scenario.simulation.plant, ReducedPlant)

    def check(self, plant_context, measured_lengths) -> str | None:
        state = self.model.plant.GetPositionsAndVelocities(plant_context)
        if not np.all(np.isfinite(state)):
            return "the plant state is not finite"
        gaps = constraint_gaps(self.model, plant_context) if self.constrained else np.zeros(1)
        if np.max(gaps) > self.max_gap:
            i = int(np.argmax(gaps))
            return (f"ball constraint of cylinder {i + 1} open by {gaps[i]:.3e} m "
                    f"(bound simulation.max_constraint_gap_m = {self.max_gap:g} m)")
        # Started from the plant's own pose, Newton needs a step or two; a
        # nanometre is solvable enough for a guard.
        guess = (self.model.platform_selector() @ state)[:self.rig.dof]
        try:
            forward_kinematics(measured_lengths, self.rig, q_guess=guess, tol=1e-9)
        except KinematicsError as err:
            return f"forward kinematics of the measured lengths failed: {err}"
        return None
