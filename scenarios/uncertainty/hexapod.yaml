# What is uncertain about the reference hexapod (scenarios/hexapod.yaml), as a
# sweep varies it: each entry is a dotted scenario key and its distribution,
# with the reason for its range. Sweeps name this set with
# `uncertainty: hexapod` (sweeps/hexapod_monte_carlo.yaml). `relative: true`
# draws a fraction x of the base value and sets base * (1 + x).
name: hexapod
description: >-
  Payload mass and centre of mass, each leg's viscous friction and each leg's
  valve constants of the reference hexapod.
parameters:
  # The hexapod's payload is part of its platform: rig.payload.mass_kg is 0
  # (a relative change of 0 is 0, and an absolute one cannot go below it), and
  # rig.platform is "platform with its payload", 250 kg. So the payload's
  # uncertainty is a relative change of rig.platform.mass_kg. Its inertia,
  # about the centre of mass, is left as it is: the change is a point mass
  # added at (or taken from) the centre of mass, which adds no inertia about
  # it. That is exact for such a mass and keeps the inertia valid for every
  # draw; a heavier payload of some extent would add some inertia too, which a
  # sweep can vary beside it (rig.platform.ixx_kg_m2, ...).
  rig.platform.mass_kg:
    distribution: uniform
    low: -0.2
    high: 0.2
    relative: true
    reason: >-
      Payload uncertainty, +-20 % of the 250 kg platform with its payload
      (+-50 kg), as a point mass at the centre of mass (inertia unchanged).
  # Where the payload sits on the platform is known to a few centimetres:
  # the centre of mass moves, the inertia about it stays.
  rig.platform.com_m[0]: &com
    distribution: uniform
    low: -0.05
    high: 0.05
    reason: >-
      Payload placement: the centre of mass within +-5 cm of its nominal
      place (0, 0, 0.10) m along each platform axis.
  rig.platform.com_m[1]: *com
  rig.platform.com_m[2]:
    distribution: uniform
    low: 0.05
    high: 0.15
    reason: Payload placement, +-5 cm about the nominal 0.10 m above the joint plane.
  # Per leg: the legs' bearings are fitted and wear each on its own. Only the
  # viscous term: the hexapod takes all of the valve law's damping implicitly,
  # which a Coulomb term would make explicit (the scenario refuses
  # rig.friction.coulomb_N > 0; scenarios/hexapod.yaml says why).
  rig.friction.viscous_N_s_per_m[0]: &viscous
    distribution: uniform
    low: -0.5
    high: 0.5
    relative: true
    reason: >-
      Oil-film shear of the hydrostatic bearings, 150-450 N s/m about the
      nominal 300: it goes with the oil's viscosity, which for a mineral oil
      changes by about half over 10-15 degC of working temperature.
  rig.friction.viscous_N_s_per_m[1]: *viscous
  rig.friction.viscous_N_s_per_m[2]: *viscous
  rig.friction.viscous_N_s_per_m[3]: *viscous
  rig.friction.viscous_N_s_per_m[4]: *viscous
  rig.friction.viscous_N_s_per_m[5]: *viscous
  # The controller's valve constants are the rated valve's (k1 = A u_max / Q_0,
  # k2 = u_max / (A P_s)); each real valve differs from its rating. The error
  # is put in the controller's constants, one per leg, as a calibration error;
  # the rig's valves keep their rating (rig.valve.rated_flow_l_min), so that
  # the same mismatch is not counted twice.
  controller.k1_V_per_mm_s[0]: &k1
    distribution: normal
    std: 0.05
    low: -0.1
    high: 0.1
    relative: true
    reason: >-
      k1 from the valve's rated flow: catalogues give a servo-proportional
      valve's flow to about +-10 % of its rating, valve to valve; 5 %
      standard deviation, at most 10 %.
  controller.k1_V_per_mm_s[1]: *k1
  controller.k1_V_per_mm_s[2]: *k1
  controller.k1_V_per_mm_s[3]: *k1
  controller.k1_V_per_mm_s[4]: *k1
  controller.k1_V_per_mm_s[5]: *k1
  controller.k2_V_per_N[0]: &k2
    distribution: normal
    std: 0.04
    low: -0.1
    high: 0.1
    relative: true
    reason: >-
      k2 is the chord of the orifice law through no load and stall at the
      supply pressure as set: the supply as regulated and each valve's
      pressure gain differ from it by a few per cent; 4 % standard deviation,
      at most 10 %, as the paper's calibrated k2 (scenarios/uncertainty/paper.yaml).
  controller.k2_V_per_N[1]: *k2
  controller.k2_V_per_N[2]: *k2
  controller.k2_V_per_N[3]: *k2
  controller.k2_V_per_N[4]: *k2
  controller.k2_V_per_N[5]: *k2
