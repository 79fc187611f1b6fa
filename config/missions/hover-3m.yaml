# Take off and hover 3 m above the start for 15 s, then land (benchmarks, quick checks).
name: hover-3m
segments:
  - kind: hover
    position_ned_m: [0.0, 0.0, -3.0]
    yaw_ned_rad: 0.0
    acceptance_m: 0.2
    hold_s: 15.0
land_at_end: true
