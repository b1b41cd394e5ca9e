"""The valve-controlled cylinders as a plant (the paper's Section 2.3, eqs. 20-23).

Plain functions hold each equation; :class:`HydraulicActuator` wraps them.

Command path (every model): valve command ``u`` [V] -> saturation at
``+-command_limit_V`` -> spool, first order with the valve bandwidth
(``tau = 1 / (2 pi f_b)``), exact discretisation -> plus the valve's null
offset (its opening at zero command) -> dead zone (spool overlap: no flow for
``|x_v| < dead_zone_V``, continuous beyond) -> flow. Null offset, dead zone
and friction are per cylinder.

- ``steady`` (eqs. 20-23 read as a plant): ``F = (x_v - k1 x_p_dot) / k2``.
- ``orifice`` (Merritt, Hydraulic Control Systems, 1967, chs. 3 and 5: a
  critically centred symmetric four-way valve, supply ``P_s``, return 0, on
  an equal-area cylinder), steady: ``A v + C_l P_L = K_q x_v
  sqrt(1 - sgn(x_v) P_L / P_s)`` (the flow reverses where the load drives
  ``|P_L|`` past ``P_s``), solved in closed form for ``F = A P_L`` at the
  piston speed. ``K_q`` (no-load flow gain) and ``C_l`` follow from ``k1, k2``
  (:func:`orifice_constants`).
- ``compressible`` (Merritt, Hydraulic Control Systems, 1967, ch. 5): load
  flow ``Q_L = K_x x_v - K_p P_L`` (eq. 20 with ``K_x = k_iv K_v``),
  ``(V_e / beta_e) dP_L/dt = Q_L - A_p x_p_dot - C_l P_L`` with the effective
  volume ``V_e = V_1 V_2 / (V_1 + V_2)`` of the two chambers (``V_t / 4`` at
  mid-stroke), each chamber its stroke-dependent volume plus hose, and
  ``|P_L| <= P_s``. ``K_x, K_p + C_l`` follow from ``k1, k2`` (eq. 23), so
  the steady limit of this model is exactly the ``steady`` law. With
  ``x_v``, ``x_p_dot`` and ``V_e`` held over a plant step the pressure ODE is
  linear and is advanced exactly, stable at any step.

Each adds seal friction ``-(F_c tanh(v / v_s) + b v)``. The end stops at the
stroke limits are the prismatic joint limits of the plant (SAP constraints).

.. pydrake_system::

    name: HydraulicActuator
    input_ports:
    - valve_command
    - piston_state
    output_ports:
    - actuator_force
"""

from __future__ import annotations

import dataclasses as dc
import math

import numpy as np
from pydrake.systems.framework import BasicVector, Diagram, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import (Adder, AffineSystem, LinearSystem, MatrixGain,
                                        Multiplexer, Saturation)

from hpm.plant.loads import calibration_loads
from hpm.plant.parameters import (
    CompressibleActuator,
    Cylinder,
    Friction,
    LegLayout,
    OrificeActuator,
    Rig,
    SteadyActuator,
    ValveModel,
    per_leg,
)
from hpm.plant.valves import linear_valve

__all__ = [
    "ActuatorConstants",
    "damping_coefficient",
    "actuator_constants",
    "saturate",
    "dead_zone",
    "spool_step",
    "steady_force",
    "valve_opening",
    "orifice_constants",
    "orifice_force",
    "orifice_speed",
    "pressure_step",
    "steady_pressure",
    "friction_force",
    "HydraulicActuator",
    "SteadyValveActuator",
    "supports_primitives",
    "ACTUATOR_MODELS",
    "rig_actuator_constants",
    "plant_damping",
    "add_actuator",
]

# The actuator models by their configuration type, and the name each goes by.
ACTUATOR_MODELS = {SteadyActuator: "steady", CompressibleActuator: "compressible",
                   OrificeActuator: "orifice"}


