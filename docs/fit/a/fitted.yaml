# The rig fitted by `hpm fit` to paper_table3.yaml ('paper_table3') on a:
# 6 values and 0 relations fitted, sum of squared log residuals 0.2155, 146 evaluations (seed 0).
# Candidates: candidates_reduced.yaml on the 'paper' scenario. `hpm simulate --scenario` this file runs the fitted rig;
# its simulation.duration_s is the run length the fit used.
# Held out, against the 90 % interval of an ensemble of 100 rigs (effective size 1.4, error 0.214 in log: measurement 0.1, misfit 0.19):
#   b1.1: measured 39.87 outside 5.916 .. 24.68 (4.17x wide)
#   b1.2: measured 43.74 inside 8.858 .. 60.28 (6.81x wide)
#   b1.3: measured 24.93 outside 4.775 .. 23.29 (4.88x wide)
#   b2.1: measured 97.34 outside 128.1 .. 296.8 (2.32x wide)
#   b2.2: measured 176.6 inside 100.6 .. 227.7 (2.26x wide)
#   b2.3: measured 83.34 inside 37.32 .. 108.9 (2.92x wide)
#   k1.1: measured 0.0206 outside 0.03215 .. 0.0711 (2.21x wide)
#   k1.2: measured 0.0191 outside 0.04503 .. 0.6378 (14.16x wide)
#   k1.3: measured 0.0202 outside 0.02825 .. 0.05979 (2.12x wide)
#   k2.1: measured 0.047 inside 0.01856 .. 0.05099 (2.75x wide)
#   k2.2: measured 0.0314 inside 0.02391 .. 0.0488 (2.04x wide)
#   k2.3: measured 0.0314 inside 0.0183 .. 0.04022 (2.20x wide)
#   b1.1/a1.1: measured 0.971 outside 0.1051 .. 0.5618 (5.35x wide)
#   b1.2/a1.2: measured 0.936 inside 0.2104 .. 1.583 (7.52x wide)
#   b1.3/a1.3: measured 0.5276 outside 0.08882 .. 0.4707 (5.30x wide)
#   b2.1/a2.1: measured 0.5976 inside 0.4862 .. 1.332 (2.74x wide)
#   b2.2/a2.2: measured 0.8699 inside 0.5515 .. 1.601 (2.90x wide)
#   b2.3/a2.3: measured 0.9396 inside 0.3564 .. 1.055 (2.96x wide)
#   b2.1/b1.1: measured 2.441 outside 9.226 .. 39.84 (4.32x wide)
#   b2.2/b1.2: measured 4.037 inside 2.104 .. 23.26 (11.06x wide)
#   b2.3/b1.3: measured 3.342 inside 2.036 .. 14.69 (7.22x wide)
name: paper_fitted
rig:
  geometry:
    min_length_m: !!float '0.5'
    max_length_m: !!float '0.9'
    universal_axes: []
    radius_m: 0.4
    joint_angles_rad: [3.141592653589793, 5.235987755982988, 7.330382858376184]
    min_abs_det_jacobian: 0.1
  platform:
    mass_kg: 8.5
    ixx_kg_m2: 0.4538
    iyy_kg_m2: 0.7938
    izz_kg_m2: 1.2467
    com_m: [0.0, 0.0, 0.0]
    ixy_kg_m2: 0.0
    ixz_kg_m2: 0.0
    iyz_kg_m2: 0.0
    thickness_m: 0.02
  payload:
    mass_kg: 38.5
    com_height_m: 0.06
    size_m: [0.3, 0.3, 0.1]
  leg:
    cylinder_mass_kg: !!float '7.3'
    piston_mass_kg: !!float '6.5'
    cylinder_com_m: !!float '0.25'
    cylinder_length_m: !!float '0.5'
    cylinder_radius_m: !!float '0.035'
    piston_com_from_tip_m: !!float '0.25'
    piston_length_m: !!float '0.5'
    piston_radius_m: !!float '0.015'
  support:
    home_pose: [0.6, 0.0, 0.0]
    # fitted: 345.861 in [100, 600] (linear, start 352.5) on a
    counterbalance_force_N: 345.8607382
  valve:
    command_limit_V: 10.0
    # fitted: 98.5056 in [20, 150] (log, start 100) on a
    bandwidth_hz: 98.50559494
    # fitted[0]: 0.0910217 in [0, 0.5] (linear, start 0) on a
    # fitted[1]: 0.199628 in [0, 0.5] (linear, start 0) on a
    # fitted[2]: 0.0708306 in [0, 0.5] (linear, start 0) on a
    dead_zone_V: [0.09102172904, 0.1996281322, 0.07083055485]
    # fitted[0]: -0.0703811 in [-0.3, 0.3] (linear, start 0) on a
    # fitted[1]: 0.0706455 in [-0.3, 0.3] (linear, start 0) on a
    # fitted[2]: -0.0931476 in [-0.3, 0.3] (linear, start 0) on a
    null_offset_V: [-0.07038107297, 0.0706455432, -0.09314762909]
    # fitted[0]: 0.034701 in [0.0103, 0.0412] (log, start 0.0206) on a
    # fitted[1]: 0.0303439 in [0.00955, 0.0382] (log, start 0.0191) on a
    # fitted[2]: 0.0234521 in [0.0101, 0.0404] (log, start 0.0202) on a
    k1_V_per_mm_s: [0.03470097551, 0.03034390265, 0.02345210111]
    # fitted[0]: 0.0283035 in [0.0235, 0.094] (log, start 0.047) on a
    # fitted[1]: 0.0313066 in [0.0157, 0.0628] (log, start 0.0314) on a
    # fitted[2]: 0.0330451 in [0.0157, 0.0628] (log, start 0.0314) on a
    k2_V_per_N: [0.02830351099, 0.03130662466, 0.0330450972]
  cylinder:
    bore_m: 0.025
    supply_pressure_Pa: 1000000.0
  # set by candidates_reduced.yaml
  actuator: !CompressibleActuator
    # fitted: 1.66382e+08 in [1e+08, 1.5e+09] (log, start 7e+08) on a
    bulk_modulus_Pa: 166382057.6
    # fitted: 0.000252373 in [2e-05, 0.0005] (log, start 0.00012) on a
    hose_volume_m3: 0.0002523727617
    leakage_share: 0.05
  friction:
    # fitted[0]: 11.4788 in [0, 40] (linear, start 0) on a
    # fitted[1]: 29.6906 in [0, 40] (linear, start 0) on a
    # fitted[2]: 12.8519 in [0, 40] (linear, start 0) on a
    coulomb_N: [11.47875018, 29.69056879, 12.85191992]
    # fitted[0]: 14.7803 in [0, 300] (linear, start 0) on a
    # fitted[1]: 47.4168 in [0, 300] (linear, start 0) on a
    # fitted[2]: 52.2168 in [0, 300] (linear, start 0) on a
    viscous_N_s_per_m: [14.78029867, 47.41681521, 52.21676662]
    stiction_speed_m_per_s: 0.002
  sensors:
    sample_period_s: 0.01
    quantization_m: 0.0
    noise_std_m: 0.0
    seed: 0
    # fitted: 228.368 in [5, 500] (log, start 500) on a
    filter_hz: 228.3676484
