# The paper's hover point (Section 4) flown on a vehicle: climb to 10 m, hover at (5, 5) m (ENU:
# 5 m east, 5 m north) with yaw 0.1 rad (ENU, from east), then land.
name: paper-hover
segments:
  - kind: hover
    position_enu_m: [5.0, 5.0, 10.0]
    yaw_enu_rad: 0.1
    acceptance_m: 0.05
    hold_s: 25.0
    timeout_s: 40.0
land_at_end: true
