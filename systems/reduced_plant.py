"""The rig as one compiled block: its hydraulic actuators and its mechanics in
the rig's own coordinates (:mod:`hpm.plant.reduced`), advanced together in
one call per controller sample.

The block stands where the ``hydraulic_actuator`` and the ``plant`` stand in
a MultibodyPlant rig, with their outer ports: the actuator's
``valve_command`` input and ``actuator_force`` output, the plant's
``state`` output (the MultibodyPlant's state, the same positions and
velocities in the same order). Every output at every instant is what those
two blocks give then; the block computes a sample's plant steps at once.

At each controller sample's command instant (``t_k +`` the computation
delay, where the spool takes the new command) it runs the plant steps up to
the next one, per step as the actuator block and SAP do: the actuator's
force from the spool (and the load pressure) and the piston speed at the
step's start (the legs' rates over the step before, as the MultibodyPlant's
stroke joints have them), the spool's and the pressure's exact steps, the
mechanics' step (:func:`hpm.plant.reduced.step_from_terms`). Each step's
state and force are kept, and the outputs read the row of the step their
time falls in. The actuator models are those of :mod:`hpm.systems.hydraulics`:
the steady law (its damping split between the start-of-step speed and the
rates over the step as :func:`~hpm.systems.hydraulics.plant_damping` splits
it), Merritt's
compressible cylinder and the orifice law, with the valve's saturation,
bandwidth, null offset, dead zone and the seal friction.

.. pydrake_system::

    name: ReducedRigPlant
    input_ports:
    - valve_command
    output_ports:
    - state
    - actuator_force
"""

from __future__ import annotations

import dataclasses as dc
import math

import numpy as np
from numba import njit
from pydrake.systems.framework import BasicVector, DiagramBuilder, LeafSystem

from hpm.plant.dynamics import RigDynamicsModel
from hpm.plant.errors import KinematicsError
from hpm.plant.kinematics import Mechanism, mechanism, singularity
from hpm.plant.multibody import add_rig_plant
from hpm.plant.parameters import ReducedPlant, Rig, Scenario, SteadyActuator
from hpm.plant.reduced import (ReducedRig, dynamics_terms, joint_state, limit_compliance,
                               reduced_rig, singularity_measure, step_from_terms)

from .hydraulics import (ActuatorConstants, plant_damping, rig_actuator_constants, saturate,
                         supports_primitives)

__all__ = ["ReducedRigPlant", "ReducedRigModel", "plant_layout", "advance", "add_reduced_plant",
           "warm"]

_CACHE = True  # compiled once per machine, then loaded from __pycache__

_MODELS = {"steady": 0, "orifice": 1, "compressible": 2}
_COMPRESSIBLE = _MODELS["compressible"]
# The rows of the kernels' actuator table (_actuator_data), in its order.
(MODEL, K1, K2, LIMIT, DEAD_ZONE, NULL_OFFSET, DECAY, AREA, FLOW_GAIN, PRESSURE_COEFF, LEAKAGE,
 BULK_MODULUS, HOSE_VOLUME, SUPPLY, STROKE, MIN_LENGTH, COULOMB, VISCOUS, STICTION,
 STROKE_DAMPING, START_DAMPING, LOW, HIGH, COMPLIANCE) = range(24)


def _actuator_data(c: ActuatorConstants, stroke_damping, start_damping, dt: float,
                   min_lengths=None, max_lengths=None, compliance=None) -> np.ndarray:
    """The actuator's constants (and the end stops') as the kernels take
    them: one (24, N) array, a row per constant [SI] (MODEL, K1, ... above),
    a scalar repeated on every leg."""
    legs = len(c.k1)
    none = np.zeros(legs)
    rows = (_MODELS[c.model], c.k1, c.k2, c.command_limit, c.dead_zone, c.null_offset,
            math.exp(-dt / c.spool_tau), c.area, c.flow_gain, c.pressure_coeff, c.leakage,
            c.bulk_modulus, c.hose_volume, c.supply_pressure, c.stroke, c.min_length, c.coulomb,
            c.viscous, c.stiction_speed, stroke_damping, start_damping,
            none if min_lengths is None else min_lengths,
            none if max_lengths is None else max_lengths,
            none if compliance is None else compliance)
    return np.array([np.broadcast_to(np.asarray(row, float), legs) for row in rows])


