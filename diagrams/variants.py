"""One builder per control system of the paper's Fig. 9.

(a) ``velocity``: velocity control (eqs. 25, 27 with ``u_1 = 0``);
(b) ``velocity_force``: with computed force (eq. 24);
(c) ``ccpm``: with cross-coupled pre-compensation (eq. 29);
(d) ``ccpm_force``: CCPM and computed force.

Each block is added by its Fig. 9 name and wired as in the figure; the
``Diagram`` built here is the one that is drawn, simulated and logged. The
blocks are fast from inside (precomputed over the run's horizon, or Drake
primitives), never by another wiring.
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np
from pydrake.geometry import MeshcatVisualizer, MeshcatVisualizerParams
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import Multiplexer, VectorLogSink

from hpm.plant.dynamics import RigDynamicsModel
from hpm.plant.errors import excerpt
from hpm.plant.parameters import Scenario
from hpm.plant.scenario import validate_scenario
from hpm.systems.ccpm import CCPM
from hpm.systems.contour import ContourError, contour_errors
from hpm.systems.hydraulics import saturate
from hpm.systems.inverse_dynamics import InverseDynamics
from hpm.systems.inverse_kinematics import InverseKinematics
from hpm.systems.tables import SampledMotion
from hpm.systems.trajectories import Trajectory, check_rig_and_path
from hpm.systems.trajectory_source import TrajectorySource
from hpm.systems.valve_law import ValveLaw

from .registry import ControllerEntry, controller_entry, controller_name, register_controller
from .rig import RigBlocks, add_rig

__all__ = [
    "check_rig_and_path",
    "LoopSignals",
    "CONTROLLERS",
    "FIG9_BLOCKS",
    "LOG_SIGNALS",
    "controller_name",
    "ClosedLoop",
    "build_loop",
    "build_velocity",
    "build_velocity_force",
    "build_ccpm",
    "build_ccpm_force",
    "build_controller",
]

# The paper's four; every registered controller: registry.controllers().
CONTROLLERS = ("velocity", "velocity_force", "ccpm", "ccpm_force")
FIG9_BLOCKS = ("trajectory_source", "inverse_kinematics", "inverse_dynamics", "contour_error",
               "ccpm", "valve_law", "hydraulic_actuator", "stroke_sensors", "plant")
# Logged signals, one sink behind a multiplexer. The setpoints are the
# time-only blocks' own precomputed samples, taken after the run; the
# platform and piston states come from the plant's state, the cylinder force
# from the actuator's (RigBlocks.cylinder_force).
LOG_SIGNALS = ("plant_state", "measured_lengths", "valve_command", "actuator_force")


@dc.dataclass
class LoopSignals:
    """What a closed loop logged, one row per controller sample from t = 0,
    by name and unit: the run log's columns."""

    time_s: np.ndarray              # (n,)
    desired_pose: np.ndarray        # (n, k) q_d in the rig's coordinates [m, rad]
    pose: np.ndarray                # (n, k) q
    desired_lengths_m: np.ndarray   # (n, legs)
    lengths_m: np.ndarray           # (n, legs)
    measured_lengths_m: np.ndarray  # (n, legs), as the sensors held them
    valve_command_V: np.ndarray     # (n, legs), saturated at the valve's range
    commanded_V: np.ndarray         # (n, legs), as the controller computed them
    computed_force_N: np.ndarray    # (n, legs), zero where the variant has none
    cylinder_force_N: np.ndarray    # (n, legs)
    contour_error_m: np.ndarray     # (n, legs), of the actual lengths


