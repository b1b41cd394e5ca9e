"""Rig, controller and simulation parameters, one dataclass per physical part.

Paper values are the defaults and name their source (table or equation of
*Force computation and continuous path tracking for hydraulic parallel
manipulators*, Control Eng. Practice 2008). Every value the paper does not
report declares the assumption it rests on (``param(..., assumed=...)``). All fields are SI unless the
name carries another unit (``k1_V_per_mm_s``).

Scenario files are read by :mod:`hpm.plant.scenario`; Drake's
``yaml_dump_typed`` writes them back (a union field as a tag,
``!CompressibleActuator``). The dataclasses are frozen values: a rig is
changed through :func:`hpm.plant.scenario.with_changes`, which takes dotted
keys as ``--set`` does and checks the result as the YAML loader does, and
whatever reaches a simulation is checked there too.
"""


import dataclasses as dc
import typing
import math

from .ranges import param

__all__ = [
    "LEGS",
    "Geometry",
    "CircleGeometry",
    "PointGeometry",
    "GeometryModel",
    "Platform",
    "Payload",
    "Leg",
    "Support",
    "NoSupport",
    "SupportModel",
    "Valve",
    "RatedValve",
    "ValveModel",
    "Cylinder",
    "Friction",
    "Sensors",
    "OrificeActuator",
    "PerLeg",
    "Points",
    "per_leg",
    "COORDINATES",
    "Rig",
    "CCPMGains",
    "Controller",
    "MultibodyPlant",
    "ReducedPlant",
    "PlantModel",
    "Simulation",
    "Scenario",
    "GRAVITY",
]

GRAVITY = 9.81  # [m/s^2]

# The number of the rig's legs, as a length in a field's Range: a per-leg list
# has as many items as the rig has legs (resolved on the scenario: rig.legs).
LEGS = "rig.legs"

# A per-leg value: one number for every leg, or one each. The list comes
# first so that Drake's ``yaml_dump_typed`` writes a list as a list (it cannot
# write a union's later member that is not a plain scalar).
PerLeg = list[float] | float

# Points, one row [x, y, z] [m] per leg.
Points = list[list[float]]


def per_leg(value, legs: int = 3) -> list[float]:
    """The ``legs`` values of a :data:`PerLeg` field (a number stands for all)."""
    if isinstance(value, (list, tuple)):
        return [float(v) for v in value]
    return [float(value)] * legs



def _paper_joint_angles() -> list[float]:
    # eq. 5a/5b: th_i = pi + (2 pi / 3)(i - 1)
    return [math.pi + 2.0 * math.pi / 3.0 * i for i in range(3)]


def _circle(radius: float, angles_deg) -> list[list[float]]:
    return [[radius * math.cos(math.radians(a)), radius * math.sin(math.radians(a)), 0.0]
            for a in angles_deg]


# The reference hexapod (scenarios/hexapod.yaml): legs 1-6 by base angle, each
# base joint joined to the nearest platform joint.
_HEXAPOD_BASE_DEG = [-15.0, 15.0, 105.0, 135.0, 225.0, 255.0]
_HEXAPOD_PLATFORM_DEG = [310.0, 50.0, 70.0, 170.0, 190.0, 290.0]


@dc.dataclass(frozen=True)
class LegLayout:
    """What every layout of N legs states besides where its joints are: the
    stroke and, optionally, each universal joint's first axis."""

    # Section 5: cylinder 500 mm retracted, stroke 400 mm.
    # At least 0.2 m: the support column drawn from the base is 0.1 m shorter.
    min_length_m: PerLeg = param(0.500, unit="m", low=0.2, high=10.0, broadcast_length=LEGS,
                                 doc="joint-to-joint length of a retracted cylinder, all or per "
                                     "leg (Section 5)")
    max_length_m: PerLeg = param(0.900, unit="m", low="rig.geometry.min_length_m", high=10.0,
                                 low_open=True, broadcast_length=LEGS,
                                 doc="joint-to-joint length of an extended cylinder, all or "
                                     "per leg (Section 5)")
    universal_axes: Points = param(
        factory=list, unit="1", length=LEGS, row_length=3, low=-1.0, high=1.0,
        empty_ok=True,
        doc="each universal joint's first axis in world; empty: unit(e_z x n_home)")

    @property
    def legs(self) -> int:
        return len(self.base_points())

    def base_points(self) -> list[list[float]]:
        """The base joints in world, one row per leg [m]."""
        raise NotImplementedError

    def platform_points(self) -> list[list[float]]:
        """The platform joints in the platform frame, one row per leg [m]."""
        raise NotImplementedError


