# The rig fitted by `hpm fit` to paper_table3.yaml ('paper_table3') on a,b,calibration:
# 18 values and 0 relations fitted, sum of squared log residuals 2.179, 300 evaluations (seed 0).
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
    # fitted: 453.656 in [100, 600] (linear, start 352.5) on a,b,calibration
    counterbalance_force_N: 453.6561935
  valve:
    # fitted[0]: 0.0129342 in [0.0103, 0.0412] (log, start 0.0206) on a,b,calibration
    # fitted[1]: 0.0346517 in [0.00955, 0.0382] (log, start 0.0191) on a,b,calibration
    # fitted[2]: 0.0101017 in [0.0101, 0.0404] (log, start 0.0202) on a,b,calibration
    k1_V_per_mm_s: [0.01293422463, 0.03465172301, 0.01010173276]
    # fitted[0]: 0.0390732 in [0.0235, 0.094] (log, start 0.047) on a,b,calibration
    # fitted[1]: 0.0377015 in [0.0157, 0.0628] (log, start 0.0314) on a,b,calibration
    # fitted[2]: 0.026973 in [0.0157, 0.0628] (log, start 0.0314) on a,b,calibration
    k2_V_per_N: [0.03907315931, 0.03770149684, 0.02697301258]
    command_limit_V: 10.0
    # fitted: 25.3629 in [20, 150] (log, start 100) on a,b,calibration
    bandwidth_hz: 25.36286686
    # fitted[0]: 0.00377176 in [0, 0.5] (linear, start 0) on a,b,calibration
    # fitted[1]: 0.165926 in [0, 0.5] (linear, start 0) on a,b,calibration
    # fitted[2]: 0.0484569 in [0, 0.5] (linear, start 0) on a,b,calibration
    dead_zone_V: [0.003771760199, 0.1659259116, 0.04845689322]
    # fitted[0]: 0.17149 in [-0.3, 0.3] (linear, start 0) on a,b,calibration
    # fitted[1]: 0.166912 in [-0.3, 0.3] (linear, start 0) on a,b,calibration
    # fitted[2]: 0.103738 in [-0.3, 0.3] (linear, start 0) on a,b,calibration
    null_offset_V: [0.1714900627, 0.1669119442, 0.1037382482]
  cylinder:
    bore_m: 0.025
    supply_pressure_Pa: 1000000.0
  # set by candidates.yaml
  actuator: !CompressibleActuator
    # fitted: 1.38343e+09 in [1e+08, 1.5e+09] (log, start 7e+08) on a,b,calibration
    bulk_modulus_Pa: 1383431308.0
    # fitted: 0.000226969 in [2e-05, 0.0005] (log, start 0.00012) on a,b,calibration
    hose_volume_m3: 0.0002269690472
    leakage_share: 0.05
  friction:
    # fitted[0]: 12.3355 in [0, 40] (linear, start 0) on a,b,calibration
    # fitted[1]: 0.100955 in [0, 40] (linear, start 0) on a,b,calibration
    # fitted[2]: 21.6412 in [0, 40] (linear, start 0) on a,b,calibration
    coulomb_N: [12.33546491, 0.1009551309, 21.64122702]
    # fitted[0]: 80.1399 in [0, 300] (linear, start 0) on a,b,calibration
    # fitted[1]: 92.5651 in [0, 300] (linear, start 0) on a,b,calibration
    # fitted[2]: 32.1597 in [0, 300] (linear, start 0) on a,b,calibration
    viscous_N_s_per_m: [80.13986166, 92.56506191, 32.15966575]
    stiction_speed_m_per_s: 0.002
  sensors:
    sample_period_s: 0.01
    quantization_m: 0.0
    noise_std_m: 0.0
    seed: 0
    # fitted: 306.038 in [5, 500] (log, start 500) on a,b,calibration
    filter_hz: 306.0384412
controller:
  sample_period_s: 0.01
  # fitted: 0.002 in [0.002, 0.009] (linear, at its start) on a,b,calibration
  computation_delay_s: 0.002
  kp_per_s: 20.0
  # derived: eq. 30 calibration run on this rig (32 constant-command runs of 0.5 s, slope from 0.2 s)
  k1_V_per_mm_s: [0.022269079012122855, 0.033915734668164575, 0.026127235925939907]
  # derived: eq. 30 calibration run on this rig (32 constant-command runs of 0.5 s, slope from 0.2 s)
  k2_V_per_N: [0.04156805866689334, 0.03913640963136391, 0.028479370085255973]
  # derived: Table 1's CAD masses, the rig's own
  mass_estimate_factor: 1.0
  # derived: the authors' support model, 352.5 N (about 100 N per cylinder), less this rig's 453.656 N
  counterbalance_error_N: -101.15619349999997
  ccpm:
    kv_per_s: 40.0
    kiv_per_s2: 100.0
    integral_limit_m_s: 0.005
    contour_window_s: 0.5
simulation:
  time_step_s: 0.001
  # fitted: 15.85 in [4, 22] (linear, start 10) on a,b,calibration
  duration_s: 15.85
  max_constraint_gap_m: 0.0001
  guard_interval_s: 0.5
