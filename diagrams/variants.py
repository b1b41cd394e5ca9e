"""One builder per control system of the paper's Fig. 9.

(a) ``velocity``: velocity control (eqs. 25, 27 with ``u_1 = 0``);
(b) ``velocity_force``: with computed force (eq. 24);
(c) ``ccpm``: with cross-coupled pre-compensation (eq. 29);
(d) ``ccpm_force``: CCPM and computed force.

Each block is added by name so the drawn diagram reads like the figure.
With a duration the builders realise the controller for speed (time-only
blocks tabulated, valve law and CCPM from Drake primitives); without, they
use the LeafSystems. Both give the same run (tests/systems/test_blocks.py).
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np
from pydrake.geometry import MeshcatVisualizer, MeshcatVisualizerParams
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import Multiplexer, VectorLogSink

from plant.dynamics import RigDynamicsModel
from plant.parameters import Geometry, Scenario
from systems.ccpm import CCPM, PrimitiveCCPM
from systems.contour import ContourError
from systems.inverse_dynamics import InverseDynamics
from systems.inverse_kinematics import InverseKinematics
from systems.tables import HeldSamples
from systems.trajectories import Trajectory
from systems.trajectory_source import TrajectorySource
from systems.valve_law import PrimitiveValveLaw, ValveLaw

from .rig import RigBlocks, add_rig

__all__ = [
    "CONTROLLERS",
    "LOG_SIGNALS",
    "LOG_SIZES",
    "ALIASES",
    "controller_name",
    "ClosedLoop",
    "build_velocity",
    "build_velocity_force",
    "build_ccpm",
    "build_ccpm_force",
    "build_controller",
]

CONTROLLERS = ("velocity", "velocity_force", "ccpm", "ccpm_force")
ALIASES = {"a": "velocity", "b": "velocity_force", "c": "ccpm", "d": "ccpm_force"}
# Logged signals, with their sizes. The setpoint side (desired motion and
# lengths, computed force) depends only on the sample time; the run log takes
# it from the same functions after the run rather than asking the Python
# blocks for it again at every sample.
LOG_SIGNALS = ("platform_state", "piston_state", "measured_lengths", "valve_command",
               "actuator_force")
LOG_SIZES = (6, 6, 3, 3, 3)


def controller_name(name: str) -> str:
    """Canonical controller name from a name or an alias ``a``-``d``."""
    key = ALIASES.get(str(name).lower(), str(name).lower())
    if key not in CONTROLLERS:
        raise ValueError(f"controller = {name!r}: must be one of {list(CONTROLLERS)} "
                         f"or an alias {sorted(ALIASES)}")
    return key


@dc.dataclass
class ClosedLoop:
    """A built closed loop and handles to its blocks and logs."""

    name: str
    diagram: Diagram
    rig: RigBlocks
    # The time-only blocks: LeafSystems evaluated at every sample, or their
    # outputs tabulated before the run and held by Drake's C++ TrajectorySource.
    source: TrajectorySource | HeldSamples
    valve_law: ValveLaw | PrimitiveValveLaw
    log: VectorLogSink | None
    ik: InverseKinematics | HeldSamples
    inverse_dynamics: InverseDynamics | HeldSamples | None = None
    contour_error: ContourError | None = None
    ccpm: CCPM | PrimitiveCCPM | None = None
    visualizer: MeshcatVisualizer | None = None
    # The time-only blocks' tables at the sample times, when tabulated
    # (:func:`_setpoint_table`).
    setpoints: dict | None = None

    def setpoints_at(self, sample_index: np.ndarray):
        """What the held source, inverse kinematics and inverse dynamics output
        for samples ``k``: ``(motion (n, 9), lengths (n, 3), force (n, 3))``
        (zero force where the variant has none)."""
        if self.setpoints is not None:
            table = {key: values[sample_index] for key, values in self.setpoints.items()}
        else:
            motion = np.hstack(self.source.trajectory.evaluate(sample_index * self.valve_law.period))
            table = _setpoint_table(motion, self.ik.geometry, None if self.inverse_dynamics is None
                                    else self.inverse_dynamics.model)
        return tuple(table[key] for key in ("desired_motion", "desired_lengths", "computed_force"))


def _setpoint_table(motions: np.ndarray, geometry: Geometry, model: RigDynamicsModel | None) -> dict:
    """The time-only blocks' outputs for desired ``motions (n, 9)``, by the
    blocks' own functions: desired motion, lengths and length rates, and the
    computed force (zero without ``model``)."""
    table = {"desired_motion": motions, **InverseKinematics.outputs(motions, geometry)}
    table["computed_force"] = (np.zeros((len(motions), 3)) if model is None
                               else InverseDynamics.outputs(motions, model)["computed_force"])
    return table


def _build(name: str, trajectory: Trajectory, scenario: Scenario, *, with_force: bool,
           with_ccpm: bool, time_step: float | None = None, with_logs: bool = True,
           duration: float | None = None, meshcat=None) -> ClosedLoop:
    """With ``duration`` [s], the blocks that depend only on time (trajectory
    source, inverse kinematics, inverse dynamics) are tabulated at the
    controller's sample times by the blocks' own functions and held by
    :class:`systems.tables.HeldSamples`: the same values, no Python callback
    per sample. Without, they are the LeafSystems, wired as in Fig. 9."""
    c = scenario.controller
    period = c.sample_period_s
    geometry = scenario.rig.geometry
    dt = scenario.simulation.time_step_s if time_step is None else time_step
    # The computer's work for sample k runs half a plant step before its
    # command is due at t_k + computation delay, so the spool picks it up at
    # that step. Off the step grid on purpose: an event one rounding error
    # before a step instead of on it would pick the command up a step early.
    offset = c.computation_delay_s - 0.5 * dt
    builder = DiagramBuilder()
    rig = add_rig(builder, scenario, time_step=dt)
    model = RigDynamicsModel.from_rig(scenario.rig, c.mass_estimate_factor) if with_force else None
    setpoints = None
    if duration is not None:
        times = np.arange(int(round(duration / period)) + 1) * period
        motions = np.hstack(trajectory.evaluate(times))
        setpoints = _setpoint_table(motions, geometry, model)
        source = builder.AddNamedSystem("trajectory_source", HeldSamples(
            period, {"desired_motion": motions}))
        ik = builder.AddNamedSystem("inverse_kinematics", HeldSamples(period, {
            key: setpoints[key] for key in ("desired_lengths", "desired_length_rates")}))
    else:
        source = builder.AddNamedSystem("trajectory_source",
                                        TrajectorySource(trajectory, sample_period=period))
        ik = builder.AddNamedSystem("inverse_kinematics", InverseKinematics(geometry))
        builder.Connect(source.GetOutputPort("desired_motion"), ik.GetInputPort("desired_motion"))
    k1 = np.asarray(c.k1_V_per_mm_s) * 1e3  # V/(mm/s) -> V/(m/s)
    law_block = ValveLaw if setpoints is None else PrimitiveValveLaw
    law = builder.AddNamedSystem("valve_law", law_block(k1, c.k2_V_per_N, c.kp_per_s, period,
                                                       with_force=with_force, offset=offset))
    builder.Connect(ik.GetOutputPort("desired_lengths"), law.get_input_port_desired_lengths())
    builder.Connect(rig.sensors.get_output_port_measured_lengths(),
                    law.get_input_port_measured_lengths())
    builder.Connect(law.get_output_port_valve_command(), rig.valve_command_input())
    outputs = {"platform_state": rig.platform_state.get_output_port(),
               "piston_state": rig.piston_state.get_output_port(),
               "measured_lengths": rig.sensors.get_output_port_measured_lengths(),
               "valve_command": law.get_output_port_valve_command(),
               "actuator_force": rig.actuator_force_output()}

    inverse_dynamics = None
    if with_force:
        if setpoints is not None:
            inverse_dynamics = builder.AddNamedSystem("inverse_dynamics", HeldSamples(
                period, {"computed_force": setpoints["computed_force"]}))
        else:
            inverse_dynamics = builder.AddNamedSystem("inverse_dynamics", InverseDynamics(model))
            builder.Connect(source.GetOutputPort("desired_motion"),
                            inverse_dynamics.GetInputPort("desired_motion"))
        builder.Connect(inverse_dynamics.GetOutputPort("computed_force"),
                        law.get_input_port_computed_force())

    contour = ccpm = None
    if with_ccpm:
        # Worked out half a step after each reading (the sensors sample at
        # t_k), so it is ready when the command is formed at `offset`.
        contour = builder.AddNamedSystem("contour_error", ContourError(
            trajectory, geometry, window=c.ccpm.contour_window_s, period=period, horizon=duration,
            offset=0.5 * dt, hold=True))
        builder.Connect(rig.sensors.get_output_port_measured_lengths(),
                        contour.get_input_port_measured_lengths())
        ccpm_block = CCPM if setpoints is None else PrimitiveCCPM
        ccpm = builder.AddNamedSystem("ccpm", ccpm_block(c.ccpm.kv_per_s, c.ccpm.kiv_per_s2,
                                                         c.ccpm.integral_limit_m_s, period,
                                                         offset=offset))
        builder.Connect(ik.GetOutputPort("desired_length_rates"),
                        ccpm.get_input_port_desired_length_rates())
        builder.Connect(contour.get_output_port_contour_error(), ccpm.get_input_port_contour_error())
        builder.Connect(ccpm.get_output_port_velocity_command(),
                        law.get_input_port_velocity_command())
    else:
        builder.Connect(ik.GetOutputPort("desired_length_rates"),
                        law.get_input_port_velocity_command())

    log = None
    if with_logs:
        # One sink behind a multiplexer: one publish per sample, not one per signal.
        ports = [outputs[signal] for signal in LOG_SIGNALS]
        mux = builder.AddNamedSystem("log_signals", Multiplexer([p.size() for p in ports]))
        for i, port in enumerate(ports):
            builder.Connect(port, mux.get_input_port(i))
        log = builder.AddNamedSystem("run_log", VectorLogSink(mux.get_output_port().size(), period))
        builder.Connect(mux.get_output_port(), log.get_input_port())
    visualizer = None
    if meshcat is not None:
        visualizer = MeshcatVisualizer.AddToBuilder(
            builder, rig.model.scene_graph, meshcat, MeshcatVisualizerParams(publish_period=period))
    diagram = builder.Build()
    diagram.set_name(name)
    return ClosedLoop(name, diagram, rig, source, law, log, ik, inverse_dynamics, contour, ccpm,
                      visualizer, setpoints)


def build_velocity(trajectory: Trajectory, scenario: Scenario, **kw) -> ClosedLoop:
    """(a) velocity control."""
    return _build("velocity", trajectory, scenario, with_force=False, with_ccpm=False, **kw)


def build_velocity_force(trajectory: Trajectory, scenario: Scenario, **kw) -> ClosedLoop:
    """(b) velocity control with computed force."""
    return _build("velocity_force", trajectory, scenario, with_force=True, with_ccpm=False, **kw)


def build_ccpm(trajectory: Trajectory, scenario: Scenario, **kw) -> ClosedLoop:
    """(c) velocity control with cross-coupled pre-compensation."""
    return _build("ccpm", trajectory, scenario, with_force=False, with_ccpm=True, **kw)


def build_ccpm_force(trajectory: Trajectory, scenario: Scenario, **kw) -> ClosedLoop:
    """(d) velocity control with CCPM and computed force."""
    return _build("ccpm_force", trajectory, scenario, with_force=True, with_ccpm=True, **kw)


_BUILDERS = {"velocity": build_velocity, "velocity_force": build_velocity_force,
             "ccpm": build_ccpm, "ccpm_force": build_ccpm_force}


def build_controller(name: str, trajectory: Trajectory, scenario: Scenario, **kw) -> ClosedLoop:
    return _BUILDERS[controller_name(name)](trajectory, scenario, **kw)
