"""Rig, controller and simulation parameters, one dataclass per physical part.

Paper values are the defaults and name their source (table or equation of
*Force computation and continuous path tracking for hydraulic parallel
manipulators*, Control Eng. Practice 2008). Every value the paper does not
report is marked ``ASSUMPTION`` with its reason. All fields are SI unless the
name carries another unit (``k1_V_per_mm_s``).

``pydrake.common.yaml.yaml_load_typed`` assigns fields one at a time, so the
dataclasses are not frozen; treat them as values all the same and vary them
with ``dataclasses.replace``.
"""


import dataclasses as dc
import typing
import math

__all__ = [
    "Geometry",
    "Platform",
    "Payload",
    "Leg",
    "Support",
    "Valve",
    "Cylinder",
    "Friction",
    "Sensors",
    "Rig",
    "CCPMGains",
    "Controller",
    "Simulation",
    "Scenario",
    "GRAVITY",
]

GRAVITY = 9.81  # [m/s^2]; NOTES section 8 uses 9.81


def _paper_joint_angles() -> list[float]:
    # eq. 5a/5b: th_i = pi + (2 pi / 3)(i - 1)
    return [math.pi + 2.0 * math.pi / 3.0 * i for i in range(3)]


@dc.dataclass
class Geometry:
    """Joint layout and stroke of the three legs."""

    # Table 1: platform and base diameters are both 800 mm.
    radius_m: float = 0.400
    # eq. 5a/5b: angular positions of the joints, same on platform and base [rad].
    joint_angles_rad: list[float] = dc.field(default_factory=_paper_joint_angles)
    # Section 5: cylinder 500 mm retracted, stroke 400 mm.
    min_length_m: float = 0.500
    max_length_m: float = 0.900
    # ASSUMPTION: |det J| below this is treated as too close to a singularity.
    # det J = 0.416 at the home pose; both paper trajectories stay above 0.399.
    min_abs_det_jacobian: float = 0.1


@dc.dataclass
class Platform:
    """The moving platform alone (Table 1, estimated by CAD)."""

    mass_kg: float = 8.5
    # Table 1 inertia about the platform centre [kg m^2]. ASSUMPTION: the
    # centre of mass is at the platform centre, where the support's revolute
    # axes cross (the paper gives no offset).
    ixx_kg_m2: float = 0.4538
    iyy_kg_m2: float = 0.7938
    izz_kg_m2: float = 1.2467
    # ASSUMPTION: visual only.
    thickness_m: float = 0.02


@dc.dataclass
class Payload:
    """Static payload fixed to the platform (Section 5: 38.5 kg)."""

    mass_kg: float = 38.5
    # ASSUMPTION: a uniform block centred on the platform axis, its centre of
    # mass this far above the platform centre (a 0.1 m thick block resting on
    # the platform top). The paper says only that the payload is static.
    com_height_m: float = 0.06
    # ASSUMPTION: block size [m] (x, y, z), for its inertia about its centre.
    size_m: list[float] = dc.field(default_factory=lambda: [0.30, 0.30, 0.10])


@dc.dataclass
class Leg:
    """One leg: a cylinder barrel on a universal joint at the base and a
    piston (with its rod) sliding along the barrel axis, joined to the
    platform by a ball joint at the rod tip.

    Masses are Table 1. Centre-of-mass positions and inertias are not in the
    paper. ASSUMPTION: each part is a uniform solid cylinder of the stated
    length and radius, barrel centred half-way up its 500 mm retracted length,
    piston-plus-rod centred half-way down its 500 mm length from the tip.
    """

    cylinder_mass_kg: float = 7.3
    piston_mass_kg: float = 6.5
    # ASSUMPTION: barrel COM distance from the base joint along the leg [m].
    cylinder_com_m: float = 0.25
    cylinder_length_m: float = 0.50
    cylinder_radius_m: float = 0.035
    # ASSUMPTION: piston-and-rod COM distance from the rod tip along the leg [m].
    piston_com_from_tip_m: float = 0.25
    piston_length_m: float = 0.50
    piston_radius_m: float = 0.015


