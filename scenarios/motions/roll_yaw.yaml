# Roll and yaw about the rig's home: roll offset 0.05 sin(2 pi 0.7 t), yaw
# offset 0.08 sin(2 pi 0.3 t) [rad], for 10 s (a free platform's coordinates).
duration_s: 10.0
motion:
  roll_rad:
    - {amplitude: 0.05, frequency_hz: 0.7, phase_rad: 0.0}
  yaw_rad:
    - {amplitude: 0.08, frequency_hz: 0.3, phase_rad: 0.0}