@dc.dataclass
class ActuatorConstants:
    """Per-cylinder constants in SI, derived once from the parameters."""

    k1: np.ndarray            # [V s/m]   eq. 23
    k2: np.ndarray            # [V/N]     eq. 23
    command_limit: float      # [V]
    dead_zone: np.ndarray     # [V] per cylinder
    spool_tau: float          # [s]
    area: float               # [m^2]
    # K_x = k_iv K_v [m^3/(s V)]; for ``orifice`` the no-load flow gain K_q.
    flow_gain: np.ndarray
    pressure_coeff: np.ndarray  # K_p [m^3/(s Pa)]; 0 for ``orifice`` (in its square root)
    leakage: np.ndarray       # C_l [m^3/(s Pa)]
    bulk_modulus: float       # [Pa]
    hose_volume: float        # [m^3]
    supply_pressure: float    # [Pa]
    stroke: np.ndarray        # [m] per leg
    min_length: np.ndarray    # [m] per leg
    coulomb: np.ndarray       # [N] per cylinder
    viscous: np.ndarray       # [N s/m] per cylinder
    stiction_speed: float     # [m/s]
    model: str
    null_offset: np.ndarray = None  # [V] per leg; zeros when not given

    def __post_init__(self):
        if self.null_offset is None:
            self.null_offset = np.zeros(len(self.k1))


def actuator_constants(valve: ValveModel, cylinder: Cylinder, friction: Friction,
                       geometry: LegLayout, actuator=None, *,
                       calibration_loads=None) -> ActuatorConstants:
    """The constants in SI of ``actuator`` (a :class:`SteadyActuator`, the
    default, a :class:`CompressibleActuator` or an :class:`OrificeActuator`)
    on this valve and cylinder. The steady models have no pressure state:
    their compressibility constants are those a :class:`CompressibleActuator`
    would have by default, unused.

    ``calibration_loads`` (2, N) [N], needed by the orifice law only: the
    loads per cylinder of the loaded and unloaded calibration runs
    (:func:`calibration_loads`, which :func:`rig_actuator_constants` passes).
    """
    actuator = SteadyActuator() if actuator is None else actuator
    model = ACTUATOR_MODELS[type(actuator)]
    hydraulics = actuator if isinstance(actuator, CompressibleActuator) else CompressibleActuator()
    law = linear_valve(valve, cylinder, geometry.legs)
    k1, k2, area = law.k1, np.array(law.k2), law.area
    flow_gain = area / k1                    # k1 = A_p / (k_iv K_v)
    total = k2 * area * flow_gain            # k2 = (C_l + K_p) / (k_iv K_v A_p)
    pressure_coeff = (1.0 - hydraulics.leakage_share) * total
    leakage = hydraulics.leakage_share * total
    if model == "orifice":
        if calibration_loads is None:
            raise ValueError("the orifice law needs calibration_loads (2, legs) [N]; "
                             "rig_actuator_constants(rig) gives them")
        flow_gain, leakage = orifice_constants(k1, k2, area, cylinder.supply_pressure_Pa,
                                               calibration_loads,
                                               actuator.calibration_speed_m_per_s)
        pressure_coeff = np.zeros(len(k1))
    legs = geometry.legs
    low = np.array(per_leg(geometry.min_length_m, legs))
    return ActuatorConstants(
        k1=k1, k2=k2, command_limit=valve.command_limit_V,
        dead_zone=np.array(per_leg(valve.dead_zone_V, legs)),
        spool_tau=1.0 / (2.0 * math.pi * valve.bandwidth_hz), area=area, flow_gain=flow_gain,
        pressure_coeff=pressure_coeff, leakage=leakage, bulk_modulus=hydraulics.bulk_modulus_Pa,
        hose_volume=hydraulics.hose_volume_m3, supply_pressure=cylinder.supply_pressure_Pa,
        stroke=np.array(per_leg(geometry.max_length_m, legs)) - low, min_length=low,
        coulomb=np.array(per_leg(friction.coulomb_N, legs)),
        viscous=np.array(per_leg(friction.viscous_N_s_per_m, legs)),
        stiction_speed=friction.stiction_speed_m_per_s, model=model,
        null_offset=np.array(per_leg(valve.null_offset_V, legs)))