@dc.dataclass(frozen=True)
class Geometry(LegLayout):
    """The paper's layout: base and platform joints on circles of one radius
    at the same angles, so every leg is vertical when the platform is level."""

    # Table 1: platform and base diameters are both 800 mm.
    radius_m: float = param(0.400, unit="m", low=0.01, high=10.0,
                            doc="radius of the joint circles on platform and base (Table 1)")
    # eq. 5a/5b: angular positions of the joints, same on platform and base [rad].
    joint_angles_rad: list[float] = param(factory=_paper_joint_angles, unit="rad",
                                          length=LEGS, low=-4 * math.pi, high=4 * math.pi,
                                          doc="angular positions of the joints, one per leg, "
                                              "eqs. 5a/5b")
    min_abs_det_jacobian: float = param(
        0.1, unit="1", low=0.0, high=100.0,
        doc="smallest |det J| a desired path may reach (assumed)",
        assumed="|det J| below this is treated as too close to a singularity; det J = 0.416 "
                "at the home pose and both paper trajectories stay above 0.399")

    @property
    def legs(self) -> int:
        return len(self.joint_angles_rad)

    def base_points(self) -> list[list[float]]:
        r = self.radius_m
        return [[r * math.cos(t), r * math.sin(t), 0.0] for t in self.joint_angles_rad]

    def platform_points(self) -> list[list[float]]:
        return self.base_points()


@dc.dataclass(frozen=True)
class _LayoutLimits(LegLayout):
    """What limits a layout given by its joints: each leg's stroke and how near a
    singularity a pose may come."""

    max_condition_number: float = param(
        100.0, unit="1", low=1.0, high=1.0e12,
        doc="largest condition number of the scaled Jacobian a pose may have (assumed)",
        assumed="the Jacobian dl/dq with its angular columns divided by the platform joints' "
                "mean radius (so that every column is in metres per metre); the reference "
                "hexapod has 3.13 at home. Past 100 a leg force of 1 N can ask for 100 N of "
                "another to hold a load: treated as too close to a singularity")
    min_length_m: PerLeg = param(0.80, unit="m", low=0.01, high=100.0, broadcast_length=LEGS,
                                 doc="joint-to-joint length of a retracted leg, all or per leg")
    max_length_m: PerLeg = param(1.30, unit="m", low="rig.geometry.min_length_m", high=100.0,
                                 low_open=True, broadcast_length=LEGS,
                                 doc="joint-to-joint length of an extended leg, all or per leg")


@dc.dataclass(frozen=True)
class CircleGeometry(_LayoutLimits):
    """Base joints on a circle in the base plane, platform joints on another
    in the platform frame's z = 0 plane, each leg at its own angles. The
    defaults are the reference hexapod (scenarios/hexapod.yaml)."""

    base_radius_m: float = param(0.80, unit="m", low=0.01, high=100.0,
                                 doc="radius of the base joints' circle")
    base_angles_deg: list[float] = param(factory=_HEXAPOD_BASE_DEG.copy, unit="deg",
                                         length=LEGS, low=-720.0, high=720.0,
                                         doc="angle of each leg's base joint, from world x")
    platform_radius_m: float = param(0.50, unit="m", low=0.01, high=100.0,
                                     doc="radius of the platform joints' circle")
    platform_angles_deg: list[float] = param(factory=_HEXAPOD_PLATFORM_DEG.copy, unit="deg",
                                             length=LEGS, low=-720.0, high=720.0,
                                             doc="angle of each leg's platform joint, from "
                                                 "the platform's x")

    @property
    def legs(self) -> int:
        return len(self.base_angles_deg)

    def base_points(self) -> list[list[float]]:
        return _circle(self.base_radius_m, self.base_angles_deg)

    def platform_points(self) -> list[list[float]]:
        return _circle(self.platform_radius_m, self.platform_angles_deg)


@dc.dataclass(frozen=True)
class PointGeometry(_LayoutLimits):
    """Any layout: each leg's base joint in world and platform joint in the
    platform frame, as points. The defaults are the reference hexapod's."""

    base_points_m: Points = param(factory=lambda: _circle(0.80, _HEXAPOD_BASE_DEG), unit="m",
                                  length=LEGS, row_length=3, low=-100.0, high=100.0,
                                  doc="each leg's base joint [x, y, z] in world")
    platform_points_m: Points = param(factory=lambda: _circle(0.50, _HEXAPOD_PLATFORM_DEG),
                                      unit="m", length=LEGS, row_length=3, low=-100.0,
                                      high=100.0,
                                      doc="each leg's platform joint [x, y, z] in the platform "
                                          "frame")

    @property
    def legs(self) -> int:
        return len(self.base_points_m)

    def base_points(self) -> list[list[float]]:
        return [list(map(float, p)) for p in self.base_points_m]

    def platform_points(self) -> list[list[float]]:
        return [list(map(float, p)) for p in self.platform_points_m]


# The layout: untagged, the paper's (``geometry: {radius_m: ...}``); tagged,
# ``geometry: !CircleGeometry {...}`` or ``!PointGeometry {...}``.
GeometryModel = typing.Union[Geometry, CircleGeometry, PointGeometry]