@dc.dataclass
class ClosedLoop:
    """A built closed loop: its diagram, its Fig. 9 blocks by name, its log.

    The diagram's default context is the loop's consistent initial state:
    the rig at rest at the trajectory's first pose, the sensors holding its
    reading, and (at Simulator initialization) the computer's first command
    held and the actuators in its steady state. ``Simulator(loop.diagram)``
    runs it as it is; :meth:`signals` reads the log of a context it ran."""

    name: str
    diagram: Diagram
    rig: RigBlocks
    blocks: dict
    motion: SampledMotion
    scenario: Scenario
    log: VectorLogSink | None = None
    # Sizes of the logged signals (LOG_SIGNALS), in the log's columns.
    log_sizes: tuple = ()
    visualizer: MeshcatVisualizer | None = None

    @property
    def trajectory(self) -> Trajectory:
        return self.motion.trajectory

    @property
    def initial_pose(self) -> np.ndarray:
        """The platform's coordinates at rest where the run starts: the
        trajectory's first pose."""
        return self.motion.trajectory.evaluate(0.0)[0]

    def make_simulator(self, context=None) -> Simulator:
        """A Simulator of the loop (from its default context unless one is
        given), initialized."""
        simulator = Simulator(self.diagram, context)
        simulator.Initialize()
        return simulator

    def signals(self, context, until: float | None = None) -> LoopSignals:
        """The logged signals in ``context`` (the diagram's, after a run) up
        to ``until`` [s] (default the context's time)."""
        if self.log is None:
            raise RuntimeError(f"controller '{self.name}' was built without its log "
                               "(with_logs=False)")
        c = self.scenario.controller
        period = c.sample_period_s
        reached = context.get_time() if until is None else until
        sink = self.log.FindLog(context)
        times, values = sink.sample_times(), sink.data().T
        # One row per sample instant (a sink may record t = 0 twice: keep the first).
        _, keep = np.unique(np.round(times / period).astype(int), return_index=True)
        keep = keep[:int(np.floor(reached / period + 1e-9)) + 1]
        t, values = times[keep], values[keep]
        state, measured, commanded, force = np.split(values, np.cumsum(self.log_sizes)[:-1],
                                                     axis=1)
        model = self.rig.model
        pose, piston = state @ model.platform_selector().T, state @ model.stroke_selector().T
        legs, k = piston.shape[1] // 2, pose.shape[1] // 2
        lengths = piston[:, :legs]
        motion, desired, computed = self.setpoints_at(np.round(t / period).astype(int))
        return LoopSignals(
            time_s=t, desired_pose=motion[:, :k], pose=pose[:, :k], desired_lengths_m=desired,
            lengths_m=lengths, measured_lengths_m=measured,
            valve_command_V=saturate(commanded, self.scenario.rig.valve.command_limit_V),
            commanded_V=commanded, computed_force_N=computed,
            cylinder_force_N=self.rig.cylinder_force(force, piston[:, legs:]),
            contour_error_m=contour_errors(self.trajectory, self.scenario.rig, t,
                                           lengths, c.ccpm.contour_window_s))

    def block(self, name: str):
        """The Fig. 9 block ``name``; a KeyError lists the blocks this loop has."""
        try:
            return self.blocks[name]
        except KeyError:
            raise KeyError(f"controller '{self.name}' has no block {name!r}; it has "
                           f"{sorted(self.blocks)}") from None

    @property
    def valve_law(self) -> ValveLaw:
        return self.blocks["valve_law"]

    def setpoints_at(self, sample_index: np.ndarray):
        """What the source, inverse kinematics and inverse dynamics output for
        samples ``k``: ``(motion (n, 3 k), lengths (n, legs), force (n, legs))``
        (zero force where the variant has none)."""
        k = np.asarray(sample_index, int)
        lengths = self.blocks["inverse_kinematics"].table("desired_lengths")[k]
        force = (self.blocks["inverse_dynamics"].table("computed_force")[k]
                 if "inverse_dynamics" in self.blocks else np.zeros(lengths.shape))
        return self.motion.motions[k], lengths, force