@njit(cache=_CACHE)
def _opening(act, spool, i):
    """hydraulics.valve_opening: the spool plus the null offset, less the dead zone."""
    x = spool + act[NULL_OFFSET, i]
    width = act[DEAD_ZONE, i]
    if width <= 0.0:
        return x
    if x > width:
        return x - width
    if x < -width:
        return x + width
    return 0.0


@njit(cache=_CACHE)
def _law(act, opening, velocity, pressure, i):
    """The cylinder force [N] of the actuator model with seal friction
    (hydraulics.steady_force, orifice_force, the pressure's ``A P_L``;
    friction_force)."""
    model = int(act[MODEL, 0])
    if model == 0:
        force = (opening - act[K1, i] * velocity) / act[K2, i]
    elif model == 1:
        area, supply = act[AREA, 0], act[SUPPLY, 0]
        a = area / act[FLOW_GAIN, i]
        b = act[LEAKAGE, i] / (area * act[FLOW_GAIN, i])
        stall = area * supply
        s = -1.0 if opening < 0.0 else 1.0
        beta = abs(opening) / (b * stall)
        margin = 1.0 + s * a * velocity / (b * stall)
        root = beta + math.sqrt(beta * beta + 4.0 * abs(margin))
        drop = 2.0 * abs(margin) / root if root > 0.0 else 0.0
        sign = 1.0 if margin > 0.0 else (-1.0 if margin < 0.0 else 0.0)
        force = stall * s * (1.0 - sign * drop * drop)
    else:
        force = act[AREA, 0] * pressure
    coulomb, viscous = act[COULOMB, i], act[VISCOUS, i]
    if coulomb != 0.0 or viscous != 0.0:
        force -= coulomb * math.tanh(velocity / act[STICTION, 0]) + viscous * velocity
    return force


@njit(cache=_CACHE)
def _pressure_step(act, pressure, opening, velocity, length, dt, i):
    """hydraulics.pressure_step: the load pressure's exact step with its
    inputs held, then the supply limit."""
    area, stroke = act[AREA, 0], act[STROKE, i]
    x = min(max(length - act[MIN_LENGTH, i], 0.0), stroke)
    v1 = act[HOSE_VOLUME, 0] + area * x
    v2 = act[HOSE_VOLUME, 0] + area * (stroke - x)
    volume = v1 * v2 / (v1 + v2)
    total = act[PRESSURE_COEFF, i] + act[LEAKAGE, i]
    rate = act[BULK_MODULUS, 0] * total / volume
    target = (act[FLOW_GAIN, i] * opening - area * velocity) / total
    new = target + (pressure - target) * math.exp(-rate * dt)
    supply = act[SUPPLY, 0]
    return min(max(new, -supply), supply)


@njit(cache=_CACHE)
def steady_pressures(act, spool, rates, pressure):
    """hydraulics.steady_pressure at the spool and piston speeds, within the
    supply: the compressible model's start without a transient."""
    for i in range(spool.shape[0]):
        o = _opening(act, spool[i], i)
        total = act[PRESSURE_COEFF, i] + act[LEAKAGE, i]
        value = (act[FLOW_GAIN, i] * o - act[AREA, 0] * rates[i]) / total
        pressure[i] = min(max(value, -act[SUPPLY, 0]), act[SUPPLY, 0])