@dc.dataclass
class Support:
    """The passive triangular support joining the platform centre to the base."""

    # ASSUMPTION (NOTES section 8): with the paper's k2 the static load alone
    # would need more than 10 V on cylinder 1, while the paper reports about
    # 100 N per cylinder. A constant upward force on the support (a
    # counterbalance) resolves this. Each cylinder carries a third of
    # platform plus payload and its own piston, (8.5 + 38.5) g / 3 + 6.5 g =
    # 217.5 N at the home pose; 3 * (217.5 N - 100 N) = 352.5 N leaves about
    # 100 N each. 0 gives the literal rig (scenarios/paper_literal.yaml).
    counterbalance_force_N: float = 352.5


@dc.dataclass
class Valve:
    """Proportional valve with its true calibration constants (eq. 23)."""

    # Section 5.2 calibration, cylinders 1/2/3.
    k1_V_per_mm_s: list[float] = dc.field(default_factory=lambda: [0.0206, 0.0191, 0.0202])
    k2_V_per_N: list[float] = dc.field(default_factory=lambda: [0.0470, 0.0314, 0.0314])
    # Section 5: +-10 V command, 100 Hz bandwidth.
    command_limit_V: float = 10.0
    bandwidth_hz: float = 100.0
    # Section 5 mentions a small dead zone around zero spool without a value;
    # the paper's model has none, so the default is 0.
    dead_zone_V: float = 0.0


@dc.dataclass
class Cylinder:
    """The cylinders' hydraulic hardware, whatever actuator model drives them."""

    # ASSUMPTION: 25 mm bore, equal-area (double-rod) piston, as eqs. 21-22
    # use a single area A_p. With 10 bar supply it stalls at 491 N, above
    # the 213-318 N that +-10 V gives at rest through the steady law, so the
    # supply limit binds only when the load drives the piston against the valve.
    bore_m: float = 0.025
    # Section 5: supply pressure 10 bar.
    supply_pressure_Pa: float = 1.0e6


@dc.dataclass
class SteadyActuator:
    """The paper's actuator (eqs. 20-23 read as a plant): the cylinder force
    follows the spool at once, ``F = (x_v - k1 x_p_dot) / k2``."""

    # Share of the law's velocity damping (k1 / k2 + viscous) that the plant
    # applies implicitly, as the stroke joints' own damping on the end-of-step
    # velocity; the rest acts on the start-of-step velocity (a force on the
    # plant's state). 0.5 is the trapezoidal rule: the damping's first-order
    # step error cancels. Used while the law is linear in the piston speed
    # (no Coulomb friction); otherwise all of it is explicit.
    implicit_damping_share: float = 0.5


@dc.dataclass
class CompressibleActuator:
    """Merritt's actuator (Hydraulic Control Systems, 1967, ch. 5): the load
    pressure as a state, from the flow balance with the oil's compressibility
    in both chambers and the hoses; its steady limit is :class:`SteadyActuator`."""

    # ASSUMPTION: oil with some entrained air and hose compliance [Pa].
    bulk_modulus_Pa: float = 7.0e8
    # ASSUMPTION: 2 m of 8 mm hose plus valve ports per chamber [m^3].
    hose_volume_m3: float = 1.2e-4
    # ASSUMPTION: share of (C_l + K_p) that is internal leakage C_l; the
    # steady law fixes only the sum (eq. 23).
    leakage_share: float = 0.05


# The actuator model: one tag in a scenario file (``actuator: !CompressibleActuator
# {...}``), each with its own fields (systems/hydraulics.py: ACTUATOR_MODELS).
ActuatorModel = typing.Union[SteadyActuator, CompressibleActuator]


@dc.dataclass
class Friction:
    """Seal friction per cylinder; the paper's model has none."""

    coulomb_N: float = 0.0
    viscous_N_s_per_m: float = 0.0
    # ASSUMPTION: speed over which Coulomb friction is smoothed (tanh) [m/s].
    stiction_speed_m_per_s: float = 0.002


@dc.dataclass
class Sensors:
    """Stroke potentiometers (Section 5: sampled every 10 ms)."""

    sample_period_s: float = 0.01
    # 0 disables: resolution of the A/D step [m], noise standard deviation [m].
    quantization_m: float = 0.0
    noise_std_m: float = 0.0
    seed: int = 0