def rig_actuator_constants(rig: Rig) -> ActuatorConstants:
    """:func:`actuator_constants` of ``rig``'s own valve, cylinder, friction and
    actuator (the orifice law with the rig's :func:`calibration_loads`)."""
    loads = calibration_loads(rig) if isinstance(rig.actuator, OrificeActuator) else None
    return actuator_constants(rig.valve, rig.cylinder, rig.friction, rig.geometry, rig.actuator,
                              calibration_loads=loads)


def orifice_constants(k1, k2, area: float, supply_pressure: float, loads,
                      speed_rms: float):
    """``(K_q, C_l)``: the no-load flow gain [m^3/(s V)] and the leakage
    [m^3/(s Pa)] of the orifice law for which eq. 30's calibration returns
    ``k1`` [V s/m] and ``k2`` [V/N].

    The calibration (as hpm calibrate runs it) holds constant commands
    ``u = k1 v_t + k2 F_g`` at each load ``F_g`` of ``loads`` (n, legs) [N],
    aimed at speeds ``v_t`` of mean 0 and root mean square ``speed_rms``
    [m/s], and fits ``u = k1 v + k2 F`` to the speeds reached. Write the
    law's steady command as ``u = (a v + b F) w``, ``a = A / K_q``,
    ``b = C_l / (A K_q)``, ``w = 1 / sqrt(1 - sgn(F) F / (A P_s))`` (the
    spool open the way the load pushes). The speeds reached are
    ``v = alpha_g v_t + beta_g``, ``alpha_g = k1 / (a w_g)``,
    ``beta_g = F_g (k2 / w_g - b) / a``; the fit's normal equations return
    ``k2`` when ``sum F_g beta_g = 0`` and ``k1`` when
    ``sum alpha_g (alpha_g - 1) v_rms^2 + beta_g^2 = 0``, solved here for
    ``b`` and then ``a``. At a single load this is the linear law there,
    ``u = k1 v + k2 F``, exactly.
    """
    loads = np.atleast_2d(np.asarray(loads, float))
    k1, k2 = np.asarray(k1, float), np.asarray(k2, float)
    stall = area * supply_pressure
    weight = 1.0 / np.sqrt(1.0 - np.sign(loads) * loads / stall)
    squares = np.sum(loads**2, axis=0)
    ratio = np.divide(np.sum(loads**2 / weight, axis=0), squares, out=1.0 / weight[0],
                      where=squares > 0.0)
    b = k2 * ratio
    offsets = np.sum((loads * (k2 / weight - b) / k1)**2, axis=0) / speed_rms**2
    gain = np.sum(1.0 / weight, axis=0) / (np.sum(1.0 / weight**2, axis=0) + offsets)
    a = k1 / gain
    flow_gain = area / a
    return flow_gain, b * area * flow_gain


def valve_opening(spool, c: ActuatorConstants):
    """The flow-passing opening [V]: the spool plus the null offset, less the
    dead zone (:func:`dead_zone`)."""
    if np.any(c.null_offset != 0.0):
        spool = spool + c.null_offset
    return dead_zone(spool, c.dead_zone)


def _orifice_ab(c: ActuatorConstants):
    """``a = A / K_q`` [V s/m] and ``b = C_l / (A K_q)`` [V/N]."""
    return c.area / c.flow_gain, c.leakage / (c.area * c.flow_gain)


