# The paper's rig (the default scenario). Every value is the default of the
# dataclass that holds it in plant/parameters.py, where each one names its
# source in the paper or says why it is assumed. Copy this file to make a rig
# of your own; keys left out take those defaults.
name: paper
rig:
  geometry:
    radius_m: 0.4
    joint_angles_rad: [3.141592653589793, 5.235987755982988, 7.330382858376184]
    min_length_m: 0.5
    max_length_m: 0.9
    min_abs_det_jacobian: 0.1
  platform:
    mass_kg: 8.5
    ixx_kg_m2: 0.4538
    iyy_kg_m2: 0.7938
    izz_kg_m2: 1.2467
    thickness_m: 0.02
  payload:
    mass_kg: 38.5
    com_height_m: 0.06
    size_m: [0.3, 0.3, 0.1]
  leg:
    cylinder_mass_kg: 7.3
    piston_mass_kg: 6.5
    cylinder_com_m: 0.25
    cylinder_length_m: 0.5
    cylinder_radius_m: 0.035
    piston_com_from_tip_m: 0.25
    piston_length_m: 0.5
    piston_radius_m: 0.015
  support:
    counterbalance_force_N: 352.5
  valve:
    k1_V_per_mm_s: [0.0206, 0.0191, 0.0202]
    k2_V_per_N: [0.047, 0.0314, 0.0314]
    command_limit_V: 10.0
    bandwidth_hz: 100.0
    dead_zone_V: 0.0
  cylinder:
    bore_m: 0.025
    supply_pressure_Pa: 1000000.0
  actuator: !SteadyActuator
    implicit_damping_share: 0.5
  friction:
    coulomb_N: 0.0
    viscous_N_s_per_m: 0.0
    stiction_speed_m_per_s: 0.002
  sensors:
    sample_period_s: 0.01
    quantization_m: 0.0
    noise_std_m: 0.0
    seed: 0
controller:
  sample_period_s: 0.01
  computation_delay_s: 0.002
  kp_per_s: 20.0
  k1_V_per_mm_s: [0.0206, 0.0191, 0.0202]
  k2_V_per_N: [0.047, 0.0314, 0.0314]
  mass_estimate_factor: 1.0
  counterbalance_error_N: 0.0
  ccpm:
    kv_per_s: 40.0
    kiv_per_s2: 100.0
    integral_limit_m_s: 0.005
    contour_window_s: 0.5
simulation:
  time_step_s: 0.001
  duration_s: 10.0
  max_constraint_gap_m: 0.0001
  guard_interval_s: 0.5