controller:
  sample_period_s: 0.01
  # fitted: 0.002 in [0.002, 0.009] (linear, at its start) on a
  computation_delay_s: 0.002
  kp_per_s: 20.0
  # derived: eq. 30 calibration run on this rig (32 constant-command runs of 0.5 s, slope from 0.2 s)
  k1_V_per_mm_s: [0.039812166203770274, 0.38801074906246036, 0.051003064145861296]
  # derived: eq. 30 calibration run on this rig (32 constant-command runs of 0.5 s, slope from 0.2 s)
  k2_V_per_N: [0.031341746365159635, 0.03309627329226641, 0.03468811082526498]
  # derived: Table 1's CAD masses, the rig's own
  mass_estimate_factor: 1.0
  # derived: the authors' support model, 352.5 N (about 100 N per cylinder), less this rig's 345.861 N
  counterbalance_error_N: 6.639261799999986
  ccpm:
    kv_per_s: 40.0
    kiv_per_s2: 100.0
    integral_limit_m_s: 0.005
    contour_window_s: 0.5
simulation:
  time_step_s: 0.001
  # fitted: 14.41 in [4, 22] (linear, start 10) on a
  duration_s: 14.41
  max_constraint_gap_m: 0.0001
  guard_interval_s: 0.5
  # set by candidates_reduced.yaml
  plant: !ReducedPlant
    end_stop_beta: 0.1
changes: []
