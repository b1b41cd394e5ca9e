# What `hpm fit` may vary to match a rig's logs (targets/example_logs.yaml):
# eight of the paper rig's uncertain constants, each range as in
# targets/candidates.yaml and for its reason. No run length: a log's run is
# as long as the log. The rig computer's k1, k2 come from the eq. 30
# calibration on each candidate rig, as the authors derived theirs.
name: paper_rig_logs
description: >-
  The paper's rig as its logs see it: the support force, two valves' velocity constants,
  one's force constant and another's null offset, a cylinder's viscous seal friction, the
  spool's bandwidth and the stroke signal's filter. No Coulomb friction: with noisy
  readings in the loop its stick-slip makes a log reproducible only to about a millimetre;
  and not a valve's force constant beside its own cylinder's viscous friction, a pair the
  logs tell apart only in a narrow basin (docs/fitting.md).
scenario: paper
controller:
  calibration:
    # Runs of 0.5 s, slope and force from 0.2 s on (targets/candidates.yaml).
    duration_s: 0.5
    window_start_s: 0.2
  counterbalance_force_N: 352.5
  mass_estimate_factor: 1.0
  reason: >-
    The authors calibrated k1 and k2 on their rig (eq. 30), took the masses from CAD
    (Table 1) and report about 100 N per cylinder.
parameters:
  rig.support.counterbalance_force_N:
    low: 100.0
    high: 600.0
    scale: linear
    reason: >-
      Without support force each cylinder holds 217.5 N at the home pose; the authors
      report about 100 N. 100-600 N keeps every holding command inside +-10 V.
  rig.valve.k1_V_per_mm_s[0]:
    low: 0.0103
    high: 0.0412
    scale: log
    reason: >-
      Valve 1's true velocity constant, a factor 2 either way of the calibrated 0.0206:
      eq. 30 fits the steady law and friction makes it read high.
  rig.valve.k1_V_per_mm_s[2]:
    low: 0.0101
    high: 0.0404
    scale: log
    reason: As for valve 1, a factor 2 either way of valve 3's calibrated 0.0202.
  rig.valve.null_offset_V[1]:
    low: -0.3
    high: 0.3
    scale: linear
    reason: >-
      The command at which valve 2's spool passes no flow: its hydraulic null and the
      amplifier's zero drift apart, within +-0.3 V before a valve is re-nulled.
  rig.friction.viscous_N_s_per_m[1]:
    low: 0.0
    high: 300.0
    scale: linear
    reason: >-
      Cylinder 2's viscous seal friction, up to 300 N s/m against the valve's own damping
      k1 / k2 of 440-640 N s/m.
  rig.valve.k2_V_per_N[0]:
    low: 0.0235
    high: 0.094
    scale: log
    reason: >-
      Valve 1's true force constant, a factor 2 either way of the calibrated 0.047: the
      pressure gain is the orifice law's slope at the operating point and moves with load.
  rig.valve.bandwidth_hz:
    low: 20.0
    high: 150.0
    scale: log
    reason: >-
      The quoted 100 Hz is a small-signal figure; at large spool strokes a proportional
      valve reaches 20-50 Hz.
  rig.sensors.filter_hz:
    low: 5.0
    high: 500.0
    scale: log
    start: 500.0
    reason: >-
      The stroke signal's first-order filter before the A/D converter, at or below half
      the 100 Hz sampling rate on a careful rig; at 500 Hz as good as none.