@dc.dataclass(frozen=True)
class Platform:
    """The moving platform alone (Table 1, estimated by CAD)."""

    mass_kg: float = param(8.5, unit="kg", doc="platform mass (Table 1)", low=0.01, high=1.0e4)
    # Table 1 inertia about the platform centre [kg m^2].
    ixx_kg_m2: float = param(0.4538, unit="kg m^2", low=1.0e-6, high=1.0e4,
                             doc="platform inertia about x through its centre (Table 1)",
                             assumed="the platform's centre of mass is at its centre, where the "
                                     "support's revolute axes cross (the paper gives no offset)")
    iyy_kg_m2: float = param(0.7938, unit="kg m^2", low=1.0e-6, high=1.0e4,
                             doc="platform inertia about y through its centre (Table 1)")
    izz_kg_m2: float = param(1.2467, unit="kg m^2", low=1.0e-6, high=1.0e4,
                             doc="platform inertia about z through its centre (Table 1)")
    # A platform whose centre of mass is off its joint plane (a motion
    # simulator's cabin) states where, and its inertia is about that point.
    com_m: list[float] = param([0.0, 0.0, 0.0], unit="m", length=3, low=-10.0, high=10.0,
                               doc="platform centre of mass in the platform frame; the inertia "
                                   "is about it")
    ixy_kg_m2: float = param(0.0, unit="kg m^2", low=-1.0e4, high=1.0e4,
                             doc="product of inertia xy (platform axes, about its centre of "
                                 "mass)")
    ixz_kg_m2: float = param(0.0, unit="kg m^2", low=-1.0e4, high=1.0e4,
                             doc="product of inertia xz")
    iyz_kg_m2: float = param(0.0, unit="kg m^2", low=-1.0e4, high=1.0e4,
                             doc="product of inertia yz")
    thickness_m: float = param(0.02, unit="m", low=1.0e-4, high=1.0,
                               doc="platform thickness, for drawing only (assumed)",
                               assumed="visual only")


@dc.dataclass(frozen=True)
class Payload:
    """Static payload fixed to the platform (Section 5: 38.5 kg)."""

    mass_kg: float = param(38.5, unit="kg", low=0.0, high=1.0e4,
                           doc="static payload on the platform (Section 5)")
    com_height_m: float = param(
        0.06, unit="m", low=-10.0, high=10.0,
        doc="payload centre of mass above the platform centre (assumed)",
        assumed="a uniform block centred on the platform axis, its centre of mass this far "
                "above the platform centre (a 0.1 m thick block resting on the platform top); "
                "the paper says only that the payload is static")
    size_m: list[float] = param([0.30, 0.30, 0.10], unit="m", length=3, low=1.0e-4, high=10.0,
                                doc="payload block size x, y, z (assumed)",
                                assumed="block size (x, y, z), for its inertia about its centre")


@dc.dataclass(frozen=True)
class Leg:
    """One leg: a cylinder barrel on a universal joint at the base and a
    piston (with its rod) sliding along the barrel axis, joined to the
    platform by a ball joint at the rod tip.

    Masses are Table 1. Centre-of-mass positions and inertias are not in the
    paper: each part is assumed a uniform solid cylinder of the stated length
    and radius, centred half-way along it. Every field is one number for all
    legs or one per leg.
    """

    cylinder_mass_kg: PerLeg = param(7.3, unit="kg", low=1.0e-3, high=1.0e3, broadcast_length=LEGS,
                                    doc="cylinder barrel mass (Table 1)")
    piston_mass_kg: PerLeg = param(6.5, unit="kg", low=1.0e-3, high=1.0e3, broadcast_length=LEGS,
                                  doc="piston and rod mass (Table 1)")
    cylinder_com_m: PerLeg = param(
        0.25, unit="m", low=1.0e-3, high=10.0, broadcast_length=LEGS,
        doc="barrel centre of mass from the base joint (assumed)",
        assumed="the barrel's centre of mass half-way up its 500 mm retracted length")
    cylinder_length_m: PerLeg = param(
        0.50, unit="m", low=1.0e-3, high=10.0, broadcast_length=LEGS, doc="barrel length, for its inertia (assumed)",
        assumed="the barrel a uniform solid cylinder as long as the retracted cylinder")
    cylinder_radius_m: PerLeg = param(0.035, unit="m", low=1.0e-4, high=1.0, broadcast_length=LEGS,
                                     doc="barrel radius, for its inertia (assumed)",
                                     assumed="the barrel's radius, for its inertia")
    piston_com_from_tip_m: PerLeg = param(
        0.25, unit="m", low=1.0e-3, high=10.0, broadcast_length=LEGS,
        doc="piston-and-rod COM from the rod tip (assumed)",
        assumed="the piston-and-rod's centre of mass half-way down its 500 mm length from "
                "the tip")
    piston_length_m: PerLeg = param(
        0.50, unit="m", low=1.0e-3, high=10.0, broadcast_length=LEGS,
        doc="piston-and-rod length, for its inertia (assumed)",
        assumed="piston and rod a uniform solid cylinder as long as the retracted cylinder")
    piston_radius_m: PerLeg = param(0.015, unit="m", low=1.0e-4, high=1.0, broadcast_length=LEGS,
                                   doc="piston-and-rod radius, for its inertia (assumed)",
                                   assumed="the rod's radius, for its inertia")