def orifice_force(opening, velocity, c: ActuatorConstants):
    """The orifice law solved for the cylinder force [N] at the valve
    ``opening`` [V] and piston ``velocity`` [m/s].

    With ``phi = P_L / P_s`` and ``s = sgn(x_v)``, Merritt's flow balance
    ``a v + b F_s phi = x_v sgn(1 - s phi) sqrt(|1 - s phi|)`` (``F_s = A P_s``;
    the flow reverses past the supply pressure) is a quadratic in
    ``sqrt(|1 - s phi|)``: its root, written without cancellation, gives
    ``phi``. The force falls with the speed (the law's damping is at most
    ``a / b``) and is continuous through ``x_v = 0`` (``F = -a v / b``: the
    leakage alone) and through ``|P_L| = P_s``.
    """
    a, b = _orifice_ab(c)
    stall = c.area * c.supply_pressure
    opening, velocity = np.asarray(opening, float), np.asarray(velocity, float)
    s = np.where(opening < 0.0, -1.0, 1.0)
    beta = np.abs(opening) / (b * stall)
    margin = 1.0 + s * a * velocity / (b * stall)
    root = beta + np.sqrt(beta**2 + 4.0 * np.abs(margin))
    drop = np.divide(2.0 * np.abs(margin), root, out=np.zeros_like(root), where=root > 0.0)
    return stall * s * (1.0 - np.sign(margin) * drop**2)


def orifice_speed(opening, force, c: ActuatorConstants):
    """The piston speed [m/s] at which the orifice law gives ``force`` [N]
    at ``opening`` [V]: ``(K_q x_v sgn(d) sqrt(|d|) - C_l P_L) / A`` with
    ``d = 1 - sgn(x_v) P_L / P_s``, the steady speed against that load."""
    a, b = _orifice_ab(c)
    opening, force = np.asarray(opening, float), np.asarray(force, float)
    s = np.where(opening < 0.0, -1.0, 1.0)
    drop = 1.0 - s * force / (c.area * c.supply_pressure)
    return (opening * np.sign(drop) * np.sqrt(np.abs(drop)) - b * force) / a


def saturate(command, limit: float):
    """Valve command range ``[-limit, limit]`` [V]."""
    return np.clip(command, -limit, limit)


def dead_zone(spool, width):
    """Overlapped spool: ``sign(x) max(|x| - width, 0)``; ``width`` [V] one or per cylinder."""
    if np.all(np.asarray(width) <= 0.0):
        return spool
    return np.sign(spool) * np.maximum(np.abs(spool) - width, 0.0)


def spool_step(spool, command, tau: float, dt: float):
    """Exact step of ``tau x_dot = u - x`` with ``u`` held over ``dt``."""
    decay = math.exp(-dt / tau)
    return command + (spool - command) * decay


def steady_force(spool, velocity, k1, k2):
    """eq. 23 inverted: ``F_L = (u_v - k1 x_p_dot) / k2`` [N]."""
    return (spool - k1 * velocity) / k2


def effective_volume(lengths, c: ActuatorConstants):
    """``V_1 V_2 / (V_1 + V_2)`` [m^3] of an equal-area cylinder at ``lengths``."""
    x = np.clip(np.asarray(lengths) - c.min_length, 0.0, c.stroke)
    v1 = c.hose_volume + c.area * x
    v2 = c.hose_volume + c.area * (c.stroke - x)
    return v1 * v2 / (v1 + v2)


def steady_pressure(spool, velocity, c: ActuatorConstants):
    """Load pressure [Pa] where flow balances: ``(K_x x_v - A v) / (K_p + C_l)``."""
    return (c.flow_gain * spool - c.area * velocity) / (c.pressure_coeff + c.leakage)


def pressure_step(pressure, spool, velocity, lengths, c: ActuatorConstants, dt: float):
    """Exact step of the load-pressure ODE with inputs held over ``dt``,
    then the supply limit ``|P_L| <= P_s``."""
    rate = c.bulk_modulus * (c.pressure_coeff + c.leakage) / effective_volume(lengths, c)
    target = steady_pressure(spool, velocity, c)
    new = target + (pressure - target) * np.exp(-rate * dt)
    return np.clip(new, -c.supply_pressure, c.supply_pressure)


def friction_force(velocity, c: ActuatorConstants):
    """Seal friction on the piston [N], opposing ``velocity``."""
    if np.all(c.coulomb == 0.0) and np.all(c.viscous == 0.0):
        return np.zeros_like(velocity)
    return -(c.coulomb * np.tanh(velocity / c.stiction_speed) + c.viscous * velocity)


