# The shipped fitted rig: the fit on all twelve values of Table 3 (docs/fit/2026-12-15/ab/report.md,
# hpm fit --targets paper_table3 --fit-on a,b --budget 300 --seed 0).
# The rig fitted by `hpm fit` to paper_table3.yaml ('paper_table3') on a,b:
# 12 values and 0 relations fitted, sum of squared log residuals 0.2161, 300 evaluations (seed 0).
# Candidates: candidates.yaml on the 'paper' scenario. `hpm simulate --scenario` this file runs the fitted rig;
# its simulation.duration_s is the run length the fit used.
# Held out, this rig is one rig of many that fit Table 3: its IAE values (on the
# true stroke, docs/fit/2026-12-15/ab) are one rig's, with no interval. Against the ensembles of the
# 2026-12-21 fits (docs/fitting.md; benchmarks/fit.py --budget 150 --ensemble 100,
# values on the stroke readings): of the calibration constants, held out by the fit
# on (a) and (b), 5 of 6 measured values are inside their 90 % intervals (2.7-4.4x
# wide; k1.1 0.0206 outside 0.024 .. 0.103); this rig's own k1.1 0.103 and k1.2
# 0.0373 lie outside the intervals of the fit on (a), and so do its b1.1 37.5 and
# b1.3 28.6 mm s (intervals 5.9 .. 24.7 and 4.8 .. 23.3): the fit on (a) does not
# determine (b), and this rig sits in a basin that ensemble did not reach.
name: fitted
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
    # fitted: 467.825 in [100, 600] (linear, start 352.5) on a,b
    counterbalance_force_N: 467.8253968
  valve:
    # fitted[0]: 0.0155946 in [0.0103, 0.0412] (log, start 0.0206) on a,b
    # fitted[1]: 0.0363671 in [0.00955, 0.0382] (log, start 0.0191) on a,b
    # fitted[2]: 0.0158224 in [0.0101, 0.0404] (log, start 0.0202) on a,b
    k1_V_per_mm_s: [0.01559460768, 0.03636712897, 0.01582239867]
    # fitted[0]: 0.0420895 in [0.0235, 0.094] (log, start 0.047) on a,b
    # fitted[1]: 0.0332968 in [0.0157, 0.0628] (log, start 0.0314) on a,b
    # fitted[2]: 0.0288121 in [0.0157, 0.0628] (log, start 0.0314) on a,b
    k2_V_per_N: [0.04208954841, 0.03329683011, 0.02881209814]
    command_limit_V: 10.0
    # fitted: 110.597 in [20, 150] (log, start 100) on a,b
    bandwidth_hz: 110.5971851
    # fitted[0]: 0.0189886 in [0, 0.5] (linear, start 0) on a,b
    # fitted[1]: 0.193963 in [0, 0.5] (linear, start 0) on a,b
    # fitted[2]: 0.132794 in [0, 0.5] (linear, start 0) on a,b
    dead_zone_V: [0.01898860992, 0.1939630945, 0.1327939701]
    # fitted[0]: 0.224434 in [-0.3, 0.3] (linear, start 0) on a,b
    # fitted[1]: 0.254734 in [-0.3, 0.3] (linear, start 0) on a,b
    # fitted[2]: -0.128697 in [-0.3, 0.3] (linear, start 0) on a,b
    null_offset_V: [0.2244341276, 0.2547342172, -0.1286965764]
  cylinder:
    bore_m: 0.025
    supply_pressure_Pa: 1000000.0
  # set by candidates.yaml
  actuator: !CompressibleActuator
    # fitted: 1.49644e+09 in [1e+08, 1.5e+09] (log, start 7e+08) on a,b
    bulk_modulus_Pa: 1496439111.0
    # fitted: 0.000203167 in [2e-05, 0.0005] (log, start 0.00012) on a,b
    hose_volume_m3: 0.0002031668735
    leakage_share: 0.05
  friction:
    # fitted[0]: 25.6375 in [0, 40] (linear, start 0) on a,b
    # fitted[1]: 3.82036 in [0, 40] (linear, start 0) on a,b
    # fitted[2]: 14.3924 in [0, 40] (linear, start 0) on a,b
    coulomb_N: [25.63754129, 3.820364056, 14.39242515]
    # fitted[0]: 90.4054 in [0, 300] (linear, start 0) on a,b
    # fitted[1]: 111.464 in [0, 300] (linear, start 0) on a,b
    # fitted[2]: 137.898 in [0, 300] (linear, start 0) on a,b
    viscous_N_s_per_m: [90.40538587, 111.464047, 137.8981545]
    stiction_speed_m_per_s: 0.002
  sensors:
    sample_period_s: 0.01
    quantization_m: 0.0
    noise_std_m: 0.0
    seed: 0
    # fitted: 275.158 in [5, 500] (log, start 500) on a,b
    filter_hz: 275.1577622
controller:
  sample_period_s: 0.01
  # fitted: 0.003 in [0.002, 0.009] (linear, start 0.002) on a,b
  computation_delay_s: 0.003
  kp_per_s: 20.0
  # derived: eq. 30 calibration run on this rig (32 constant-command runs of 0.5 s, slope from 0.2 s)
  k1_V_per_mm_s: [0.10299264533732512, 0.03733451265815517, 0.03981667061032063]
  # derived: eq. 30 calibration run on this rig (32 constant-command runs of 0.5 s, slope from 0.2 s)
  k2_V_per_N: [0.04490979961514279, 0.035383200287795735, 0.030846538966520058]
  # derived: Table 1's CAD masses, the rig's own
  mass_estimate_factor: 1.0
  # derived: the authors' support model, 352.5 N (about 100 N per cylinder), less this rig's 467.825 N
  counterbalance_error_N: -115.32539680000002
  ccpm:
    kv_per_s: 40.0
    kiv_per_s2: 100.0
    integral_limit_m_s: 0.005
    contour_window_s: 0.5
simulation:
  time_step_s: 0.001
  # fitted: 19.05 in [4, 22] (linear, start 10) on a,b
  duration_s: 19.05
  max_constraint_gap_m: 0.0001
  guard_interval_s: 0.5