@dc.dataclass(frozen=True)
class Support:
    """The paper's passive support: a vertical slider and a gimbal joining the
    platform centre to the base, leaving the platform ``z, alpha, beta``
    (``R = R_y(beta) R_x(alpha)``, eq. 5), with a constant upward force."""

    home_pose: list[float] = param(
        [0.6, 0.0, 0.0], unit="m, rad, rad", length=3, low=-100.0, high=100.0,
        doc="home pose z, alpha, beta: where the calibration runs, the joints' axes' pose")

    counterbalance_force_N: float = param(
        352.5, unit="N", low=-1.0e6, high=1.0e6,
        doc="upward force on the support (assumed: the paper's k2 needs it)",
        assumed="with the paper's k2 the static load alone would need more than 10 V on "
                "cylinder 1, while the paper reports about 100 N per cylinder. A constant "
                "upward force on the support (a counterbalance) resolves this. Each cylinder "
                "carries a third of platform plus payload and its own piston, (8.5 + 38.5) g / "
                "3 + 6.5 g = 217.5 N at the home pose; 3 * (217.5 N - 100 N) = 352.5 N leaves "
                "about 100 N each. 0 gives the literal rig (scenarios/paper_literal.yaml).")


@dc.dataclass(frozen=True)
class NoSupport:
    """No support: the legs alone carry a free platform, whose pose is
    ``x, y, z, roll, pitch, yaw`` (``R = R_z(yaw) R_y(pitch) R_x(roll)``); six
    legs for its six coordinates."""

    home_pose: list[float] = param(
        [0.0, 0.0, 1.0, 0.0, 0.0, 0.0], unit="m, m, m, rad, rad, rad", length=6, low=-100.0,
        high=100.0, doc="home pose x, y, z, roll, pitch, yaw: the universal joints' axes' pose")


# The support: untagged, the paper's; ``support: !NoSupport {...}`` for none.
SupportModel = typing.Union[Support, NoSupport]

# The coordinates each support leaves the platform, with their units.
COORDINATES = {Support: (("z", "m"), ("alpha", "rad"), ("beta", "rad")),
               NoSupport: (("x", "m"), ("y", "m"), ("z", "m"), ("roll", "rad"),
                           ("pitch", "rad"), ("yaw", "rad"))}


@dc.dataclass(frozen=True)
class _SpoolValve:
    """What every valve description states besides its flow: the command's
    range, the spool's bandwidth, its dead zone and its null offset."""

    # Section 5: +-10 V command, 100 Hz bandwidth.
    command_limit_V: float = param(10.0, unit="V", low=0.1, high=1000.0,
                                   doc="valve command range +- this (Section 5)")
    bandwidth_hz: float = param(100.0, unit="Hz", low=1.0e-3, high=1.0e5,
                                doc="valve spool bandwidth, first order (Section 5)")
    # Section 5 mentions a small dead zone around zero spool without a value;
    # the paper's model has none, so the default is 0. One number for all
    # three valves or one each: spools are lapped to a tolerance, not alike.
    dead_zone_V: PerLeg = param(0.0, unit="V", low=0.0, high="rig.valve.command_limit_V",
                                     high_open=True, broadcast_length=LEGS,
                                     doc="dead zone around zero spool, all or per cylinder "
                                         "(Section 5 gives no value)")
    # The command at which each spool passes no flow is not 0 V: the spool's
    # hydraulic null and the amplifier's electrical zero are set separately
    # and drift apart. The opening is the spool plus this, so an unloaded
    # cylinder drifts at null_offset_V / k1 with no command. The paper's
    # model has none. Beyond 1 V (10 % of the command range) a valve would be
    # re-nulled, not used.
    null_offset_V: PerLeg = param(0.0, unit="V", broadcast_length=LEGS, low=-1.0, high=1.0,
                                  doc="opening at zero command, all or per valve, in V of "
                                      "command (paper: none)")


@dc.dataclass(frozen=True)
class Valve(_SpoolValve):
    """Proportional valve with its true calibration constants (eq. 23): the
    command ``u = k1 v + k2 F`` moves the equal-area piston at ``v`` against
    the force ``F``. Its flow at full command against no load, ``A u_max /
    k1``, is what it is rated for (plant/valves.py: linear_valve)."""

    # Section 5.2 calibration, cylinders 1/2/3.
    k1_V_per_mm_s: list[float] = param([0.0206, 0.0191, 0.0202], unit="V/(mm/s)", length=LEGS,
                                       low=1.0e-6, high=10.0,
                                       doc="valve velocity constants, eq. 23 (Section 5.2)")
    k2_V_per_N: list[float] = param([0.0470, 0.0314, 0.0314], unit="V/N", length=LEGS, low=1.0e-6,
                                    high=10.0,
                                    doc="valve force constant per cylinder, eq. 23 (Section 5.2)")


