# Monte Carlo over the reference hexapod's uncertainty set
# (scenarios/uncertainty/hexapod.yaml): every controller on the three
# reference motions (scenarios/motions), 6 samples: 72 runs of 10 s, 4 min 21 s
# with --jobs 2 on a machine of 2 cores shared with other work (222 s of CPU
# in all, 3-13 s a run).
# Raise the number with `hpm sweep hexapod_monte_carlo --samples N`.
name: hexapod_monte_carlo
description: >-
  The reference hexapod with its payload mass and centre of mass, each leg's
  viscous friction and each leg's valve constants drawn from their
  uncertainty ranges, on the heave, roll and yaw, and sway motions.
scenario: hexapod
uncertainty: hexapod
controllers: [velocity, velocity_force, ccpm, ccpm_force]
trajectories: [heave, roll_yaw, sway]
duration_s: 10.0
samples: 6
seed: 2008