class HydraulicActuator(LeafSystem):
    """Valve command [V] and piston motion to cylinder force [N] for the plant.

    Input ports: ``valve_command`` (n) [V]; ``piston_state`` (2 n): cylinder
    lengths [m] then rates [m/s], n the legs (the constants' ``k1``). Output:
    ``actuator_force`` (n) [N], along each leg, extending positive. Discrete
    state, updated every plant step ``dt``: spool positions (n) [V] and, for
    ``compressible``, load pressures (n) [Pa].

    ``implicit_damping`` (n) [N s/m], when given, is damping the plant applies
    on the end-of-step speed (its stroke joints' own); the output adds it back
    on the start-of-step speed, so that the net force is the model's own up to
    that split (:func:`plant_damping`).
    """

    def __init__(self, constants: ActuatorConstants, dt: float, *, implicit_damping=None):
        super().__init__()
        self._c = constants
        self._dt = dt
        self._compressible = constants.model == "compressible"
        self._implicit = None if implicit_damping is None else np.asarray(implicit_damping, float)
        n = self._n = len(constants.k1)
        self._valve_command = self.DeclareVectorInputPort("valve_command", n)
        self._piston_state = self.DeclareVectorInputPort("piston_state", 2 * n)
        self._state = self.DeclareDiscreteState(2 * n if self._compressible else n)
        self.DeclarePeriodicDiscreteUpdateEvent(dt, 0.0, self._update)
        # At Simulator initialization: the steady state of the first command
        # (the valve law's hold is initialized before, as an unrestricted update).
        self.DeclareInitializationDiscreteUpdateEvent(self._initialize)
        self._force = self.DeclareVectorOutputPort(
            "actuator_force", BasicVector(n), self._calc_force,
            prerequisites_of_calc={self.xd_ticket(), self._piston_state.ticket()})

    @property
    def constants(self) -> ActuatorConstants:
        return self._c

    def get_input_port_valve_command(self):
        return self._valve_command

    def get_input_port_piston_state(self):
        return self._piston_state

    def get_output_port_actuator_force(self):
        return self._force

    def cylinder_force(self, actuator_force, velocity) -> np.ndarray:
        """The cylinder force [N] from this block's ``actuator_force`` and the
        piston speed ``velocity`` at the same instant: the output less the
        damping it adds back for the plant (all of it without any)."""
        if self._implicit is None:
            return np.asarray(actuator_force)
        return np.asarray(actuator_force) - self._implicit * np.asarray(velocity)

    def spool_and_pressure(self, context):
        x, n = context.get_discrete_state(self._state).get_value(), self._n
        return x[:n], (x[n:] if self._compressible else None)

    def _update(self, context, discrete_state):
        c = self._c
        x = context.get_discrete_state(self._state).get_value()
        command = saturate(self._valve_command.Eval(context), c.command_limit)
        new, n = np.empty_like(x), self._n
        new[:n] = spool_step(x[:n], command, c.spool_tau, self._dt)
        if self._compressible:
            piston = self._piston_state.Eval(context)
            new[n:] = pressure_step(x[n:], valve_opening(x[:n], c), piston[n:], piston[:n],
                                    c, self._dt)
        discrete_state.get_mutable_vector(self._state).SetFromVector(new)

    def _calc_force(self, context, output):
        c = self._c
        x, n = context.get_discrete_state(self._state).get_value(), self._n
        velocity = self._piston_state.Eval(context)[n:]
        if self._compressible:
            force = c.area * x[n:]
        elif c.model == "orifice":
            force = orifice_force(valve_opening(x[:n], c), velocity, c)
        else:
            force = steady_force(valve_opening(x[:n], c), velocity, c.k1, c.k2)
        force = force + friction_force(velocity, c)
        if self._implicit is not None:
            force = force + self._implicit * velocity
        output.SetFromVector(force)

    def _steady_state(self, command, piston_state) -> np.ndarray:
        """Spool at the saturated ``command`` and pressures balanced for the
        piston motion ``piston_state``."""
        c = self._c
        spool = saturate(np.asarray(command, float), c.command_limit)
        if not self._compressible:
            return spool
        pressure = np.clip(steady_pressure(valve_opening(spool, c),
                                           np.asarray(piston_state)[self._n:], c),
                           -c.supply_pressure, c.supply_pressure)
        return np.concatenate([spool, pressure])

    def _initialize(self, context, discrete_state):
        discrete_state.get_mutable_vector(self._state).SetFromVector(self._steady_state(
            self._valve_command.Eval(context), self._piston_state.Eval(context)))

    def set_steady_state(self, context, command, piston_state) -> None:
        """Spool at the saturated ``command`` and pressures balanced for the
        piston motion: no start-up transient (``context`` is this block's)."""
        context.SetDiscreteState(self._state, self._steady_state(command, piston_state))

    def configure_initial_command(self, command) -> None:
        """Nothing to configure: at Simulator initialization this block takes
        the steady state of the command and piston motion at its inputs."""


