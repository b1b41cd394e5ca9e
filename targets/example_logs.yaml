name: example_logs
description: 'Logs of a synthetic rig (targets/logs/synthetic_rig.yaml): the paper''s with
  eight constants moved, velocity control (a) and computed force (b) on trajectories 1 and
  2 for 10 s, stroke noise 0.05 mm in the loop.'
measurement_error:
  ensemble: 300
logs:
  noise:
    stroke_mm: 0.05
    source: the synthetic rig's sensor noise
  runs:
  - file: logs/a_1.csv
  - file: logs/a_2.csv
  - file: logs/b_1.csv
  - file: logs/b_2.csv
