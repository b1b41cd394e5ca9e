# Monte Carlo over the paper rig's uncertainty set (scenarios/uncertainty/paper.yaml):
# every controller on both trajectories, 20 samples (160 runs of 10 s, about
# 3 minutes on 2 cores). Raise the number with `hpm sweep monte_carlo --samples N`.
name: monte_carlo
description: >-
  The paper's rig with compressible oil, its payload, calibration constants,
  friction, dead zone and bulk modulus drawn from their uncertainty ranges.
scenario: paper
set:
  # so that the bulk modulus acts
  rig.actuator: !CompressibleActuator {}
uncertainty: paper
controllers: [velocity, velocity_force, ccpm, ccpm_force]
trajectories: [1, 2]
duration_s: 10.0
samples: 20
seed: 2008
