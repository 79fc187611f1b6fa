# A 4 m square of waypoints at 5 m altitude, 3 s at each corner (PX4 local NED frame).
name: square
description: Hover at the start, then the corners (4, 0), (4, 4), (0, 4), (0, 0) m NED at 5 m up, 3 s each, land.
mission:
  name: square
  segments:
    - {kind: hover, position_ned_m: [0.0, 0.0, -5.0], yaw_ned_rad: 0.0, acceptance_m: 0.1, hold_s: 3.0}
    - {kind: hover, position_ned_m: [4.0, 0.0, -5.0], yaw_ned_rad: 0.0, acceptance_m: 0.1, hold_s: 3.0}
    - {kind: hover, position_ned_m: [4.0, 4.0, -5.0], yaw_ned_rad: 0.0, acceptance_m: 0.1, hold_s: 3.0}
    - {kind: hover, position_ned_m: [0.0, 4.0, -5.0], yaw_ned_rad: 0.0, acceptance_m: 0.1, hold_s: 3.0}
    - {kind: hover, position_ned_m: [0.0, 0.0, -5.0], yaw_ned_rad: 0.0, acceptance_m: 0.1, hold_s: 3.0}
  land_at_end: true
mock:
  vehicle: quad-x                # the paper's quadrotor as a PX4 quad-X (not the personality's default SITL airframe)
  estimator: {model: ideal}        # the law judged on exact truth (the calibrated estimate: sitl_mock/estimator.py)
criteria:
  mission_complete: {equals: true, why: "every corner reached within its 10 cm acceptance and held"}
  segments_completed: {min: 5, why: "all five waypoints"}
  overshoot_worst_pct: {max: 2.5, why: "critically damped prefilter: no overshoot by design; 2.5 % = 10 cm of a 4 m leg (the acceptance radius)"}
  hover_settle_worst_s: {max: 8.0, why: "prefilter omega_n 1.5 rad/s settles a 4 m leg to 5 cm in ~4.2 s (measured 4.26); 8 s leaves room"}
  hover_rms_error_worst_m: {max: 0.05, why: "each 3 s hold starts at the 10 cm acceptance while still converging: measured 36 mm"}
  max_commanded_tilt_rad: {max: 0.5237, why: "the 30 deg tilt limit is never commanded past"}
  landed: {equals: true, why: "the flight ends on the ground"}