@dc.dataclass(frozen=True)
class RatedValve(_SpoolValve):
    """A proportional valve given by its rating, as catalogues give it: the
    flow ``Q_N`` it passes at full command with the pressure drop ``dp_N``
    across it (both metering edges), in place of eq. 23's calibrated k1, k2.
    The defaults rate a size-6 (NG6) valve, as the reference hexapod has.

    Eq. 23's constants follow (plant/valves.py: linear_valve). A critically
    centred symmetric four-way valve with return at 0 feeding the equal-area
    cylinder passes ``Q = Q_N (u / u_max) sqrt((P_s - sgn(u) P_L) / dp_N)``
    (Merritt, Hydraulic Control Systems, 1967, ch. 3): at full command
    ``Q_0 = Q_N sqrt(P_s / dp_N)`` against no load, and nothing at the stall
    load ``P_L = P_s``. Assumed: the linear law is the chord of that
    full-command characteristic through those two points, ``u = u_max (A v /
    Q_0 + F / (A P_s))``, so ``k1 = A u_max / Q_0`` and ``k2 = u_max / (A
    P_s)``. Against a load that resists the motion the chord asks at least
    the orifice law's command wherever it is in range (``sqrt(1 - f) >= 1 -
    f`` at the share ``f`` of stall): a motion the linear law passes, the
    valve can do; a load that helps the motion (overrunning) it credits
    more than the valve does."""

    rated_flow_l_min: PerLeg = param(
        40.0, unit="l/min", low=1.0e-3, high=1.0e5, broadcast_length=LEGS,
        doc="flow at full command and the rated pressure drop, all or per valve (assumed)",
        assumed="40 l/min, a usual rating of a size-6 (NG6) servo-proportional valve, the "
                "reference hexapod's (scenarios/hexapod.yaml)")
    rated_pressure_drop_Pa: float = param(
        7.0e6, unit="Pa", low=1.0e4, high=1.0e8,
        doc="pressure drop across the valve (both metering edges) at its rated flow (assumed)",
        assumed="70 bar, 35 bar per metering edge: the drop servo-proportional valves are "
                "rated at")


# The valve: untagged, the paper's (k1, k2 of eq. 23); ``valve: !RatedValve
# {...}`` for one given by its rated flow.
ValveModel = typing.Union[Valve, RatedValve]


@dc.dataclass(frozen=True)
class Cylinder:
    """The cylinders' hydraulic hardware, whatever actuator model drives them.
    Assumed equal-area, as the paper's model is: one area ``A = pi bore^2 /
    4`` pushes and pulls; a rod's diameter (``leg.piston_radius_m``) sets
    the rod's mass only."""

    bore_m: float = param(
        0.025, unit="m", low=1.0e-3, high=1.0, doc="piston bore, equal-area piston (assumed)",
        assumed="25 mm bore, equal-area (double-rod) piston, as eqs. 21-22 use a single area "
                "A_p. The rod's area is not modelled: the paper gives no rod size, and its k1, "
                "k2 are one number per cylinder for both directions, which an area ratio would "
                "split. With 10 bar supply it stalls at 491 N, above the 213-318 N that +-10 V "
                "gives at rest through the steady law, so the supply limit binds only when the "
                "load drives the piston against the valve.")
    # Section 5: supply pressure 10 bar.
    supply_pressure_Pa: float = param(1.0e6, unit="Pa", low=1.0e4, high=1.0e8,
                                      doc="supply pressure (Section 5: 10 bar)")


@dc.dataclass(frozen=True)
class SteadyActuator:
    """The paper's actuator (eqs. 20-23 read as a plant): the cylinder force
    follows the spool at once, ``F = (x_v - k1 x_p_dot) / k2``."""

    # Share of the law's velocity damping (k1 / k2 + viscous) that the plant
    # applies implicitly, as the stroke joints' own damping on the end-of-step
    # velocity; the rest acts on the start-of-step velocity (a force on the
    # plant's state). 0.5 is the trapezoidal rule: the damping's first-order
    # step error cancels. Used while the law is linear in the piston speed
    # (no Coulomb friction); otherwise all of it is explicit.
    implicit_damping_share: float = param(0.5, unit="1", low=0.0, high=1.0,
                                          doc="share of the valve damping SAP applies implicitly")


@dc.dataclass(frozen=True)
class CompressibleActuator:
    """Merritt's actuator (Hydraulic Control Systems, 1967, ch. 5): the load
    pressure as a state, from the flow balance with the oil's compressibility
    in both chambers and the hoses; its steady limit is :class:`SteadyActuator`."""

    bulk_modulus_Pa: float = param(7.0e8, unit="Pa", low=1.0e6, high=1.0e10,
                                   doc="effective bulk modulus of oil, air and hoses (assumed)",
                                   assumed="oil with some entrained air and hose compliance")
    hose_volume_m3: float = param(1.2e-4, unit="m^3", low=1.0e-8, high=1.0,
                                  doc="oil volume between valve and piston per chamber (assumed)",
                                  assumed="2 m of 8 mm hose plus valve ports per chamber")
    leakage_share: float = param(0.05, unit="1", low=0.0, high=1.0, high_open=True,
                                 doc="share of (C_l + K_p) that is internal leakage (assumed)",
                                 assumed="the steady law fixes only the sum C_l + K_p (eq. 23)")


