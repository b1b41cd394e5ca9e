# Sway about the rig's home: x offset 0.08 sin(2 pi 0.4 t) [m] with pitch
# offset 0.04 sin(2 pi 0.4 t) [rad], for 10 s (a free platform's coordinates).
duration_s: 10.0
motion:
  x_m:
    - {amplitude: 0.08, frequency_hz: 0.4, phase_rad: 0.0}
  pitch_rad:
    - {amplitude: 0.04, frequency_hz: 0.4, phase_rad: 0.0}
