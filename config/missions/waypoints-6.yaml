# A minimum-snap path through six points (a loop of about 22 m, 3 to 4 m up, back over the start), rest to
# rest, at up to 2.5 m/s and 2 m/s^2 (PX4 local NED): the segment times are allocated so that the path
# reaches these limits and exceeds none (docs/trajectories.md). Yaw held.
name: waypoints-6
segments:
  - kind: hover
    position_ned_m: [0.0, 0.0, -3.0]
    yaw_ned_rad: 0.0
    acceptance_m: 0.1
    hold_s: 2.0
  - kind: waypoints
    points_ned_m:
      - [3.0, 1.0, -3.0]
      - [5.0, 4.0, -3.5]
      - [3.0, 7.0, -4.0]
      - [-1.0, 6.0, -3.5]
      - [-2.0, 2.0, -3.0]
      - [0.0, 0.0, -3.0]
    speed_m_s: 2.5
    acc_m_s2: 2.0
  - kind: hover
    position_ned_m: [0.0, 0.0, -3.0]
    yaw_ned_rad: 0.0
    acceptance_m: 0.1
    hold_s: 2.0
land_at_end: true
