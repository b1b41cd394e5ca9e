# What is uncertain about the paper's rig (scenarios/paper.yaml), as a sweep
# varies it: each entry is a dotted scenario key and its distribution, with
# the reason for its range. Sweeps name this set with `uncertainty: paper`
# (sweeps/monte_carlo.yaml). `relative: true` draws a fraction x of the base
# value and sets base * (1 + x).
name: paper
description: Payload, calibration, friction, dead zone and oil stiffness of the paper's rig.
parameters:
  rig.payload.mass_kg:
    distribution: uniform
    low: -0.2
    high: 0.2
    relative: true
    reason: >-
      Section 5 gives one 38.5 kg payload; a user runs others. +-20 % keeps
      every holding command inside +-10 V with the 352.5 N counterbalance.
  # Section 5.2 calibrates k1 and k2 from a few constant-command runs per
  # cylinder; a fit of that kind on a real rig is good to a few per cent
  # (scenarios/realistic.yaml uses 3-5 %). The controller's constants are
  # varied, the rig's stay the paper's: a calibration error.
  controller.k1_V_per_mm_s[0]: &k1
    distribution: normal
    std: 0.03
    low: -0.08
    high: 0.08
    relative: true
    reason: Calibration error of k1 (Section 5.2), 3 % standard deviation, at most 8 %.
  controller.k1_V_per_mm_s[1]: *k1
  controller.k1_V_per_mm_s[2]: *k1
  controller.k2_V_per_N[0]: &k2
    distribution: normal
    std: 0.04
    low: -0.1
    high: 0.1
    relative: true
    reason: >-
      Calibration error of k2 (Section 5.2), 4 % standard deviation, at most
      10 %: the force constant comes from small speed differences, so it is
      the less certain one.
  controller.k2_V_per_N[1]: *k2
  controller.k2_V_per_N[2]: *k2
  rig.friction.coulomb_N:
    distribution: uniform
    low: 0.0
    high: 20.0
    reason: >-
      Seal friction of small industrial cylinders, 0-20 N (up to 20 % of the
      100 N each cylinder carries); the paper's model has none.
  rig.friction.viscous_N_s_per_m:
    distribution: uniform
    low: 0.0
    high: 100.0
    reason: Viscous seal friction 0-100 N s/m, against the valve's k1/k2 of 440-640 N s/m.
  rig.valve.dead_zone_V:
    distribution: uniform
    low: 0.0
    high: 0.2
    reason: >-
      Section 5.2 sees "a tiny dead zone" around zero command without a value;
      0-0.2 V is 0-2 % of the command range.
  rig.actuator.bulk_modulus_Pa:
    distribution: uniform
    low: 4.0e+8
    high: 1.2e+9
    reason: >-
      Effective bulk modulus of mineral oil with entrained air and hose
      compliance, 0.4-1.2 GPa (pure oil is about 1.5 GPa); a field of the
      compressible actuator only (rig.actuator: !CompressibleActuator).
