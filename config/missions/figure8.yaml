# Figure-eight at 5 m altitude, peak speed 2 m/s (A ω √2 with A = 3 m, period 13.33 s), two laps.
name: figure8
segments:
  - kind: hover
    position_ned_m: [0.0, 0.0, -5.0]
    yaw_ned_rad: 0.0
    hold_s: 3.0
  - kind: figure8
    center_ned_m: [0.0, 0.0, -5.0]
    yaw_ned_rad: 0.0
    amplitude_m: 3.0
    period_s: 13.3286
    cycles: 2
  - kind: hover
    position_ned_m: [0.0, 0.0, -5.0]
    yaw_ned_rad: 0.0
    hold_s: 3.0
land_at_end: true
