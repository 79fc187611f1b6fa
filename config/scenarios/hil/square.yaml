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
  mission_complete: {equals: true, why: "every corner reached (within its 10 cm acceptance, or after the segment's timeout) and held"}
  segments_completed: {min: 5, why: "all five waypoints"}
  hover_settle_worst_s: {max: 8.0, why: "prefilter omega_n 1.5 rad/s settles a 4 m leg to 5 cm in ~4.2 s (mock: 4.26), to a wider band sooner; 8 s leaves room (band: config/scenarios/target-kinds.yaml)"}
  max_commanded_tilt_rad: {max: 0.5237, why: "the 30 deg tilt limit is never commanded past"}
  landed: {equals: true, why: "the flight ends on the ground"}
targets:
  mock:
    criteria:
      overshoot_worst_pct: {max: 2.5, why: "critically damped prefilter: no overshoot by design; 2.5 % = 10 cm of a 4 m leg (the acceptance radius)"}
      hover_rms_error_worst_m: {max: 0.05, why: "each 3 s hold starts at the 10 cm acceptance while still converging: measured 36 mm"}
  sitl:
    px4:
      criteria:
        overshoot_worst_pct: {max: 9.0, why: "overshoot by PX4's estimate: the settle band (0.35 m, the EKF's own 1 s movement against truth) is 9 % of a 4 m leg"}
        hover_rms_error_worst_m: {max: 0.2, why: "the 3 s holds still converge (mock 36 mm) on top of the PX4 SIH hover band (0.15 m, takeoff-hover)"}
    ardupilot:
      criteria:
        overshoot_worst_pct: {max: 2.5, why: "ArduCopter's EKF is mm-level: as the mock, 10 cm of a 4 m leg"}
        hover_rms_error_worst_m: {max: 0.05, why: "ArduCopter's EKF is mm-level: as the mock, the 3 s holds' converging tail (36 mm)"}
  vehicle:
    criteria:
      overshoot_worst_pct: {max: 25.0, why: "the vehicle settle band (1 m) of a real estimate is 25 % of a 4 m leg; uncalibrated"}
      hover_rms_error_worst_m: {max: 0.6, why: "the vehicle hover band (0.5 m, takeoff-hover) plus the holds' converging tail; uncalibrated"}