@dc.dataclass(frozen=True)
class OrificeActuator:
    """The valve's square-root orifice law (Merritt, Hydraulic Control
    Systems, 1967, chs. 3 and 5), steady: a critically centred symmetric four-way
    valve on ``rig.cylinder.supply_pressure_Pa`` with return at 0 feeds the
    equal-area cylinder, ``A v + C_l P_L = K_q x_v sqrt(1 - sgn(x_v) P_L / P_s)``,
    so the flow per volt falls as the load nears stall and differs with the
    flow's direction. ``K_q`` and ``C_l`` follow from ``k1, k2``: eq. 30
    fitted to this law at the calibration's loads returns them
    (systems/hydraulics.py: orifice_constants)."""

    # Share of the law's damping at null (A^2 / C_l + viscous) that the plant
    # applies on the end-of-step speed, the actuator adding it back at the
    # start-of-step speed: for a linear law this is SteadyActuator's split
    # (0.5: the trapezoidal rule); the law's own slope is at most this.
    implicit_damping_share: float = param(0.5, unit="1", low=0.0, high=1.0,
                                          doc="share of the valve damping SAP applies implicitly")
    calibration_payload_kg: float = param(
        38.5, unit="kg", low=0.0, high=1.0e4,
        doc="payload of the loaded calibration runs (Section 5.2, assumed)",
        assumed="the paper's k1, k2 come from calibration runs at the level pose with and "
                "without this payload (its text: \"the load 38.5 kg appears no apparent "
                "influence on the linearity\"), as hpm calibrate runs them; the valve's "
                "constants are those for which that calibration returns k1, k2.")
    calibration_speed_m_per_s: float = param(
        0.025, unit="m/s", low=0.0, high=1.0, low_open=True,
        doc="rms of the calibration runs' aimed speeds (assumed)",
        assumed="the calibration holds constant commands k1 v + k2 F aimed at speeds of this "
                "root mean square, about 0 at each load (hpm calibrate: +-20 and +-40 mm/s on "
                "a cylinder, half of that on the others: 25 mm/s). Where the law's flow per "
                "volt differs from 1 / k1 the speeds reached are offset from the aims, and how "
                "much that weighs in eq. 30's fit depends on how far the aims spread.")


# The actuator model: one tag in a scenario file (``actuator: !CompressibleActuator
# {...}``), each with its own fields (systems/hydraulics.py: ACTUATOR_MODELS).
ActuatorModel = typing.Union[SteadyActuator, CompressibleActuator, OrificeActuator]


@dc.dataclass(frozen=True)
class Friction:
    """Seal friction per cylinder; the paper's model has none."""

    # One number for all three cylinders or one each: seals and rods wear
    # and are fitted differently, so a real rig's cylinders differ.
    coulomb_N: PerLeg = param(0.0, unit="N", low=0.0, high=1.0e5,
                                   broadcast_length=LEGS,
                                   doc="Coulomb seal friction, all or per cylinder "
                                       "(the paper has none)")
    viscous_N_s_per_m: PerLeg = param(0.0, unit="N s/m", low=0.0, high=1.0e6,
                                           broadcast_length=LEGS,
                                           doc="viscous seal friction, all or per cylinder "
                                               "(the paper has none)")
    stiction_speed_m_per_s: float = param(
        0.002, unit="m/s", low=1.0e-6, high=1.0,
        doc="smoothing speed of Coulomb friction (assumed)",
        assumed="the speed over which Coulomb friction is smoothed (tanh)")


@dc.dataclass(frozen=True)
class Sensors:
    """Stroke potentiometers (Section 5: sampled every 10 ms)."""

    sample_period_s: float = param(0.01, unit="s", low="simulation.time_step_s", high=1.0,
                                   doc="stroke sensor sampling period (Section 5)")
    # 0 disables: resolution of the A/D step [m], noise standard deviation [m].
    quantization_m: float = param(0.0, unit="m", low=0.0, high=0.1,
                                  doc="stroke sensor resolution; 0 disables")
    noise_std_m: float = param(0.0, unit="m", low=0.0, high=0.1,
                               doc="stroke sensor noise standard deviation; 0 disables")
    seed: int = param(0, unit="1", doc="seed of the sensor noise", low=0, high=2**32 - 1)
    # A potentiometer's wiper signal is buffered and low-pass filtered before
    # the A/D converter (an RC stage against noise and aliasing above half
    # the sampling rate); an LVDT's demodulator needs one to remove its
    # carrier. First order, before the sample-and-hold; at constant speed v
    # the reading lags by v / (2 pi f). 0: none (the paper's model).
    filter_hz: float = param(0.0, unit="Hz", low=0.0, high=1.0e5,
                             doc="cut-off of the stroke signal's first-order filter; 0 disables")


