# A 10 m straight leg north at 3 m/s, 3 m above the start (PX4 local NED): hover, goto, hover, land.
# The leg is an S-curve: it ramps up to 3 m/s at most 2 m/s^2 (a minimum-jerk speed ramp: 2.8 s, 4.2 m),
# cruises 1.6 m and ramps down to rest at the target (docs/trajectories.md). Facing north, the direction of
# travel, so yaw: velocity needs no turn first.
name: goto-10m
segments:
  - kind: hover
    position_ned_m: [0.0, 0.0, -3.0]
    yaw_ned_rad: 0.0
    acceptance_m: 0.1
    hold_s: 2.0
  - kind: goto
    position_ned_m: [10.0, 0.0, -3.0]
    speed_m_s: 3.0
    acc_m_s2: 2.0
    yaw: velocity
  - kind: hover
    position_ned_m: [10.0, 0.0, -3.0]
    yaw_ned_rad: 0.0
    acceptance_m: 0.1
    hold_s: 2.0
land_at_end: true
