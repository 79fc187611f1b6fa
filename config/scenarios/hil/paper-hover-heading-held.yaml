# The paper's hover point and disturbance with the heading held at the take-off heading (yaw 0 NED =
# pi/2 ENU) instead of turning to the paper's 0.1 rad ENU. This isolates disturbance rejection from the
# 1.47 rad heading change, which the PX4-style `pid` baseline cannot fly through the daemon: its body-rate
# command passes the 3.49 rad/s yaw-rate limit and the daemon's last line of defence stops the law.
name: paper-hover-heading-held
description: (5, 5, 10) m ENU, heading held, d = cos(0.5 t) m/s^2 on x, y, z; hold 25 s, land.
mission:
  name: paper-hover-heading-held
  segments:
    - {kind: hover, position_enu_m: [5.0, 5.0, 10.0], yaw_ned_rad: 0.0, acceptance_m: 0.05, hold_s: 25.0, timeout_s: 40.0}
  land_at_end: true
mock:
  vehicle: quad-x                # the paper's quadrotor as a PX4 quad-X (not the personality's default SITL airframe)
  estimator: {model: ideal}        # the law judged on exact truth (the calibrated estimate: sitl_mock/estimator.py)
  disturbance:
    - {kind: cosine, channels: [x, y, z], amplitude: 1.0, omega_rad_s: 0.5}
criteria:
  mission_complete: {equals: true, why: "the point was reached within 5 cm and held for 25 s"}
  settle_time_s: {max: 15.0, why: "the daemon issue's bound: settled to 5 cm within 15 s of offboard"}
  rms_position_error_m: {max: 0.03, why: "the daemon issue's bound: RMS hover error over the last 10 s <= 3 cm"}
  max_commanded_tilt_rad: {max: 0.5237, why: "the law's tilt limit (30 deg) is never commanded past"}
  landed: {equals: true, why: "the flight ends on the ground"}
