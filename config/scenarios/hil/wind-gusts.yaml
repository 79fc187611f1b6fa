# Constant 5 m/s wind from the south-west plus two gusts while hovering.
name: wind-gusts
description: >
  Hover at (0, 0, 5) m ENU for 30 s in a constant wind of 5 m/s (air moving 4 m/s north, 3 m/s east;
  drag 0.35 N/(m/s) on a 2 kg airframe: ~0.9 m/s^2) with 1 - cos gusts of 2 m/s^2 east at 30 s (3 s)
  and 1.5 m/s^2 south at 35 s (2 s) — both inside the last 10 s of the hold — then land.
mission:
  name: wind-hover
  segments:
    - {kind: hover, position_enu_m: [0.0, 0.0, 5.0], yaw_enu_rad: 1.5708, acceptance_m: 0.05, hold_s: 30.0, timeout_s: 40.0}
  land_at_end: true
mock:
  vehicle: quad-x                # the paper's quadrotor as a PX4 quad-X (not the personality's default SITL airframe)
  estimator: {model: ideal}        # the law judged on exact truth (the calibrated estimate: sitl_mock/estimator.py)
  wind_ned_m_s: [4.0, 3.0, 0.0]
  disturbance:
    - {kind: gust, channels: [x], value: 2.0, t_s: 30.0, duration_s: 3.0}
    - {kind: gust, channels: [y], value: -1.5, t_s: 35.0, duration_s: 2.0}
criteria:
  mission_complete: {equals: true, why: "the point was reached and held despite the wind"}
  hover_settle_worst_s: {max: 15.0, why: "the daemon issue's settle bound"}
  hover_rms_error_worst_m: {max: 0.03, why: "the daemon issue's 3 cm hover bound, gusts included"}
  segments.0.max_position_error_last_10s_m: {max: 0.05, why: "a 2 m/s^2 gust (1 - cos, 3 s) may push the vehicle off by at most the 5 cm settle tolerance"}
  max_commanded_tilt_rad: {max: 0.5237, why: "the 30 deg tilt limit is never commanded past"}
  landed: {equals: true, why: "the flight ends on the ground"}