@dc.dataclass(frozen=True)
class Rig:
    """The physical machine: everything the simulated plant is made of."""

    geometry: GeometryModel = dc.field(default_factory=Geometry)
    platform: Platform = dc.field(default_factory=Platform)
    payload: Payload = dc.field(default_factory=Payload)
    leg: Leg = dc.field(default_factory=Leg)
    support: SupportModel = dc.field(default_factory=Support)
    valve: ValveModel = dc.field(default_factory=Valve)
    cylinder: Cylinder = dc.field(default_factory=Cylinder)
    actuator: ActuatorModel = dc.field(default_factory=SteadyActuator)
    friction: Friction = dc.field(default_factory=Friction)
    sensors: Sensors = dc.field(default_factory=Sensors)

    @property
    def legs(self) -> int:
        """The number of legs (of the geometry's layout)."""
        return self.geometry.legs

    @property
    def coordinates(self) -> tuple[str, ...]:
        """The platform's coordinates the support leaves, ``("z", "alpha", "beta")``."""
        return tuple(name for name, _ in COORDINATES[type(self.support)])

    @property
    def coordinate_units(self) -> tuple[str, ...]:
        return tuple(unit for _, unit in COORDINATES[type(self.support)])


@dc.dataclass(frozen=True)
class CCPMGains:
    """Cross-coupled pre-compensation, eq. 29 (gains not in the paper)."""

    kv_per_s: float = param(
        40.0, unit="1/s", low=0.0, high=1.0e4,
        doc="CCPM proportional gain on the contour error, eq. 29 (assumed)",
        assumed="K_v and K_iv chosen by a 4 x 4 sweep on the default rig (kv in 5, 10, 20, 40 "
                "1/s; kiv in 0, 20, 50, 100 1/s^2): the lowest contour IAE on both trajectories "
                "(5.3 and 14.2 mm s against 143 and 172 mm s for velocity control), with the "
                "loop gain per sample (K_p + K_v) T = 0.6 well below 2.")
    kiv_per_s2: float = param(100.0, unit="1/s^2", low=0.0, high=1.0e6,
                              doc="CCPM integral gain, eq. 29 (assumed)",
                              assumed="chosen with K_v (controller.ccpm.kv_per_s)")
    # Anti-windup clamp on each component of the integral of E_r [m s]: the
    # integral can add at most K_iv * 0.005 = 0.5 m/s to the velocity command.
    integral_limit_m_s: float = param(0.005, unit="m s", low=1.0e-9, high=10.0,
                                      doc="clamp on the contour error integral (assumed)")
    # Nearest-point search window around the current time [s]: well inside
    # trajectory 2's 1.67 s period, so the search stays on the current turn
    # of its helical link-space path. Centred on the time, it also ties E_r
    # to the current setpoint: where the platform lags by more (CCPM without
    # computed force on trajectory 1, 0.64 s at 1.5-1.7 s) the nearest point
    # is the window's edge. Centred on the last nearest point instead, the
    # search follows the lag and that run falls behind (IAE 268/354/353
    # against 13.0/4.5/4.5 mm s).
    contour_window_s: float = param(0.5, unit="s", low="controller.sample_period_s", high=100.0,
                                    doc="nearest-point search window (assumed)")


@dc.dataclass(frozen=True)
class Controller:
    """The rig computer: what the controller believes and its gains."""

    # Section 5: 10 ms
    sample_period_s: float = param(0.01, unit="s", low="simulation.time_step_s", high=1.0,
                                   doc="controller sampling period (Section 5)")
    computation_delay_s: float = param(
        0.002, unit="s", low="simulation.time_step_s", high="controller.sample_period_s",
        high_open=True, doc="sample-to-command delay of the rig computer (assumed)",
        assumed="A/D conversion, computation and D/A output take 2 ms: a command computed from "
                "the samples at t_k drives the valve from t_k + 2 ms")
    # eq. 25
    kp_per_s: float = param(20.0, unit="1/s", low=0.0, high=1.0e4, low_open=True,
                            doc="proportional gain of the velocity controller, eq. 25")
    # The controller's calibrated constants; default equal to the rig's.
    k1_V_per_mm_s: list[float] = param([0.0206, 0.0191, 0.0202], unit="V/(mm/s)", length=LEGS,
                                       low=1.0e-6, high=10.0,
                                       doc="the controller's valve velocity constants, eq. 25")
    k2_V_per_N: list[float] = param([0.0470, 0.0314, 0.0314], unit="V/N", length=LEGS, low=1.0e-6,
                                    high=10.0,
                                    doc="the controller's valve force constants, eq. 25")
    # Scale of the controller's mass and inertia estimates against the rig's
    # (1 = exact model).
    mass_estimate_factor: float = param(1.0, unit="1", low=1.0e-3, high=100.0,
                                        doc="controller mass and inertia estimates over the rig's")
    # The controller's estimate of the support's counterbalance less the
    # rig's own [N] (0 = exact model): a rig whose support force is not known
    # exactly, as the paper's authors knew only "about 100 N per cylinder".
    counterbalance_error_N: float = param(0.0, unit="N", low=-1.0e6, high=1.0e6,
                                          doc="controller's counterbalance estimate less the rig's")
    ccpm: CCPMGains = dc.field(default_factory=CCPMGains)


