# A 5 m step in position at constant altitude: hover at A, then at B (3 m east, 4 m north of A).
name: step-position
description: Hover at A = (0, 0, 5) m ENU for 10 s, step to B = (3, 4, 5) m and hold 15 s, land.
mission:
  name: step-position
  segments:
    - {kind: hover, position_enu_m: [0.0, 0.0, 5.0], yaw_enu_rad: 1.5708, acceptance_m: 0.05, hold_s: 10.0}
    - {kind: hover, position_enu_m: [3.0, 4.0, 5.0], yaw_enu_rad: 1.5708, acceptance_m: 0.05, hold_s: 15.0}
  land_at_end: true
mock:
  vehicle: quad-x                # the paper's quadrotor as a PX4 quad-X (not the personality's default SITL airframe)
  estimator: {model: ideal}        # the law judged on exact truth (the calibrated estimate: sitl_mock/estimator.py)
criteria:
  mission_complete: {equals: true, why: "both points reached (within 5 cm, or after the segment's timeout) and held"}
  segments.1.settle_time_s: {max: 10.0, why: "prefilter omega_n 1.5 rad/s settles a 5 m step to 1 % (5 cm) in ~4.4 s, to a wider band sooner; 10 s leaves room for the cascade (band: config/scenarios/target-kinds.yaml)"}
  max_commanded_tilt_rad: {max: 0.5237, why: "the 30 deg tilt limit is never commanded past"}
  landed: {equals: true, why: "the flight ends on the ground"}
targets:
  mock:
    criteria:
      segments.1.overshoot_pct: {max: 2.0, why: "the critically damped prefilter does not overshoot; 2 % (10 cm) allows the attitude cascade's lag"}
      segments.1.rms_position_error_m: {max: 0.01, why: "calm air: holding B is as tight as the take-off hover (measured < 0.1 mm)"}
  sitl:
    px4:
      criteria:
        segments.1.overshoot_pct: {max: 7.0, why: "overshoot is measured by PX4's estimate over the whole segment: the settle band (0.35 m, the EKF's own 1 s movement against truth) is 7 % of the 5 m step"}
        segments.1.rms_position_error_m: {max: 0.15, why: "as takeoff-hover on PX4 SIH: issue 11's 0.10 m hover target with room for the EKF's wander (pid 0.27 m in hover)"}
    ardupilot:
      criteria:
        segments.1.overshoot_pct: {max: 2.0, why: "ArduCopter's EKF is mm-level: as the mock, 2 % (10 cm) for the attitude cascade's lag"}
        segments.1.rms_position_error_m: {max: 0.01, why: "as takeoff-hover on ArduCopter: its own GUIDED hold 1.6-4.8 mm, 2x issue 11's 5 mm target"}
  vehicle:
    criteria:
      segments.1.overshoot_pct: {max: 20.0, why: "the vehicle settle band (1 m) of a real estimate, not calibrated on a real flight of this daemon"}
      segments.1.rms_position_error_m: {max: 0.5, why: "as takeoff-hover on a vehicle: a real GPS-aided EKF plus wind, uncalibrated"}
