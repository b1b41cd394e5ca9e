# The rig fitted by `hpm fit` to paper_table3.yaml ('paper_table3') on a:
# 6 values and 0 relations fitted, sum of squared log residuals 0.06058, 300 evaluations (seed 0).
# Candidates: candidates.yaml on the 'paper' scenario. `hpm simulate --scenario` this file runs the fitted rig;
# its simulation.duration_s is the run length the fit used.
name: paper_fitted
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
    # fitted: 190.987 in [100, 600] (linear, start 352.5) on a
    counterbalance_force_N: 190.9872677
  valve:
    # fitted[0]: 0.0332201 in [0.0103, 0.0412] (log, start 0.0206) on a
    # fitted[1]: 0.0315901 in [0.00955, 0.0382] (log, start 0.0191) on a
    # fitted[2]: 0.0106602 in [0.0101, 0.0404] (log, start 0.0202) on a
    k1_V_per_mm_s: [0.03322008934, 0.0315901477, 0.0106602049]
    # fitted[0]: 0.0276138 in [0.0235, 0.094] (log, start 0.047) on a
    # fitted[1]: 0.0305658 in [0.0157, 0.0628] (log, start 0.0314) on a
    # fitted[2]: 0.0291325 in [0.0157, 0.0628] (log, start 0.0314) on a
    k2_V_per_N: [0.02761380173, 0.03056575066, 0.02913249695]
    command_limit_V: 10.0
    # fitted: 110.954 in [20, 150] (log, start 100) on a
    bandwidth_hz: 110.953895
    # fitted[0]: 0.137402 in [0, 0.5] (linear, start 0) on a
    # fitted[1]: 0.240276 in [0, 0.5] (linear, start 0) on a
    # fitted[2]: 0.124241 in [0, 0.5] (linear, start 0) on a
    dead_zone_V: [0.1374024104, 0.2402756342, 0.124241251]
    # fitted[0]: -0.185251 in [-0.3, 0.3] (linear, start 0) on a
    # fitted[1]: -0.290303 in [-0.3, 0.3] (linear, start 0) on a
    # fitted[2]: -0.190668 in [-0.3, 0.3] (linear, start 0) on a
    null_offset_V: [-0.1852506776, -0.2903025117, -0.1906679378]
  cylinder:
    bore_m: 0.025
    supply_pressure_Pa: 1000000.0
  # set by candidates.yaml
  actuator: !CompressibleActuator
    # fitted: 5.81666e+08 in [1e+08, 1.5e+09] (log, start 7e+08) on a
    bulk_modulus_Pa: 581665666.0
    # fitted: 0.000105586 in [2e-05, 0.0005] (log, start 0.00012) on a
    hose_volume_m3: 0.0001055859945
    leakage_share: 0.05
  friction:
    # fitted[0]: 16.682 in [0, 40] (linear, start 0) on a
    # fitted[1]: 2.98178 in [0, 40] (linear, start 0) on a
    # fitted[2]: 15.5442 in [0, 40] (linear, start 0) on a
    coulomb_N: [16.68202229, 2.981782311, 15.54419896]
    # fitted[0]: 49.8031 in [0, 300] (linear, start 0) on a
    # fitted[1]: 276.57 in [0, 300] (linear, start 0) on a
    # fitted[2]: 46.1845 in [0, 300] (linear, start 0) on a
    viscous_N_s_per_m: [49.80314255, 276.5700476, 46.18449294]
    stiction_speed_m_per_s: 0.002
  sensors:
    sample_period_s: 0.01
    quantization_m: 0.0
    noise_std_m: 0.0
    seed: 0
    # fitted: 7.00404 in [5, 500] (log, start 500) on a
    filter_hz: 7.004040645
controller:
  sample_period_s: 0.01
  # fitted: 0.007 in [0.002, 0.009] (linear, start 0.002) on a
  computation_delay_s: 0.007
  kp_per_s: 20.0
  # derived: eq. 30 calibration run on this rig (32 constant-command runs of 0.5 s, slope from 0.2 s)
  k1_V_per_mm_s: [0.031814247457966856, 0.03620138593603231, 0.029100521958397293]
  # derived: eq. 30 calibration run on this rig (32 constant-command runs of 0.5 s, slope from 0.2 s)
  k2_V_per_N: [0.034275360183381766, 0.03375315551988516, 0.03142401961040894]
  # derived: Table 1's CAD masses, the rig's own
  mass_estimate_factor: 1.0
  # derived: the authors' support model, 352.5 N (about 100 N per cylinder), less this rig's 190.987 N
  counterbalance_error_N: 161.5127323
  ccpm:
    kv_per_s: 40.0
    kiv_per_s2: 100.0
    integral_limit_m_s: 0.005
    contour_window_s: 0.5
simulation:
  time_step_s: 0.001
  # fitted: 6.14 in [4, 22] (linear, start 10) on a
  duration_s: 6.14
  max_constraint_gap_m: 0.0001
  guard_interval_s: 0.5