@dc.dataclass(frozen=True)
class MultibodyPlant:
    """Drake's MultibodyPlant of the closed chain (plant/multibody.py): every
    body on its own joints, the legs closed on the platform by ball
    constraints, stepped by Drake's SAP solver. The reference model."""


@dc.dataclass(frozen=True)
class ReducedPlant:
    """The rig's forward dynamics in its own coordinates, compiled
    (plant/reduced.py, systems/reduced_plant.py): ``M(q) q_ddot = J^T F -
    h(q, q_dot)`` with the mechanics of plant/dynamics.py, stepped as Drake's
    SAP steps the MultibodyPlant (forces at the step's start, the plant's
    share of the valve damping on the legs' rates over the step, then ``q +=
    dt q_dot``), the actuator advanced with it in one compiled call per
    controller sample. It closes the chains exactly (no constraint gap) and
    stops with an error near a singular pose."""

    end_stop_beta: float = param(
        0.1, unit="1", low=1.0e-3, high=1.0,
        doc="near-rigid parameter of the stroke end stops (as the MultibodyPlant's)",
        assumed="the end stops are the MultibodyPlant's own: Drake's SAP limit constraint "
                "(sap_driver.cc, kBeta = 0.1) in its near-rigid regime, an impulse "
                "max(0, (v_hat - v) / R) with v_hat = -g / (2 dt) for the gap g to the limit "
                "and R = beta^2 / (4 pi^2) / (m_piston + dt d), d the damping the plant "
                "applies to that stroke: a stop that settles within a step, its "
                "penetration micrometres at most")


# The plant model of a run: untagged, the MultibodyPlant (``plant: !ReducedPlant {}``
# for the compiled one).
PlantModel = typing.Union[MultibodyPlant, ReducedPlant]


@dc.dataclass(frozen=True)
class Simulation:
    time_step_s: float = param(0.001, unit="s", low=1.0e-6, high=0.01,
                               doc="plant time step (assumed; benchmarks/bench.py)",
                               assumed="halving it changes no IAE by more than 0.4 % "
                                       "(benchmarks/bench.py measures it)")
    duration_s: float = param(10.0, unit="s", low="controller.sample_period_s", high=3600.0,
                              doc="simulated time of a run (the paper gives none)",
                              assumed="the paper does not give the trajectories' duration")
    # A run stops when a ball constraint opens wider than this [m]; the paper's
    # runs keep the chains closed to about 1e-8 m.
    max_constraint_gap_m: float = param(1e-4, unit="m", low=0.0, high=1.0, low_open=True,
                                        doc="widest ball-constraint gap before a run is stopped")
    # Simulated time between the run guard's checks (finite state, closed
    # chains, solvable forward kinematics) [s]. Each check is Python work
    # after a stretch of Drake's C++, about 0.4 ms cold: at 0.1 s that was
    # 4 % of a 10 s run, at 0.5 s it is under 1 %.
    guard_interval_s: float = param(0.5, unit="s", low="simulation.time_step_s", high=3600.0,
                                    doc="simulated time between the run guard's checks")
    plant: PlantModel = dc.field(default_factory=MultibodyPlant)


@dc.dataclass(frozen=True)
class Scenario:
    # Empty: the file's stem ("paper" for scenarios/paper.yaml).
    name: str = param("", unit="", pattern=r"([A-Za-z0-9_][A-Za-z0-9_.-]{0,63})?",
                      pattern_text="up to 64 letters, digits, '_', '.' or '-', not starting "
                                   "with '.' or '-' (no path)",
                      doc="the scenario's name, used as a folder name; empty: the file's stem")
    rig: Rig = dc.field(default_factory=Rig)
    controller: Controller = dc.field(default_factory=Controller)
    simulation: Simulation = dc.field(default_factory=Simulation)
    # Informative, not applied: what titles and legends name ("paper + 1
    # change"), kept with the scenario so that a run folder's scenario.yaml
    # says what it changed from the scenario it was loaded from.
    changes: list[str] = param(
        factory=list, unit="", pattern=r"[A-Za-z_][A-Za-z0-9_.\[\]]{0,199}=[^\n]{0,400}",
        pattern_text="dotted KEY=VALUE assignments (up to 200 and 400 characters)",
        doc="changes from the scenario it was loaded from, KEY=VALUE (already applied)")
