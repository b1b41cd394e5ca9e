"""One builder per control system of the paper's Fig. 9.

(a) ``velocity``: velocity control (eqs. 25, 27 with ``u_1 = 0``);
(b) ``velocity_force``: with computed force (eq. 24);
(c) ``ccpm``: with cross-coupled pre-compensation (eq. 29);
(d) ``ccpm_force``: CCPM and computed force.

Each block is added by name so the drawn diagram reads like the figure.
With a duration the builders realise the controller for speed (time-only
blocks tabulated into the valve law's feedforward, the valve law with the
CCPM's gains one time-varying affine system, the CCPM's integral held by the
contour block); without, they use the LeafSystems. Both give the same run
(tests/systems/test_blocks.py).
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np
from pydrake.geometry import MeshcatVisualizer, MeshcatVisualizerParams
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import Multiplexer, VectorLogSink

from hpm.plant.dynamics import RigDynamicsModel
from hpm.plant.parameters import Geometry, Scenario
from hpm.systems.ccpm import CCPM
from hpm.systems.contour import ContourError
from hpm.systems.inverse_dynamics import InverseDynamics
from hpm.systems.inverse_kinematics import InverseKinematics
from hpm.systems.trajectories import Trajectory
from hpm.systems.trajectory_source import TrajectorySource
from hpm.systems.valve_law import PrimitiveValveLaw, ValveLaw, feedforward_command

from .rig import RigBlocks, add_rig

__all__ = [
    "CONTROLLERS",
    "LOG_SIGNALS",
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
# Logged signals. The setpoint side (desired motion and lengths, computed
# force) depends only on the sample time; the run log takes it from the same
# functions after the run rather than asking the Python blocks for it again
# at every sample. The platform and piston states are taken from the plant's
# state after the run, the cylinder force from the actuator's (see
# RigBlocks.cylinder_force): fewer blocks stepped with the plant.
LOG_SIGNALS = ("plant_state", "measured_lengths", "valve_command", "actuator_force")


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
    valve_law: ValveLaw | PrimitiveValveLaw
    log: VectorLogSink | None = None
    # Sizes of the logged signals (LOG_SIGNALS), in the log's columns.
    log_sizes: tuple = ()
    # The time-only LeafSystems (None when tabulated: see ``setpoints``).
    source: TrajectorySource | None = None
    ik: InverseKinematics | None = None
    inverse_dynamics: InverseDynamics | None = None
    contour_error: ContourError | None = None
    ccpm: CCPM | None = None
    visualizer: MeshcatVisualizer | None = None
    # The time-only blocks' outputs at the sample times, when tabulated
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


def _setpoint_table(motions: np.ndarray, geometry: Geometry, model: RigDynamicsModel | None,
                    chunk: int = 4096) -> dict:
    """The time-only blocks' outputs for desired ``motions (n, 9)``, by the
    blocks' own functions: desired motion, lengths and length rates, and the
    computed force (zero without ``model``). Evaluated ``chunk`` rows at a
    time: the vectorised inverse dynamics holds several (n, 6, 6) arrays,
    about 870 MiB at once for a 1000 s run."""
    parts = []
    for start in range(0, len(motions), chunk):
        rows = motions[start:start + chunk]
        part = {"desired_motion": rows, **InverseKinematics.outputs(rows, geometry)}
        part["computed_force"] = (np.zeros((len(rows), 3)) if model is None
                                  else InverseDynamics.outputs(rows, model)["computed_force"])
        parts.append(part)
    return {key: np.concatenate([part[key] for part in parts]) for key in parts[0]}


def _build(name: str, trajectory: Trajectory, scenario: Scenario, *, with_force: bool,
           with_ccpm: bool, time_step: float | None = None, with_logs: bool = True,
           duration: float | None = None, meshcat=None) -> ClosedLoop:
    """Without ``duration`` [s] the controller is the LeafSystems, wired as in
    Fig. 9; with it, the tabulated realisation (:func:`_add_tabulated_controller`):
    the same commands, no Python callback per sample but the contour search."""
    c = scenario.controller
    dt = scenario.simulation.time_step_s if time_step is None else time_step
    # The computer's work for sample k runs half a plant step before its
    # command is due at t_k + computation delay, so the spool picks it up at
    # that step. Off the step grid on purpose: an event one rounding error
    # before a step instead of on it would pick the command up a step early.
    offset = c.computation_delay_s - 0.5 * dt
    builder = DiagramBuilder()
    rig = add_rig(builder, scenario, time_step=dt)
    model = RigDynamicsModel.from_rig(scenario.rig, c.mass_estimate_factor) if with_force else None
    k1 = np.asarray(c.k1_V_per_mm_s) * 1e3  # V/(mm/s) -> V/(m/s)
    if duration is None:
        loop = _add_leaf_controller(builder, rig, trajectory, scenario, model, k1, offset, dt,
                                    with_ccpm=with_ccpm)
    else:
        loop = _add_tabulated_controller(builder, rig, trajectory, scenario, model, k1, offset,
                                         dt, duration, with_ccpm=with_ccpm)
    law = loop["valve_law"]
    builder.Connect(rig.sensors.get_output_port_measured_lengths(),
                    law.get_input_port_measured_lengths())
    builder.Connect(law.get_output_port_valve_command(), rig.valve_command_input())
    outputs = {"plant_state": rig.plant.get_state_output_port(),
               "measured_lengths": rig.sensors.get_output_port_measured_lengths(),
               "valve_command": law.get_output_port_valve_command(),
               "actuator_force": rig.actuator_force_output()}

    log, sizes = None, ()
    if with_logs:
        # One sink behind a multiplexer: one publish per sample, not one per signal.
        ports = [outputs[signal] for signal in LOG_SIGNALS]
        sizes = tuple(p.size() for p in ports)
        mux = builder.AddNamedSystem("log_signals", Multiplexer(list(sizes)))
        for i, port in enumerate(ports):
            builder.Connect(port, mux.get_input_port(i))
        log = builder.AddNamedSystem("run_log", VectorLogSink(mux.get_output_port().size(),
                                                            c.sample_period_s))
        builder.Connect(mux.get_output_port(), log.get_input_port())
    visualizer = None
    if meshcat is not None:
        visualizer = MeshcatVisualizer.AddToBuilder(
            builder, rig.model.scene_graph, meshcat,
            MeshcatVisualizerParams(publish_period=c.sample_period_s))
    diagram = builder.Build()
    diagram.set_name(name)
    return ClosedLoop(name, diagram, rig, log=log, log_sizes=sizes, visualizer=visualizer, **loop)


def _add_leaf_controller(builder, rig, trajectory, scenario, model, k1, offset, dt, *,
                         with_ccpm: bool) -> dict:
    """The controller's LeafSystems, wired as in Fig. 9; the valve law's
    ``measured_lengths`` input and its output are left to the caller."""
    c = scenario.controller
    period = c.sample_period_s
    geometry = scenario.rig.geometry
    source = builder.AddNamedSystem("trajectory_source",
                                    TrajectorySource(trajectory, sample_period=period))
    ik = builder.AddNamedSystem("inverse_kinematics", InverseKinematics(geometry))
    builder.Connect(source.GetOutputPort("desired_motion"), ik.GetInputPort("desired_motion"))
    law = builder.AddNamedSystem("valve_law", ValveLaw(k1, c.k2_V_per_N, c.kp_per_s, period,
                                                       with_force=model is not None,
                                                       offset=offset))
    builder.Connect(ik.GetOutputPort("desired_lengths"), law.get_input_port_desired_lengths())
    inverse_dynamics = None
    if model is not None:
        inverse_dynamics = builder.AddNamedSystem("inverse_dynamics", InverseDynamics(model))
        builder.Connect(source.GetOutputPort("desired_motion"),
                        inverse_dynamics.GetInputPort("desired_motion"))
        builder.Connect(inverse_dynamics.GetOutputPort("computed_force"),
                        law.get_input_port_computed_force())
    contour = ccpm = None
    if with_ccpm:
        contour = _add_contour(builder, rig, trajectory, scenario, dt)
        ccpm = builder.AddNamedSystem("ccpm", CCPM(c.ccpm.kv_per_s, c.ccpm.kiv_per_s2,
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
    return {"valve_law": law, "source": source, "ik": ik, "inverse_dynamics": inverse_dynamics,
            "contour_error": contour, "ccpm": ccpm}


def _add_tabulated_controller(builder, rig, trajectory, scenario, model, k1, offset, dt,
                              duration, *, with_ccpm: bool) -> dict:
    """The same controller for a run of known ``duration``: the time-only
    blocks (trajectory source, inverse kinematics, inverse dynamics) are
    evaluated by their own functions at the sample times and reduced to the
    one signal of them the valve law uses, its feedforward; the valve law
    (:class:`PrimitiveValveLaw`: that feedforward plus one gain on the
    measured signals, the CCPM's included, behind a hold) runs in Drake's
    C++, and the CCPM's integral rides on the contour block."""
    c = scenario.controller
    period = c.sample_period_s
    times = np.arange(int(round(duration / period)) + 1) * period
    setpoints = _setpoint_table(np.hstack(trajectory.evaluate(times)), scenario.rig.geometry,
                                model)
    feedforward = feedforward_command(setpoints["desired_lengths"],
                                      setpoints["desired_length_rates"], k1, c.k2_V_per_N,
                                      c.kp_per_s, setpoints["computed_force"])
    gains = (c.ccpm.kv_per_s, c.ccpm.kiv_per_s2) if with_ccpm else None
    law = builder.AddNamedSystem("valve_law", PrimitiveValveLaw(
        k1, c.kp_per_s, period, feedforward, ccpm=gains, offset=offset))
    contour = None
    if with_ccpm:
        contour = _add_contour(builder, rig, trajectory, scenario, dt, duration=duration,
                               integral_limit=c.ccpm.integral_limit_m_s)
        builder.Connect(contour.get_output_port_contour_state(), law.GetInputPort("contour_state"))
    return {"valve_law": law, "contour_error": contour, "setpoints": setpoints}


def _add_contour(builder, rig, trajectory, scenario, dt, *, duration=None, integral_limit=None):
    """The contour error block, fed by the sensors. Worked out one plant step
    after each reading (the sensors sample at t_k; the reading is held), so it
    is ready when the command is formed half a step before it is due. On the
    step grid the event costs the simulator no stop of its own, and a
    rounding error in its time cannot matter: what it reads is held."""
    c = scenario.controller
    offset = dt if 1.5 * dt < c.computation_delay_s else 0.5 * dt
    contour = builder.AddNamedSystem("contour_error", ContourError(
        trajectory, scenario.rig.geometry, window=c.ccpm.contour_window_s,
        period=c.sample_period_s, horizon=duration, offset=offset, hold=True,
        integral_limit=integral_limit))
    builder.Connect(rig.sensors.get_output_port_measured_lengths(),
                    contour.get_input_port_measured_lengths())
    return contour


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