def build_loop(name: str, trajectory: Trajectory, scenario: Scenario, *, with_force: bool,
               with_ccpm: bool, duration: float | None = None, time_step: float | None = None,
               with_logs: bool = True, meshcat=None) -> ClosedLoop:
    """The Fig. 9 closed loop: the rig (``plant``, ``hydraulic_actuator``,
    ``stroke_sensors``) and the rig computer's blocks, wired as in the figure.

    Parameters
    ----------
    name : str
        The diagram's name.
    trajectory : Trajectory
        The desired path.
    scenario : Scenario
        Rig, controller and simulation parameters.
    with_force : bool
        Add ``inverse_dynamics`` feeding the valve law (variants b, d).
    with_ccpm : bool
        Add ``contour_error`` and ``ccpm`` between the inverse kinematics
        and the valve law (variants c, d).
    duration : float, optional
        The run's horizon [s] (default ``simulation.duration_s``): the
        time-only blocks precompute their samples up to it; past it the
        source holds its last sample.
    time_step : float, optional
        The plant step [s] (default ``simulation.time_step_s``).
    with_logs : bool
        Add the run log (``log_signals`` -> ``run_log``).
    meshcat : Meshcat, optional
        Add a visualizer publishing every sample.
    """
    validate_scenario(scenario, f"scenario '{excerpt(scenario.name)}'")
    check_rig_and_path(scenario, trajectory)
    c = scenario.controller
    period = c.sample_period_s
    dt = scenario.simulation.time_step_s if time_step is None else time_step
    horizon = scenario.simulation.duration_s if duration is None else float(duration)
    # The computer's work for sample k runs half a plant step before its
    # command is due at t_k + computation delay, so the spool picks it up at
    # that step. Off the step grid on purpose: an event one rounding error
    # before a step instead of on it would pick the command up a step early.
    offset = c.computation_delay_s - 0.5 * dt
    builder = DiagramBuilder()
    rig = add_rig(builder, scenario, time_step=dt, initial_pose=trajectory.evaluate(0.0)[0])
    motion = SampledMotion(trajectory, period, horizon)
    blocks = {"plant": rig.plant, "hydraulic_actuator": rig.actuator,
              "stroke_sensors": rig.sensors}

    source = blocks["trajectory_source"] = builder.AddNamedSystem(
        "trajectory_source", TrajectorySource(motion))
    ik = blocks["inverse_kinematics"] = builder.AddNamedSystem(
        "inverse_kinematics", InverseKinematics(scenario.rig, motion))
    builder.Connect(source.get_output_port_desired_motion(), ik.get_input_port_desired_motion())
    law = blocks["valve_law"] = builder.AddNamedSystem("valve_law", ValveLaw(
        c, with_force=with_force, offset=offset))
    builder.Connect(ik.get_output_port_desired_lengths(), law.get_input_port_desired_lengths())
    measured = rig.sensors.get_output_port_measured_lengths()
    builder.Connect(measured, law.get_input_port_measured_lengths())
    if with_force:
        _add_computed_force(builder, blocks, scenario, motion)
    if with_ccpm:
        _add_ccpm(builder, blocks, trajectory, scenario, horizon, offset)
    else:
        builder.Connect(ik.get_output_port_desired_length_rates(),
                        law.get_input_port_velocity_command())
    builder.Connect(law.get_output_port_valve_command(), rig.valve_command_input())
    log, sizes = _add_log(builder, rig, law, period) if with_logs else (None, ())
    visualizer = None
    if meshcat is not None:
        visualizer = MeshcatVisualizer.AddToBuilder(
            builder, rig.scene_graph(builder), meshcat,
            MeshcatVisualizerParams(publish_period=period))
    diagram = builder.Build()
    diagram.set_name(name)
    # The computer's first command, for the actuator's default state; the
    # valve law's hold takes it at Simulator initialization.
    context = diagram.CreateDefaultContext()
    rig.actuator.configure_initial_command(law.compute(law.GetMyContextFromRoot(context)))
    return ClosedLoop(name, diagram, rig, blocks, motion, scenario, log=log, log_sizes=sizes,
                      visualizer=visualizer)


def _add_computed_force(builder, blocks: dict, scenario: Scenario, motion) -> None:
    """``inverse_dynamics`` on the desired motion, feeding the valve law (eq. 24)."""
    c = scenario.controller
    model = RigDynamicsModel.from_rig(scenario.rig, c.mass_estimate_factor,
                                      c.counterbalance_error_N)
    force = blocks["inverse_dynamics"] = builder.AddNamedSystem(
        "inverse_dynamics", InverseDynamics(model, motion))
    builder.Connect(blocks["trajectory_source"].get_output_port_desired_motion(),
                    force.get_input_port_desired_motion())
    builder.Connect(force.get_output_port_computed_force(),
                    blocks["valve_law"].get_input_port_computed_force())


