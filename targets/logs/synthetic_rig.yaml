# The rig that made the example logs (targets/example_logs.yaml): the paper's
# rig with the eight parameters of targets/candidates_logs.yaml at these
# values, its rig computer calibrated on it (eq. 30), run on the
# MultibodyPlant with stroke noise in the loop. Written by
# `python -m hpm.analysis.cli.launch examples/example_logs.py`; the answer
# a fit on the logs is checked against (benchmarks/fit_logs.py).
candidates: candidates_logs.yaml
truth:
  rig.support.counterbalance_force_N: 430.0
  rig.valve.k1_V_per_mm_s[0]: 0.025
  rig.valve.k1_V_per_mm_s[2]: 0.017
  rig.valve.k2_V_per_N[0]: 0.060
  rig.valve.null_offset_V[1]: 0.12
  rig.friction.viscous_N_s_per_m[1]: 120.0
  rig.valve.bandwidth_hz: 60.0
  rig.sensors.filter_hz: 30.0
runs: [[a, 1], [a, 2], [b, 1], [b, 2]]
duration_s: 10.0
noise_mm: 0.05
# each run's noise its own seed: seed, seed + 1, ...
seed: 101
plant: MultibodyPlant
