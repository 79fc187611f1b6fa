# One turn of a 3 m circle at 2 m/s, 3 m up, counter-clockwise seen from above, heading along the tangent.
# The centre is 3 m east of the hover point, so the circle starts right there (no lead-in) heading south,
# the way the hover faces. Spin-up and spin-down keep the total horizontal acceleration
# sqrt(s_ddot^2 + (v^2/r)^2) within 3 m/s^2 (v^2/r = 1.33 m/s^2 at cruise); the tangent turns at
# v/r = 0.67 rad/s, within the 0.785 rad/s yaw-rate limit.
name: circle-r3
segments:
  - kind: hover
    position_ned_m: [0.0, 0.0, -3.0]
    yaw_ned_rad: 3.14159265
    acceptance_m: 0.1
    hold_s: 2.0
  - kind: circle
    center_ned_m: [0.0, 3.0, -3.0]
    radius_m: 3.0
    speed_m_s: 2.0
    direction: counter-clockwise
    turns: 1.0
    yaw: velocity
  - kind: hover
    position_ned_m: [0.0, 0.0, -3.0]
    yaw_ned_rad: 3.14159265
    acceptance_m: 0.1
    hold_s: 2.0
land_at_end: true
