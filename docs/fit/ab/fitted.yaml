# The rig fitted by `hpm fit` to paper_table3.yaml ('paper_table3') on a,b:
# 12 values and 0 relations fitted, sum of squared log residuals 0.9987, 145 evaluations (seed 0).
# Candidates: candidates_reduced.yaml on the 'paper' scenario. `hpm simulate --scenario` this file runs the fitted rig;
# its simulation.duration_s is the run length the fit used.
# Held out, against the 90 % interval of an ensemble of 100 rigs (effective size 2.6, error 0.305 in log: measurement 0.1, misfit 0.288):
#   k1.1: measured 0.0206 outside 0.02415 .. 0.1032 (4.27x wide)
#   k1.2: measured 0.0191 inside 0.01536 .. 0.04803 (3.13x wide)
#   k1.3: measured 0.0202 inside 0.01397 .. 0.061 (4.37x wide)
#   k2.1: measured 0.047 inside 0.02966 .. 0.08255 (2.78x wide)
#   k2.2: measured 0.0314 inside 0.01445 .. 0.03954 (2.74x wide)
#   k2.3: measured 0.0314 inside 0.01799 .. 0.05351 (2.97x wide)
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
    # fitted: 416.411 in [100, 600] (linear, start 352.5) on a,b
    counterbalance_force_N: 416.4108304
  valve:
    command_limit_V: 10.0
    # fitted: 40.7141 in [20, 150] (log, start 100) on a,b
    bandwidth_hz: 40.71414947
    # fitted[0]: 0.0514414 in [0, 0.5] (linear, start 0) on a,b
    # fitted[1]: 0.331224 in [0, 0.5] (linear, start 0) on a,b
    # fitted[2]: 0.00952934 in [0, 0.5] (linear, start 0) on a,b
    dead_zone_V: [0.05144137554, 0.3312241993, 0.009529338176]
    # fitted[0]: -0.057171 in [-0.3, 0.3] (linear, start 0) on a,b
    # fitted[1]: 0.291008 in [-0.3, 0.3] (linear, start 0) on a,b
    # fitted[2]: -0.0258541 in [-0.3, 0.3] (linear, start 0) on a,b
    null_offset_V: [-0.05717102123, 0.2910075416, -0.02585408273]
    # fitted[0]: 0.0170843 in [0.0103, 0.0412] (log, start 0.0206) on a,b
    # fitted[1]: 0.0230886 in [0.00955, 0.0382] (log, start 0.0191) on a,b
    # fitted[2]: 0.0162597 in [0.0101, 0.0404] (log, start 0.0202) on a,b
    k1_V_per_mm_s: [0.01708432079, 0.02308863849, 0.0162596804]
    # fitted[0]: 0.0443231 in [0.0235, 0.094] (log, start 0.047) on a,b
    # fitted[1]: 0.0159143 in [0.0157, 0.0628] (log, start 0.0314) on a,b
    # fitted[2]: 0.0230138 in [0.0157, 0.0628] (log, start 0.0314) on a,b
    k2_V_per_N: [0.04432309434, 0.01591431348, 0.02301383391]
  cylinder:
    bore_m: 0.025
    supply_pressure_Pa: 1000000.0
  # set by candidates_reduced.yaml
  actuator: !CompressibleActuator
    # fitted: 1.03858e+09 in [1e+08, 1.5e+09] (log, start 7e+08) on a,b
    bulk_modulus_Pa: 1038584778.0
    # fitted: 0.000137939 in [2e-05, 0.0005] (log, start 0.00012) on a,b
    hose_volume_m3: 0.0001379387555
    leakage_share: 0.05
  friction:
    # fitted[0]: 13.4273 in [0, 40] (linear, start 0) on a,b
    # fitted[1]: 0.743629 in [0, 40] (linear, start 0) on a,b
    # fitted[2]: 29.3145 in [0, 40] (linear, start 0) on a,b
    coulomb_N: [13.42730766, 0.7436287282, 29.31451764]
    # fitted[0]: 58.8924 in [0, 300] (linear, start 0) on a,b
    # fitted[1]: 100.392 in [0, 300] (linear, start 0) on a,b
    # fitted[2]: 90.6054 in [0, 300] (linear, start 0) on a,b
    viscous_N_s_per_m: [58.8923534, 100.3915517, 90.60542456]
    stiction_speed_m_per_s: 0.002
  sensors:
    sample_period_s: 0.01
    quantization_m: 0.0
    noise_std_m: 0.0
    seed: 0
    # fitted: 27.4207 in [5, 500] (log, start 500) on a,b
    filter_hz: 27.42071193
controller:
  sample_period_s: 0.01
  # fitted: 0.002 in [0.002, 0.009] (linear, at its start) on a,b
  computation_delay_s: 0.002
  kp_per_s: 20.0
  # derived: eq. 30 calibration run on this rig (32 constant-command runs of 0.5 s, slope from 0.2 s)
  k1_V_per_mm_s: [0.0679000095788596, 0.01597673016976434, 0.03662718291485907]
  # derived: eq. 30 calibration run on this rig (32 constant-command runs of 0.5 s, slope from 0.2 s)
  k2_V_per_N: [0.0451389605658977, 0.024079725067205345, 0.026276759182003784]
  # derived: Table 1's CAD masses, the rig's own
  mass_estimate_factor: 1.0
  # derived: the authors' support model, 352.5 N (about 100 N per cylinder), less this rig's 416.411 N
  counterbalance_error_N: -63.91083040000001
  ccpm:
    kv_per_s: 40.0
    kiv_per_s2: 100.0
    integral_limit_m_s: 0.005
    contour_window_s: 0.5
simulation:
  time_step_s: 0.001
  # fitted: 19.82 in [4, 22] (linear, start 10) on a,b
  duration_s: 19.82
  max_constraint_gap_m: 0.0001
  guard_interval_s: 0.5
  # set by candidates_reduced.yaml
  plant: !ReducedPlant
    end_stop_beta: 0.1
changes: []
