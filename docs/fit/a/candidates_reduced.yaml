# What `hpm fit` may vary to make the model's rig match measured targets, and
# why each range is plausible for the paper's rig. Each parameter is a dotted
# scenario key (as --set and sweep files address them); a new one is a new
# entry here. Bounds are checked against the scenario's own ranges.
#   scale: log  - fitted in log(x) (constants known to a factor);
#   step        - values on the grid low + k * step (the delay in whole plant
#                 steps; the run length in whole 10 ms samples, as IAE sums them).
name: paper_rig
description: >-
  The paper's rig with compressible oil: support force, each valve's true constants, dead
  zone and null offset, each cylinder's seal friction, spool bandwidth, the computer's
  delay, the stroke signal's filter, oil stiffness, hose volume and the unreported run
  length.
scenario: paper
set:
  # The compiled reduced plant (plant/reduced.py): the MultibodyPlant's IAE within 6e-5
  # relative on the stored runs, about 9x faster.
  simulation.plant: !ReducedPlant {}
  # Chamber and hose compressibility, so that the bulk modulus and hose volume act.
  rig.actuator: !CompressibleActuator {}
controller:
  # What the rig computer had: derived for each candidate rig, never fitted.
  # controller.k1_V_per_mm_s and k2_V_per_N come from the eq. 30 calibration
  # run on the candidate rig (analysis/calibration.py: 32 constant-command runs).
  calibration:
    # Runs of 0.5 s, slope and force from 0.2 s on, instead of 1 s from 0.3 s:
    # half the cost; benchmarks/README.md gives the agreement with the full runs.
    duration_s: 0.5
    window_start_s: 0.2
  # The authors' support model: about 100 N per cylinder at the home pose
  # (Section 5.2), i.e. 3 * (217.5 - 100) N. The controller's inverse dynamics
  # uses it whatever the candidate rig's support carries.
  counterbalance_force_N: 352.5
  # Table 1's CAD masses, which are the rig's own here (no mass is fitted).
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
      Without support force each cylinder holds (8.5 + 38.5) g / 3 + 6.5 g = 217.5 N at
      the home pose; the authors report about 100 N (352.5 N on the support). 100-600 N
      leaves 184-17 N per cylinder, every holding command inside +-10 V with k2 = 0.047 V/N.
  rig.valve.k1_V_per_mm_s[0]:
    low: 0.0103
    high: 0.0412
    scale: log
    reason: >-
      The valve's true velocity constant A_p / (k_iv K_v) (eq. 23), a factor 2 either way
      of the calibrated 0.0206: eq. 30 fits the steady law, and a dead zone or seal
      friction makes it read high (the realistic rig calibrates to 3x its own), so the
      flow gain behind the calibrated value is known only to a factor.
  rig.valve.k1_V_per_mm_s[1]:
    scale: log
    low: 0.00955
    high: 0.0382
    reason: >-
      As for cylinder 1, a factor 2 either way of the calibrated 0.0191 V/(mm/s).
  rig.valve.k1_V_per_mm_s[2]:
    scale: log
    low: 0.0101
    high: 0.0404
    reason: >-
      As for cylinder 1, a factor 2 either way of the calibrated 0.0202 V/(mm/s).
  rig.valve.k2_V_per_N[0]:
    low: 0.0235
    high: 0.094
    scale: log
    reason: >-
      The valve's true force constant (C_l + K_p) / (k_iv K_v A_p) (eq. 23), a factor 2
      either way of the calibrated 0.047 V/N: K_p is the slope of the orifice law at
      the operating point (Merritt) and grows with flow, and loads of 20-45 % of stall
      move it by that much.
  rig.valve.k2_V_per_N[1]:
    scale: log
    low: 0.0157
    high: 0.0628
    reason: As for cylinder 1, a factor 2 either way of the calibrated 0.0314 V/N.
  rig.valve.k2_V_per_N[2]:
    scale: log
    low: 0.0157
    high: 0.0628
    reason: As for cylinder 1, a factor 2 either way of the calibrated 0.0314 V/N.
  rig.valve.dead_zone_V[0]:
    low: 0.0
    high: 0.5
    scale: linear
    reason: >-
      Section 5.2 sees "a tiny dead zone" around zero command; a servo-capable
      proportional valve has a few per cent of spool overlap, 0-5 % of the +-10 V range,
      each spool lapped to its own tolerance.
  rig.valve.dead_zone_V[1]:
    low: 0.0
    high: 0.5
    scale: linear
    reason: >-
      As for valve 1: the spool overlap of valve 2, 0-5 % of the +-10 V range.
  rig.valve.dead_zone_V[2]:
    low: 0.0
    high: 0.5
    scale: linear
    reason: >-
      As for valve 1: the spool overlap of valve 3, 0-5 % of the +-10 V range.
  rig.valve.null_offset_V[0]:
    low: -0.3
    high: 0.3
    scale: linear
    reason: >-
      The command at which the spool passes no flow: its hydraulic null and the
      amplifier's zero drift apart, and an unloaded cylinder creeps at offset / k1 (15
      mm/s at 0.3 V); beyond a few tenths of a volt a valve is re-nulled. Under velocity
      control it acts as a constant load.
  rig.valve.null_offset_V[1]:
    low: -0.3
    high: 0.3
    scale: linear
    reason: >-
      As for valve 1: the null offset of valve 2, within +-0.3 V.
  rig.valve.null_offset_V[2]:
    low: -0.3
    high: 0.3
    scale: linear
    reason: >-
      As for valve 1: the null offset of valve 3, within +-0.3 V.
  rig.friction.coulomb_N[0]:
    low: 0.0
    high: 40.0
    scale: linear
    reason: >-
      Seal friction of a 25 mm bore cylinder at 10 bar: standard seals 10-40 N, low-
      friction seals a few newtons; up to 40 % of the 100 N each cylinder carries. Per
      cylinder: seals and rods wear and are fitted differently.
  rig.friction.coulomb_N[1]:
    low: 0.0
    high: 40.0
    scale: linear
    reason: >-
      As for cylinder 1: the Coulomb seal friction of cylinder 2, 0-40 N.
  rig.friction.coulomb_N[2]:
    low: 0.0
    high: 40.0
    scale: linear
    reason: >-
      As for cylinder 1: the Coulomb seal friction of cylinder 3, 0-40 N.
  rig.friction.viscous_N_s_per_m[0]:
    low: 0.0
    high: 300.0
    scale: linear
    reason: >-
      Viscous seal friction up to 300 N s/m, against the valve's own damping k1 / k2 of
      440-640 N s/m; per cylinder, as their seals differ.
  rig.friction.viscous_N_s_per_m[1]:
    low: 0.0
    high: 300.0
    scale: linear
    reason: >-
      As for cylinder 1: the viscous seal friction of cylinder 2, 0-300 N s/m.
  rig.friction.viscous_N_s_per_m[2]:
    low: 0.0
    high: 300.0
    scale: linear
    reason: >-
      As for cylinder 1: the viscous seal friction of cylinder 3, 0-300 N s/m.
  rig.valve.bandwidth_hz:
    low: 20.0
    high: 150.0
    scale: log
    reason: >-
      The quoted 100 Hz (Section 5) is a small-signal figure; at large spool strokes a
      proportional valve reaches 20-50 Hz.
  controller.computation_delay_s:
    low: 0.002
    high: 0.009
    scale: linear
    step: 0.001
    reason: >-
      A/D conversion (PCI-9111), computation and D/A output (ACL-6128) of a PC sampling at
      10 ms: 2-9 ms, on the 1 ms plant step and inside the sample period.
  rig.actuator.bulk_modulus_Pa:
    low: 1.0e+8
    high: 1.5e+9
    scale: log
    reason: >-
      Mineral oil is 1.5 GPa; at a 10 bar supply a per cent of entrained air and the
      hoses' compliance bring the effective modulus down to 0.1-0.5 GPa.
  rig.actuator.hose_volume_m3:
    low: 2.0e-5
    high: 5.0e-4
    scale: log
    reason: >-
      Oil between valve and piston per chamber: 0.5-4 m of 6-12 mm hose (14-450 cm3) and
      the valve's ports.
  rig.sensors.filter_hz:
    low: 5.0
    high: 500.0
    scale: log
    start: 500.0
    reason: >-
      The stroke signal's first-order filter before the A/D converter (an RC stage against
      noise and aliasing, at or below half the 100 Hz sampling rate on a careful rig); at
      500 Hz the lag at 300 mm/s is 0.1 mm, as good as none, at 5 Hz 10 mm.
  simulation.duration_s:
    low: 4.0
    high: 22.0
    scale: linear
    step: 0.01
    reason: >-
      The paper gives no run length and IAE grows about in proportion to it, so it acts as
      an overall gain: one run length shared by every target run, a nuisance parameter
      whose spread the ensemble carries into every interval; the duration-free ratios
      (b/a, trajectory 2 over 1) do not depend on it. Trajectory 1's tilt has a 5 s
      period; its rising height takes a cylinder past the 900 mm end stop at 25.6 s, and
      at 22 s it stays 18 mm short of it.
# The square-root orifice law instead of the linearised valve is another
# actuator: targets/candidates_orifice.yaml (the compressible actuator's bulk
# modulus and hose volume do not apply to it).