@njit(cache=_CACHE)
def advance(data, act, frames, layout, state, command, dt, steps, by_determinant, singular_limit,
            table):
    """``steps`` plant steps from ``state`` = ``[q, q_dot, stroke_rates,
    spool, pressure]`` (updated in place; ``stroke_rates`` are the legs'
    rates over the step before, as the MultibodyPlant's stroke joints have
    them) with the valve ``command`` (N) [V] held, for the rig's ``data``
    (plant.reduced), actuator and end stops ``act`` (:func:`_actuator_data`),
    universal-joint ``frames`` and state ``layout``; in ``table`` (flat) the
    rows, per step ``j = 0 .. steps`` the MultibodyPlant's state, then the
    actuator's force output. Returns ``(status, j)``: 0, or 1 where the mass
    matrix is not positive definite, or 2 where the last row's pose is past
    the rig's singularity limit, at row ``j``."""
    legs = act.shape[1]
    min_lengths, max_lengths, compliance = act[LOW], act[HIGH], act[COMPLIANCE]
    k = (state.shape[0] - 3 * legs) // 2
    q, qd, stroke_rates = state[:k], state[k:2 * k], state[2 * k:2 * k + legs]
    spool, pressure = state[2 * k + legs:2 * k + 2 * legs], state[2 * k + 2 * legs:]
    nx = 2 * (k + 3 * legs)  # the MultibodyPlant's: coordinates, universal joints, strokes
    width = nx + legs
    rows = table.reshape((table.shape[0] // width, width))
    mass_matrix = np.empty((k, k))
    bias = np.empty(k)
    jac = np.empty((legs, k))
    lengths = np.empty(legs)
    rates = np.empty(legs)
    axes = np.empty((legs, 3))
    axes_dot = np.empty((legs, 3))
    accels = np.empty(legs)
    before = np.empty(legs)
    forces = np.empty(legs)
    q_next = np.empty(k)
    qd_next = np.empty(k)
    openings = np.empty(legs)
    limit = act[LIMIT, 0]
    stroke_damping, start_damping = act[STROKE_DAMPING], act[START_DAMPING]
    for j in range(steps + 1):
        dynamics_terms(data, q, qd, mass_matrix, bias, jac, lengths, rates, axes, axes_dot,
                       accels)
        if j > 0:
            for i in range(legs):
                stroke_rates[i] = (lengths[i] - before[i]) / dt
        row = rows[j]
        joint_state(frames, q, qd, lengths, stroke_rates, axes, axes_dot, layout, row)
        for i in range(legs):
            v = stroke_rates[i]
            openings[i] = _opening(act, spool[i], i)
            whole = _law(act, openings[i], v, pressure[i], i)
            # The actuator's output: the law less the damping the plant applies.
            row[nx + i] = whole + (stroke_damping[i] + start_damping[i]) * v
            forces[i] = whole + stroke_damping[i] * v
        if j == steps:
            # Once a sample: the pose against the rig's singularity limit.
            measure = singularity_measure(data, jac, by_determinant)
            if (by_determinant and measure < singular_limit) or (
                    not by_determinant and not measure <= singular_limit):
                return 2, j
            break
        if step_from_terms(mass_matrix, bias, jac, lengths, rates, accels, stroke_rates, forces,
                           stroke_damping, dt, min_lengths, max_lengths, compliance, q, qd,
                           q_next, qd_next):
            return 1, j
        for i in range(legs):
            before[i] = lengths[i]
            if act[MODEL, 0] == _COMPRESSIBLE:
                pressure[i] = _pressure_step(act, pressure[i], openings[i], stroke_rates[i],
                                             lengths[i], dt, i)
            target = min(max(command[i], -limit), limit)
            spool[i] = target + (spool[i] - target) * act[DECAY, 0]
        q[:] = q_next
        qd[:] = qd_next
    return 0, steps


@dc.dataclass(frozen=True)
class PlantLayout:
    """Where the MultibodyPlant keeps each joint's position and velocity in
    its state: ``rows`` (k + N, 6), per coordinate ``[position, velocity]``,
    per leg ``[theta_0, theta_1, stroke]`` positions then velocities; and the
    state's size."""

    rows: np.ndarray
    size: int


_LAYOUTS: dict = {}


def plant_layout(rig: Rig) -> PlantLayout:
    """The MultibodyPlant's state layout for ``rig`` (the same for every rig
    of its number of legs and support), from the plant itself, built once."""
    m = mechanism(rig)
    key = (m.legs, m.free)
    if key not in _LAYOUTS:
        model = add_rig_plant(DiagramBuilder(), rig, 1e-3, counterbalance=False)
        plant = model.plant
        nq = plant.num_positions()
        rows = np.zeros((m.dof + m.legs, 6), np.int64)
        for j, joint in enumerate(model.coordinate_joints):
            rows[j, :2] = joint.position_start(), nq + joint.velocity_start()
        for i, (universal, stroke) in enumerate(zip(model.universal_joints, model.stroke_joints)):
            p, v = universal.position_start(), nq + universal.velocity_start()
            rows[m.dof + i] = (p, p + 1, stroke.position_start(), v, v + 1,
                               nq + stroke.velocity_start())
        rows.setflags(write=False)
        _LAYOUTS[key] = PlantLayout(rows, plant.num_multibody_states())
    return _LAYOUTS[key]


def _damping(rig: Rig, constants: ActuatorConstants):
    """``(end-of-step, start-of-step)`` damping [N s/m] per leg the plant
    applies for the rig's actuator (hydraulics.plant_damping), zeros where none."""
    split = plant_damping(rig.actuator, constants)
    legs = len(constants.k1)
    return tuple(np.zeros(legs) if split[name] is None else np.asarray(split[name], float)
                 for name in ("stroke_damping", "start_of_step_damping"))


class ReducedRigPlant(LeafSystem):
    """The rig's valves, cylinders and mechanics in its own coordinates, one
    compiled call per controller sample (this module's docstring).

    Input ``valve_command`` (N) [V]. Outputs ``state`` (the MultibodyPlant's
    multibody state: its positions, then its velocities) and
    ``actuator_force`` (N) [N], as the actuator block of the same rig gives
    it (:meth:`cylinder_force` makes the cylinder force of it).

    Parameters
    ----------
    scenario : Scenario
        Its rig, the controller's sample period and computation delay (the
        command instants) and ``simulation.plant`` (a :class:`ReducedPlant`).
    constants : ActuatorConstants
        The rig's actuator constants (``rig_actuator_constants``).
    time_step : float
        The plant step [s].
    initial_pose : array, optional
        The platform's coordinates at rest in the default state (default:
        level at mid-stroke on the paper's support, home otherwise, as the
        MultibodyPlant's).
    """

    def __init__(self, scenario: Scenario, constants: ActuatorConstants, time_step: float, *,
                 initial_pose=None):
        super().__init__()
        rig = scenario.rig
        self._rig = rig
        self._c = constants
        self._dt = float(time_step)
        m = self._mechanism = mechanism(rig)
        self._reduced: ReducedRig = reduced_rig(RigDynamicsModel.from_rig(rig))
        self._layout = plant_layout(rig)
        self._prepare_kernel(scenario)
        # The steady law without Coulomb friction is the primitives' actuator,
        # whose spool starts where its default state puts it; the others
        # start at the steady state of their first command.
        self._spool_from_command = not (isinstance(rig.actuator, SteadyActuator)
                                        and supports_primitives(constants))
        c = scenario.controller
        self._period = c.sample_period_s
        self._offset = c.computation_delay_s
        self._steps = int(round(self._period / self._dt))
        self._first_steps = int(round(self._offset / self._dt))
        n, k = m.legs, m.dof
        self._legs, self._dof = n, k
        self._width = self._layout.size + n
        if self._layout.size != 2 * (k + 3 * n):  # the kernel's count of the joints
            raise ValueError(f"the MultibodyPlant's state has {self._layout.size} entries, not "
                             f"2 (k + 3 N) = {2 * (k + 3 * n)}")
        if initial_pose is None:
            initial_pose = m.home if m.free else [0.5 * (m.min_lengths[0] + m.max_lengths[0]),
                                                  0.0, 0.0]
        # What Simulator initialization puts the spool at for the primitives'
        # actuator: its default state (configure_initial_command).
        self._default_spool = np.zeros(n)
        self._rates, self._spool, self._pressure = (
            slice(2 * k, 2 * k + n), slice(2 * k + n, 2 * k + 2 * n),
            slice(2 * k + 2 * n, 2 * k + 3 * n))
        self._declare(initial_pose)
        self.set_name("plant")

    def _prepare_kernel(self, scenario: Scenario) -> None:
        """The constants every call into the kernel passes (``_fixed``)."""
        m, options = self._mechanism, scenario.simulation.plant
        if not isinstance(options, ReducedPlant):
            options = ReducedPlant()
        stroke, start = _damping(scenario.rig, self._c)
        self._stroke_damping, self._start_damping = stroke, start
        compliance = limit_compliance(self._reduced.piston_masses, stroke, self._dt,
                                      options.end_stop_beta)
        self._act = _actuator_data(self._c, stroke, start, self._dt, m.min_lengths,
                                   m.max_lengths, compliance)
        frames = m.joint_frames
        self._frames = np.ascontiguousarray(
            np.broadcast_to(np.eye(3), (m.legs, 3, 3)) if frames is None else frames, float)
        self._fixed = (self._reduced.data, self._act, self._frames, self._layout.rows)

    def _declare(self, initial_pose) -> None:
        """Ports, state (the rig at rest at ``initial_pose`` by default) and events."""
        n, k = self._legs, self._dof
        x = np.zeros(2 * k + 3 * n)
        x[:k] = np.asarray(initial_pose, float).reshape(k)
        rows = np.zeros((self._steps + 1) * self._width)
        self._run(x, np.zeros(n), 0, rows, 0.0)
        self._valve_command = self.DeclareVectorInputPort("valve_command", n)
        # [q, q_dot, the legs' rates over the step before, spool, pressure]
        # at the last row's step.
        self._dynamic = self.DeclareDiscreteState(BasicVector(x))
        # [time of row 0, the last row filled], then the rows.
        self._chunk = self.DeclareDiscreteState(2)
        self._rows = self.DeclareDiscreteState(BasicVector(rows))
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, self._offset, self._advance)
        self.DeclareInitializationDiscreteUpdateEvent(self._initialize)
        ticket = {self.time_ticket(), self.xd_ticket()}
        self._state = self.DeclareVectorOutputPort(
            "state", BasicVector(self._layout.size), self._calc_state, prerequisites_of_calc=ticket)
        self._force = self.DeclareVectorOutputPort(
            "actuator_force", BasicVector(n), self._calc_force, prerequisites_of_calc=ticket)

    # -- ports and the interfaces of the blocks it stands for --------------

    @property
    def constants(self) -> ActuatorConstants:
        return self._c

    @property
    def time_step(self) -> float:
        return self._dt

    @property
    def layout(self) -> "PlantLayout":
        """Where its ``state`` keeps each joint (the MultibodyPlant's)."""
        return self._layout

    def get_input_port_valve_command(self):
        return self._valve_command

    def get_output_port_actuator_force(self):
        return self._force

    def get_state_output_port(self):
        return self._state

    def get_input_port_piston_state(self):
        """None: the piston motion is the block's own."""
        return None

    def cylinder_force(self, actuator_force, velocity) -> np.ndarray:
        """The cylinder force [N] from ``actuator_force`` and the piston speed
        ``velocity`` [m/s] at the same instant: the output less the damping
        it leaves to the plant's step, as the actuator block's."""
        return np.asarray(actuator_force) - (self._stroke_damping + self._start_damping) * \
            np.asarray(velocity)

    def configure_initial_command(self, command) -> None:
        """Where Simulator initialization puts the spool of the steady law
        without Coulomb friction: at the saturated first ``command`` [V], as
        that actuator's default state does (the other models start at the
        steady state of the command at their input then)."""
        self._default_spool = saturate(np.asarray(command, float), self._c.command_limit)

    def set_steady_state(self, context, command, piston_state=None) -> None:
        """Spool at the saturated ``command`` and the pressures balanced for
        the piston motion now (``context`` is this block's)."""
        x = np.array(self._dynamic_values(context))
        x[self._spool] = saturate(np.asarray(command, float), self._c.command_limit)
        self._balance_pressure(x)
        self._restart(context, x)

    # -- the state --------------------------------------------------------

    def set_platform_state(self, context, q, q_dot=None) -> None:
        """The platform at ``(q, q_dot)`` now, the legs following it
        (``context`` is this block's); the actuator's state is kept."""
        x = np.array(self._dynamic_values(context))
        k = self._dof
        x[:k] = np.asarray(q, float).reshape(k)
        x[k:2 * k] = 0.0 if q_dot is None else np.asarray(q_dot, float).reshape(k)
        x[self._rates] = self._leg_rates(x)
        self._restart(context, x)

    def GetPositionsAndVelocities(self, context) -> np.ndarray:  # noqa: N802 (Drake's name)
        """The MultibodyPlant's state now (``context`` is this block's)."""
        return self._row(context)[:self._layout.size].copy()

    def _dynamic_values(self, context) -> np.ndarray:
        return context.get_discrete_state(self._dynamic).get_value()

    def _leg_rates(self, x) -> np.ndarray:
        """``J(q) q_dot`` of the platform motion in ``x``."""
        k, n = self._dof, self._legs
        rates = np.empty(n)
        dynamics_terms(self._reduced.data, x[:k].copy(), x[k:2 * k].copy(), np.empty((k, k)),
                       np.empty(k), np.empty((n, k)), np.empty(n), rates, np.empty((n, 3)),
                       np.empty((n, 3)), np.empty(n))
        return rates

    def _balance_pressure(self, x) -> None:
        """The compressible model's pressures where the flow balances at the
        spool and the piston speeds of ``x`` (the others have none)."""
        if self._c.model != "compressible":
            x[self._pressure] = 0.0
            return
        pressure = np.empty(self._legs)
        steady_pressures(self._act, x[self._spool].copy(), x[self._rates].copy(), pressure)
        x[self._pressure] = pressure

    # -- advancing ----------------------------------------------------------

    def _run(self, x, command, steps, rows, t_start):
        """Advance the dynamic state ``x`` (in place) by ``steps`` with
        ``command`` held, filling ``rows`` (in place); raises near a
        singular pose."""
        status, j = advance(*self._fixed, x, np.asarray(command, float), self._dt, steps,
                            self._reduced.by_determinant, self._reduced.singular_limit, rows)
        if status:
            self._fail(status, rows[j * self._width:(j + 1) * self._width], t_start + j * self._dt)

    def _fail(self, status, row, time):
        q = row[self._layout.rows[:self._dof, 0]]
        where = f"at t = {time:.3f} s, q = {np.round(q, 6).tolist()}"
        if status == 1:
            raise KinematicsError(f"the reduced plant's mass matrix is not positive definite "
                                  f"{where}: the rig's coordinates are singular there")
        _, value, says = singularity(q, self._mechanism)
        raise KinematicsError(f"the platform reached a pose too near a singularity {where}: "
                              f"{says(float(value))}")

    def _restart(self, context, x) -> None:
        """The dynamic state ``x`` now, as row 0 with no step ahead."""
        rows = np.array(context.get_discrete_state(self._rows).get_value())
        self._run(x, np.zeros(self._legs), 0, rows, context.get_time())
        context.SetDiscreteState(self._dynamic, x)
        context.SetDiscreteState(self._chunk, [context.get_time(), 0.0])
        context.SetDiscreteState(self._rows, rows)

    def _initialize(self, context, discrete_state):
        x = np.array(self._dynamic_values(context))
        command = self._valve_command.Eval(context)
        x[self._spool] = (saturate(np.asarray(command, float), self._c.command_limit)
                          if self._spool_from_command else self._default_spool)
        self._balance_pressure(x)
        self._advance_into(context, discrete_state, x, command, self._first_steps)

    def _advance(self, context, discrete_state):
        self._advance_into(context, discrete_state, self._dynamic_values(context),
                           self._valve_command.Eval(context), self._steps)

    def _advance_into(self, context, discrete_state, x, command, steps) -> None:
        """``steps`` from ``x`` into ``discrete_state``, written in place."""
        rows = discrete_state.get_mutable_vector(self._rows).get_mutable_value()
        state = discrete_state.get_mutable_vector(self._dynamic).get_mutable_value()
        state[:] = x
        t_start = context.get_time()
        self._run(state, command, steps, rows, t_start)
        chunk = discrete_state.get_mutable_vector(self._chunk).get_mutable_value()
        chunk[0], chunk[1] = t_start, steps

    # -- outputs ----------------------------------------------------------

    def _row(self, context) -> np.ndarray:
        t_start, filled = context.get_discrete_state(self._chunk).get_value()
        # The step the time falls in (a row's time is t_start + j dt).
        j = int(math.floor((context.get_time() - t_start) / self._dt + 1e-6))
        j = min(max(j, 0), int(filled))
        start = j * self._width
        return context.get_discrete_state(self._rows).get_value()[start:start + self._width]

    def _calc_state(self, context, output):
        output.SetFromVector(self._row(context)[:self._layout.size])

    def _calc_force(self, context, output):
        output.SetFromVector(self._row(context)[self._layout.size:])


@dc.dataclass
class ReducedRigModel:
    """What the run's code asks of a rig's plant model, for the reduced
    plant: the rig, its mechanism, the block and the selectors of its state
    (the MultibodyPlant's layout)."""

    rig: Rig
    plant: ReducedRigPlant
    mechanism: Mechanism
    _selectors: dict = dc.field(default_factory=dict, init=False, repr=False, compare=False)

    @property
    def legs(self) -> int:
        return self.mechanism.legs

    def stroke_selector(self) -> np.ndarray:
        """``(2N, nx)`` matrix taking the state to ``[l (N), l_dot (N)]`` (read-only)."""
        rows = self.plant.layout.rows[self.mechanism.dof:]
        return self._selector("stroke", rows[:, 2], rows[:, 5])

    def platform_selector(self) -> np.ndarray:
        """``(2k, nx)`` matrix taking the state to ``[q (k), q_dot (k)]`` (read-only)."""
        rows = self.plant.layout.rows[:self.mechanism.dof]
        return self._selector("platform", rows[:, 0], rows[:, 1])

    def _selector(self, key, positions, velocities) -> np.ndarray:
        sel = self._selectors.get(key)
        if sel is None:
            size = len(positions)
            sel = np.zeros((2 * size, self.plant.layout.size))
            sel[np.arange(size), positions] = 1.0
            sel[size + np.arange(size), velocities] = 1.0
            sel.setflags(write=False)
            self._selectors[key] = sel
        return sel


def add_reduced_plant(builder: DiagramBuilder, scenario: Scenario, constants: ActuatorConstants,
                      time_step: float, initial_pose=None) -> ReducedRigModel:
    """Add the :class:`ReducedRigPlant` of ``scenario`` (named ``plant``) to
    ``builder``: its rig at rest at ``initial_pose`` in the default state."""
    block = builder.AddSystem(ReducedRigPlant(scenario, constants, time_step,
                                              initial_pose=initial_pose))
    return ReducedRigModel(scenario.rig, block, mechanism(scenario.rig))


def warm() -> None:
    """Compile the block's kernels, or load them from the cache: a process
    that forks workers calls this first, so that they inherit the machine
    code (the kernels' types are the same for every rig)."""
    from hpm.plant.files import Tagged
    from hpm.plant.scenario import with_changes

    scenario = with_changes(Scenario(name="warm"), {"simulation.plant": Tagged("ReducedPlant", {})})
    block = ReducedRigPlant(scenario, rig_actuator_constants(scenario.rig), 1e-3)
    block.set_platform_state(block.CreateDefaultContext(), scenario.rig.support.home_pose)
