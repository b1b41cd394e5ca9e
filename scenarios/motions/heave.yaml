# Heave about the rig's home: z offset 0.05 sin(2 pi 0.5 t) [m], for 10 s.
# Offsets are in the coordinate's unit (m, rad); coordinates left out stay at
# home. A simulated run starts at rest at the motion's first pose.
duration_s: 10.0
motion:
  z_m:
    - {amplitude: 0.05, frequency_hz: 0.5, phase_rad: 0.0}