def damping_coefficient(c: ActuatorConstants) -> np.ndarray:
    """``k1 / k2 + b`` [N s/m]: the steady law's force drop per unit piston
    speed; for the orifice law its largest, at a closed valve, ``A^2 / C_l + b``."""
    if c.model == "orifice":
        return c.area**2 / c.leakage + c.viscous
    return c.k1 / c.k2 + c.viscous


def supports_primitives(c: ActuatorConstants) -> bool:
    """The steady law without Coulomb friction is linear in the piston speed,
    so Drake's primitive systems carry it exactly."""
    return c.model == "steady" and bool(np.all(c.coulomb == 0.0))


class SteadyValveActuator(Diagram):
    """The ``steady`` actuator built from Drake's primitive systems, so that no
    Python runs at the plant step: the same equations as
    :class:`HydraulicActuator` in ``steady`` mode without Coulomb friction.

    ``command_saturation`` (+-limit) -> ``valve_spool`` (the first-order
    spool, exact discretisation at the plant step, as :func:`spool_step`,
    its output ``(x_v + o) / k2`` with the null offset ``o``) ->
    ``actuator_force``. With a dead zone the spool's ``x_v + o`` feeds
    ``spool_overlap`` (``x - clip(x, +-d)``), then ``flow_gain`` (``1 / k2``).

    The law's damping ``-(k1 / k2 + b) v`` (:func:`damping_coefficient`):
    ``explicit_share`` of it acts here, on the start-of-step speed of the
    ``piston_state`` input (2 n), through the spool's feedthrough; the plant
    applies the rest (``add_rig_plant(stroke_damping=...)``). With
    ``explicit_share = 0`` the block has no ``piston_state`` input at all.

    Input port ``valve_command`` (n) [V]; output ``actuator_force`` (n) [N], n the legs:
    the law less the damping the plant applies (:meth:`cylinder_force`).
    """

    def __init__(self, constants: ActuatorConstants, dt: float, *, explicit_share: float = 1.0):
        super().__init__()
        c = constants
        if not supports_primitives(c):
            raise ValueError("SteadyValveActuator needs the steady model without Coulomb friction")
        self._c = c
        self.explicit_share = float(explicit_share)
        n = len(c.k1)
        eye = np.eye(n)
        builder = DiagramBuilder()
        limit = np.full(n, c.command_limit)
        saturation = builder.AddNamedSystem("command_saturation", Saturation(-limit, limit))
        builder.ExportInput(saturation.get_input_port(), "valve_command")
        decay = math.exp(-dt / c.spool_tau)
        speed = np.hstack([np.zeros((n, n)), -np.diag(damping_coefficient(c))])
        explicit = self.explicit_share > 0.0
        if np.any(c.dead_zone > 0.0):
            flow = self._spool_with_overlap(builder, saturation, decay, dt)
            gain = builder.AddNamedSystem("flow_gain", MatrixGain(np.diag(1.0 / c.k2)))
            builder.Connect(flow, gain.get_input_port())
            force = gain.get_output_port()
            if explicit:
                damping = builder.AddNamedSystem("damping", MatrixGain(explicit_share * speed))
                total = builder.AddNamedSystem("actuator_force", Adder(2, n))
                builder.Connect(force, total.get_input_port(0))
                builder.Connect(damping.get_output_port(), total.get_input_port(1))
                builder.ExportInput(damping.get_input_port(), "piston_state")
                force = total.get_output_port()
        elif explicit:
            # Linear throughout: one system, spool state x_v, inputs
            # [command, piston state], output x_v / k2 - share * (k1/k2 + b) v.
            # Each block crossed per plant step costs; this is the fewest.
            inputs = builder.AddNamedSystem("valve_inputs", Multiplexer([n, 2 * n]))
            self._spool = builder.AddNamedSystem("valve_spool", _spool_system(
                decay * eye, np.hstack([(1.0 - decay) * eye, np.zeros((n, 2 * n))]),
                np.diag(1.0 / c.k2), np.hstack([np.zeros((n, n)), explicit_share * speed]),
                c.null_offset / c.k2, dt))
            builder.Connect(saturation.get_output_port(), inputs.get_input_port(0))
            builder.Connect(inputs.get_output_port(), self._spool.get_input_port())
            builder.ExportInput(inputs.get_input_port(1), "piston_state")
            force = self._spool.get_output_port()
        else:
            self._spool = builder.AddNamedSystem("valve_spool", _spool_system(
                decay * eye, (1.0 - decay) * eye, np.diag(1.0 / c.k2), np.zeros((n, n)),
                c.null_offset / c.k2, dt))
            builder.Connect(saturation.get_output_port(), self._spool.get_input_port())
            force = self._spool.get_output_port()
        builder.ExportOutput(force, "actuator_force")
        builder.BuildInto(self)
        self.set_name("hydraulic_actuator")

    def cylinder_force(self, actuator_force, velocity) -> np.ndarray:
        """The whole law ``(x_v - k1 v) / k2 - b v`` [N] from this block's
        ``actuator_force`` and the piston speed ``velocity`` at the same
        instant: the share of the damping the plant applies added back (the
        plant's own net actuation would cost a second SAP solve per query)."""
        rest = (1.0 - self.explicit_share) * damping_coefficient(self._c)
        return np.asarray(actuator_force) - rest * np.asarray(velocity)

    def _spool_with_overlap(self, builder, saturation, decay, dt):
        """The spool, then the dead zone ``x - clip(x, +-d)``: its output port."""
        n = len(self._c.k1)
        eye = np.eye(n)
        self._spool = builder.AddNamedSystem("valve_spool", _spool_system(
            decay * eye, (1.0 - decay) * eye, eye, np.zeros((n, n)), self._c.null_offset, dt))
        builder.Connect(saturation.get_output_port(), self._spool.get_input_port())
        band = np.array(np.broadcast_to(self._c.dead_zone, n), float)
        clip = builder.AddNamedSystem("spool_clip", Saturation(-band, band))
        overlap = builder.AddNamedSystem("spool_overlap", Adder(2, n))
        negate = builder.AddNamedSystem("spool_clip_negated", MatrixGain(-eye))
        spool = self._spool.get_output_port()
        builder.Connect(spool, clip.get_input_port())
        builder.Connect(clip.get_output_port(), negate.get_input_port())
        builder.Connect(spool, overlap.get_input_port(0))
        builder.Connect(negate.get_output_port(), overlap.get_input_port(1))
        return overlap.get_output_port()

    @property
    def constants(self) -> ActuatorConstants:
        return self._c

    def get_input_port_valve_command(self):
        return self.GetInputPort("valve_command")

    def get_input_port_piston_state(self):
        """None when the plant applies all the damping (``explicit_share = 0``)."""
        return self.GetInputPort("piston_state") if self.HasInputPort("piston_state") else None

    def get_output_port_actuator_force(self):
        return self.GetOutputPort("actuator_force")

    def set_steady_state(self, context, command, piston_state=None) -> None:
        """Spool at the saturated ``command`` (``context`` is this diagram's)."""
        spool_context = self.GetMutableSubsystemContext(self._spool, context)
        spool_context.SetDiscreteState(saturate(np.asarray(command, float), self._c.command_limit))

    def configure_initial_command(self, command) -> None:
        """The default state: the spool at the saturated first ``command`` [V]
        (primitive systems have no initialization events)."""
        self._spool.configure_default_state(saturate(np.asarray(command, float),
                                                     self._c.command_limit))