def _add_ccpm(builder, blocks: dict, trajectory, scenario: Scenario, horizon: float,
              offset: float) -> None:
    """``contour_error`` of the measured lengths and ``ccpm`` (eq. 29) between
    the inverse kinematics and the valve law."""
    c = scenario.controller
    period = c.sample_period_s
    # Of the held reading, worked out when the CCPM forms the command.
    contour = blocks["contour_error"] = builder.AddNamedSystem("contour_error", ContourError(
        trajectory, scenario.rig, window=c.ccpm.contour_window_s, period=period,
        horizon=horizon, hold=True))
    builder.Connect(blocks["stroke_sensors"].get_output_port_measured_lengths(),
                    contour.get_input_port_measured_lengths())
    ccpm = blocks["ccpm"] = builder.AddNamedSystem("ccpm", CCPM(c.ccpm, period,
                                                                legs=scenario.rig.legs,
                                                                offset=offset))
    builder.Connect(blocks["inverse_kinematics"].get_output_port_desired_length_rates(),
                    ccpm.get_input_port_desired_length_rates())
    builder.Connect(contour.get_output_port_contour_error(), ccpm.get_input_port_contour_error())
    builder.Connect(ccpm.get_output_port_velocity_command(),
                    blocks["valve_law"].get_input_port_velocity_command())


def _add_log(builder, rig: RigBlocks, law: ValveLaw, period: float):
    """The run log (``log_signals`` -> ``run_log``) and the sizes of its signals."""
    outputs = {"plant_state": rig.plant.get_state_output_port(),
               "measured_lengths": rig.sensors.get_output_port_measured_lengths(),
               "valve_command": law.get_output_port_valve_command(),
               "actuator_force": rig.actuator_force_output()}
    ports = [outputs[signal] for signal in LOG_SIGNALS]
    sizes = tuple(p.size() for p in ports)
    mux = builder.AddNamedSystem("log_signals", Multiplexer(list(sizes)))
    for i, port in enumerate(ports):
        builder.Connect(port, mux.get_input_port(i))
    log = builder.AddNamedSystem("run_log", VectorLogSink(mux.get_output_port().size(), period))
    builder.Connect(mux.get_output_port(), log.get_input_port())
    return log, sizes


def build_velocity(trajectory: Trajectory, scenario: Scenario, **kw) -> ClosedLoop:
    """(a) velocity control."""
    return build_loop("velocity", trajectory, scenario, with_force=False, with_ccpm=False, **kw)


def build_velocity_force(trajectory: Trajectory, scenario: Scenario, **kw) -> ClosedLoop:
    """(b) velocity control with computed force."""
    return build_loop("velocity_force", trajectory, scenario, with_force=True, with_ccpm=False,
                      **kw)


def build_ccpm(trajectory: Trajectory, scenario: Scenario, **kw) -> ClosedLoop:
    """(c) velocity control with cross-coupled pre-compensation."""
    return build_loop("ccpm", trajectory, scenario, with_force=False, with_ccpm=True, **kw)


def build_ccpm_force(trajectory: Trajectory, scenario: Scenario, **kw) -> ClosedLoop:
    """(d) velocity control with CCPM and computed force."""
    return build_loop("ccpm_force", trajectory, scenario, with_force=True, with_ccpm=True, **kw)


_RIG = ("valve_law", "hydraulic_actuator", "stroke_sensors", "plant")
VELOCITY_BLOCKS = ("trajectory_source", "inverse_kinematics", *_RIG)
for _entry in (
        ControllerEntry("velocity", "(a) velocity", "tab:blue", VELOCITY_BLOCKS,
                        build_velocity, alias="a"),
        ControllerEntry("velocity_force", "(b) velocity + computed force", "tab:orange",
                        ("trajectory_source", "inverse_kinematics", "inverse_dynamics", *_RIG),
                        build_velocity_force, alias="b"),
        ControllerEntry("ccpm", "(c) CCPM", "tab:green",
                        ("trajectory_source", "inverse_kinematics", "contour_error", "ccpm",
                         *_RIG), build_ccpm, alias="c"),
        ControllerEntry("ccpm_force", "(d) CCPM + computed force", "tab:red", FIG9_BLOCKS,
                        build_ccpm_force, alias="d")):
    register_controller(_entry)


def build_controller(name: str, trajectory: Trajectory, scenario: Scenario, **kw) -> ClosedLoop:
    """The closed loop of the registered controller ``name`` (or alias)."""
    return controller_entry(name).build(trajectory, scenario, **kw)
