# A rig with the imperfections a real one has and the paper's model lacks.
# The rig itself keeps the paper's valve constants; the controller believes
# slightly different ones, as a calibration would leave it.
name: realistic
rig:
  valve:
    # Section 5.2: "a tiny dead zone is seen around the zero point". 0.15 V of
    # spool overlap is 1.5 % of the command range.
    dead_zone_V: 0.15
  # Chamber compressibility, stroke-dependent volumes, leakage, supply limit.
  actuator: !CompressibleActuator {}
  friction:
    # Seal friction of small industrial cylinders: Coulomb 15 N (5-15 % of the
    # 100-300 N they carry) and a viscous part of 60 N s/m.
    coulomb_N: 15.0
    viscous_N_s_per_m: 60.0
  sensors:
    # A 12-bit A/D over the 400 mm stroke resolves 0.098 mm; potentiometer
    # noise of 0.05 mm (seeded, so runs repeat).
    quantization_m: 0.0001
    noise_std_m: 0.00005
    seed: 1
controller:
  # Calibration error of a few per cent in each constant (Section 5.2's
  # procedure on a real rig), opposite in sign between cylinders.
  k1_V_per_mm_s: [0.0214, 0.0185, 0.0210]   # +3.9 %, -3.1 %, +4.0 %
  k2_V_per_N: [0.0447, 0.0330, 0.0301]      # -4.9 %, +5.1 %, -4.1 %
  # CAD masses (Table 1) omit oil, hoses and fasteners: the controller's
  # model is 8 % light.
  mass_estimate_factor: 0.92