@dc.dataclass
class Rig:
    """The physical machine: everything the simulated plant is made of."""

    geometry: Geometry = dc.field(default_factory=Geometry)
    platform: Platform = dc.field(default_factory=Platform)
    payload: Payload = dc.field(default_factory=Payload)
    leg: Leg = dc.field(default_factory=Leg)
    support: Support = dc.field(default_factory=Support)
    valve: Valve = dc.field(default_factory=Valve)
    cylinder: Cylinder = dc.field(default_factory=Cylinder)
    actuator: ActuatorModel = dc.field(default_factory=SteadyActuator)
    friction: Friction = dc.field(default_factory=Friction)
    sensors: Sensors = dc.field(default_factory=Sensors)


@dc.dataclass
class CCPMGains:
    """Cross-coupled pre-compensation, eq. 29 (gains not in the paper)."""

    # ASSUMPTION: chosen by a 4 x 4 sweep on the default rig (kv in 5, 10,
    # 20, 40 1/s; kiv in 0, 20, 50, 100 1/s^2): the lowest contour IAE on both
    # trajectories (5.3 and 14.2 mm s against 143 and 172 mm s for velocity
    # control), with the loop gain per sample (K_p + K_v) T = 0.6 well below 2.
    kv_per_s: float = 40.0
    kiv_per_s2: float = 100.0
    # Anti-windup clamp on each component of the integral of E_r [m s]: the
    # integral can add at most K_iv * 0.005 = 0.5 m/s to the velocity command.
    integral_limit_m_s: float = 0.005
    # Nearest-point search window around the current time [s]: well inside
    # trajectory 2's 1.67 s period, so the search stays on the current turn
    # of its helical link-space path. Centred on the time, it also ties E_r
    # to the current setpoint: where the platform lags by more (CCPM without
    # computed force on trajectory 1, 0.64 s at 1.5-1.7 s) the nearest point
    # is the window's edge. Centred on the last nearest point instead, the
    # search follows the lag and that run falls behind (IAE 268/354/353
    # against 13.0/4.5/4.5 mm s).
    contour_window_s: float = 0.5


@dc.dataclass
class Controller:
    """The rig computer: what the controller believes and its gains."""

    sample_period_s: float = 0.01  # Section 5: 10 ms
    # ASSUMPTION: A/D conversion, computation and D/A output take 2 ms: a
    # command computed from the samples at t_k drives the valve from t_k + 2 ms.
    computation_delay_s: float = 0.002
    kp_per_s: float = 20.0  # eq. 25
    # The controller's calibrated constants; default equal to the rig's.
    k1_V_per_mm_s: list[float] = dc.field(default_factory=lambda: [0.0206, 0.0191, 0.0202])
    k2_V_per_N: list[float] = dc.field(default_factory=lambda: [0.0470, 0.0314, 0.0314])
    # Scale of the controller's mass and inertia estimates against the rig's
    # (1 = exact model).
    mass_estimate_factor: float = 1.0
    ccpm: CCPMGains = dc.field(default_factory=CCPMGains)


@dc.dataclass
class Simulation:
    # ASSUMPTION: plant step. Halving it changes no IAE by more than 0.4 %
    # (benchmarks/bench.py measures it).
    time_step_s: float = 0.001
    # ASSUMPTION: the paper does not give the trajectories' duration.
    duration_s: float = 10.0
    # A run stops when a ball constraint opens wider than this [m]; the paper's
    # runs keep the chains closed to about 1e-8 m.
    max_constraint_gap_m: float = 1e-4
    # Simulated time between the run guard's checks (finite state, closed
    # chains, solvable forward kinematics) [s]. Each check is Python work
    # after a stretch of Drake's C++, about 0.4 ms cold: at 0.1 s that was
    # 4 % of a 10 s run, at 0.5 s it is under 1 %.
    guard_interval_s: float = 0.5


@dc.dataclass
class Scenario:
    # Empty: the file's stem ("paper" for scenarios/paper.yaml).
    name: str = ""
    rig: Rig = dc.field(default_factory=Rig)
    controller: Controller = dc.field(default_factory=Controller)
    simulation: Simulation = dc.field(default_factory=Simulation)
