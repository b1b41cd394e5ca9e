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
  # Hydraulics of an industrial motion base of this size (equal-area
  # cylinders, as the paper's model has them). A 32 mm bore on 100 bar
  # stalls at 8.0 kN, about 15 times the 523.5 N each leg holds at home, so
  # the load pressure stays near a tenth of the supply; the valve gives 0.3 m/s
  # unloaded at 10 V (k1 = 10 V / 300 mm/s, 14.5 l/min through the bore), twice
  # the legs' fastest rates on the reference motions; k2 = 10 V / (A P_s)
  # takes the command to the stall force at rest.
  cylinder:
    bore_m: 0.032
    supply_pressure_Pa: 1.0e7
  # The valve law's damping k1/k2 is 27 kN s/m per leg, against a 6 kg rod:
  # taken explicitly at the 1 ms step any share above 0.22 would drive the rod
  # unstable, so the plant takes all of it implicitly.
  actuator: !SteadyActuator
    implicit_damping_share: 1.0
  valve:
    k1_V_per_mm_s: [0.0333, 0.0333, 0.0333, 0.0333, 0.0333, 0.0333]
    k2_V_per_N: [0.00124, 0.00124, 0.00124, 0.00124, 0.00124, 0.00124]
controller:
  k1_V_per_mm_s: [0.0333, 0.0333, 0.0333, 0.0333, 0.0333, 0.0333]
  k2_V_per_N: [0.00124, 0.00124, 0.00124, 0.00124, 0.00124, 0.00124]