def _spool_system(a, b, c, d, offset, dt):
    """The discrete spool ``x[n+1] = a x + b u``, ``y = c x + d u + y0``, with
    ``y0 = offset`` (already in the output's units): a LinearSystem when the
    offset is 0."""
    if not np.any(offset != 0.0):
        return LinearSystem(a, b, c, d, dt)
    return AffineSystem(a, b, np.zeros(a.shape[0]), c, d, np.asarray(offset, float), dt)


def plant_damping(actuator, constants: ActuatorConstants) -> dict:
    """The damping the plant applies for the actuator ``actuator`` (its
    configuration) with ``constants``, as keyword arguments of
    :func:`hpm.plant.multibody.add_rig_plant`: for the steady law without
    Coulomb friction, ``implicit_damping_share`` of ``k1 / k2 + b`` on the
    end-of-step speed (``stroke_damping``) and the rest on the start-of-step
    speed (``start_of_step_damping``); for the orifice law that share of its
    damping at a closed valve (:func:`damping_coefficient`) on the end-of-step
    speed, the actuator adding the same back on the start-of-step speed; for
    every other model none, the actuator applying all of its force itself."""
    none = {"stroke_damping": None, "start_of_step_damping": None}
    if isinstance(actuator, OrificeActuator):
        share = actuator.implicit_damping_share
        if share <= 0.0:
            return none
        return {"stroke_damping": share * damping_coefficient(constants),
                "start_of_step_damping": None}
    if not (isinstance(actuator, SteadyActuator) and supports_primitives(constants)):
        return none
    share = actuator.implicit_damping_share
    total = damping_coefficient(constants)
    if share <= 0.0:
        return none
    return {"stroke_damping": share * total, "start_of_step_damping": (1.0 - share) * total}


