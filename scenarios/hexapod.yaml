# The reference hexapod: a six-legged Stewart-Gough motion base of 250 kg on a
# free platform (no support). Its mechanics are a reference that independent
# models of the same rig are compared with: do not change them. Base joints on
# a 0.80 m circle at 120 k +- 15 deg, platform joints on a 0.50 m circle at
# 60 + 120 k +- 10 deg, each base joint joined to the nearest platform joint;
# home 1.00 m above the base, level, every leg 1.1112 m.
name: hexapod
rig:
  geometry: !CircleGeometry
    base_radius_m: 0.80
    base_angles_deg: [-15.0, 15.0, 105.0, 135.0, 225.0, 255.0]
    platform_radius_m: 0.50
    platform_angles_deg: [310.0, 50.0, 70.0, 170.0, 190.0, 290.0]
    min_length_m: 0.80
    max_length_m: 1.30
  support: !NoSupport
    home_pose: [0.0, 0.0, 1.00, 0.0, 0.0, 0.0]
  # Platform with its payload: 250 kg, centre of mass 0.10 m above the joint
  # plane, inertia about it in platform axes.
  platform:
    mass_kg: 250.0
    com_m: [0.0, 0.0, 0.10]
    ixx_kg_m2: 20.0
    iyy_kg_m2: 20.0
    izz_kg_m2: 35.0
  payload:
    mass_kg: 0.0
  # Each leg: a barrel (uniform solid cylinder) on a universal joint at the
  # base, centre of mass 0.35 m up the leg; a rod sliding in it to the
  # platform's spherical joint, centre of mass 0.35 m from that joint.
  leg:
    cylinder_mass_kg: 12.0
    cylinder_length_m: 0.70
    cylinder_radius_m: 0.05
    cylinder_com_m: 0.35
    piston_mass_kg: 6.0
    piston_length_m: 0.70
    piston_radius_m: 0.02
    piston_com_from_tip_m: 0.35
  # Hydraulics, sized for an industrial motion base of this size so that on
  # each reference motion (scenarios/motions) the feedforward valve command
  # stays within 80 % of its range and the load pressure within 80 % of the
  # supply. `hpm feasibility --scenario hexapod --trajectory heave --out DIR`
  # gives the peaks (friction excluded): the command 37.5 %, 32.5 % and 30.0 %
  # of its range on heave, roll_yaw and sway, the load pressure 2.8 %, 3.2 %
  # and 4.0 % of the supply. The legs ask at most 0.141 m/s (heave) and 777 N
  # (sway).
  #
  # Equal-area cylinders, as the paper's model has them: one piston area
  # A = pi bore^2 / 4 pushes and pulls. The rod is 40 mm (twice
  # leg.piston_radius_m); bored to 15 mm, 0.7 m of it is the 6 kg of
  # leg.piston_mass_kg. Pinned at both ends at the longest leg, 1.3 m, it
  # buckles at 151 kN, 7.7 times the stall force A P_s.
  cylinder:
    # 50 mm: the next bore of the ISO 3320 series (40, 50, 63 mm) above the
    # 40 mm rod. The rod sets it, not the force: A P_s = 19.6 kN is 25 times
    # the 777 N the reference motions need.
    bore_m: 0.050
    # 100 bar: the valve's 70 bar rated drop plus 30 bar of load pressure,
    # up to which the valve still passes its rated flow at full command; the
    # reference motions need at most 4 bar, the rest is for the feedback's
    # accelerations and a payload.
    supply_pressure_Pa: 1.0e7
  # The valve law's damping k1/k2 + viscous is 48.7 kN s/m per leg against a
  # 6 kg rod: taken explicitly at the 1 ms step it would drive the rod
  # unstable, so the plant takes all of it implicitly.
  actuator: !SteadyActuator
    implicit_damping_share: 1.0
  # A size-6 (NG6) servo-proportional valve per leg, given by its rating
  # (!RatedValve: eq. 23's k1, k2 follow from it, plant/valves.py).
  valve: !RatedValve
    # 40 l/min at 70 bar: 47.8 l/min at full command against no load on
    # 100 bar, 0.406 m/s through the bore, 2.9 times the legs' fastest
    # 0.141 m/s (16.7 l/min). The feedforward then peaks below 40 % of the
    # range, leaving the rest to the feedback; the next smaller usual
    # rating, 24 l/min, would take the heave to 61 %.
    rated_flow_l_min: 40.0
    # 70 bar across the valve, 35 bar per metering edge: the drop such
    # valves are rated at.
    rated_pressure_drop_Pa: 7.0e6
    # +-10 V: the usual command range of the valve's onboard electronics.
    command_limit_V: 10.0
    # 60 Hz: a usual small-signal -90 degree frequency of size-6
    # servo-proportional valves (the plant's spool is first order at it),
    # 85 times the fastest reference motion (0.7 Hz); at the loop's
    # crossover, near kp = 20 1/s (3.2 Hz), it lags 3 degrees.
    bandwidth_hz: 60.0
    # Zero-lapped spools, nulled: no dead zone, no offset.
    dead_zone_V: 0.0
    null_offset_V: 0.0
  # Hydrostatic rod and piston bearings, as servo cylinders of motion bases
  # have, leave the oil film's viscous shear and no breakaway force worth
  # modelling: 300 N s/m, 42 N at 0.141 m/s, 0.2 % of the stall force (hpm
  # feasibility excludes it: through eq. 23 it would add 0.02 V). A Coulomb
  # term would also act explicitly on the rod, as the damping above must not.
  friction:
    coulomb_N: 0.0
    viscous_N_s_per_m: 300.0
# The controller's valve constants are the rig's, as linear_valve derives
# them from the rated valve (k1 = A u_max / Q_0, k2 = u_max / (A P_s)).
controller:
  k1_V_per_mm_s: [0.024642, 0.024642, 0.024642, 0.024642, 0.024642, 0.024642]
  k2_V_per_N: [5.0930e-4, 5.0930e-4, 5.0930e-4, 5.0930e-4, 5.0930e-4, 5.0930e-4]