def add_actuator(builder: DiagramBuilder, actuator, constants: ActuatorConstants, dt: float,
                 plant, piston_state):
    """Add the ``hydraulic_actuator`` block for ``actuator`` (its
    configuration) to ``builder`` and connect it to ``plant`` (built with
    :func:`plant_damping` of the same actuator): its force to the plant's
    actuation and, where the model needs the piston motion, ``piston_state()``
    (a callable giving the output port of the lengths and rates) to it.

    The interface of an actuator model: input ``valve_command`` (legs) [V],
    output ``actuator_force`` (legs) [N], optional input ``piston_state`` (2 legs),
    ``cylinder_force(actuator_force, velocity)`` (the whole cylinder force,
    the plant's share of the damping added back) and ``set_steady_state``.
    The steady law without Coulomb friction is linear in the piston speed
    and is built from Drake's primitives (:class:`SteadyValveActuator`),
    leaving its damping to the plant; the others are the
    :class:`HydraulicActuator` LeafSystem (the orifice law's with the share
    of its damping the plant applies)."""
    damping = plant_damping(actuator, constants)
    if isinstance(actuator, SteadyActuator) and supports_primitives(constants):
        block = builder.AddSystem(SteadyValveActuator(
            constants, dt, explicit_share=1.0 if damping["stroke_damping"] is None else 0.0))
    else:
        implicit = damping["stroke_damping"] if isinstance(actuator, OrificeActuator) else None
        block = builder.AddNamedSystem("hydraulic_actuator", HydraulicActuator(
            constants, dt, implicit_damping=implicit))
    builder.Connect(block.get_output_port_actuator_force(), plant.get_actuation_input_port())
    if block.get_input_port_piston_state() is not None:
        builder.Connect(piston_state(), block.get_input_port_piston_state())
    return block
