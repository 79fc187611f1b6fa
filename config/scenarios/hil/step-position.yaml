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
  mission_complete: {equals: true, why: "both points reached within 5 cm and held"}
  segments.1.settle_time_s: {max: 10.0, why: "prefilter omega_n 1.5 rad/s settles a 5 m step to 1 % (5 cm) in ~4.4 s; 10 s leaves room for the cascade"}
  segments.1.overshoot_pct: {max: 2.0, why: "the critically damped prefilter does not overshoot; 2 % (10 cm) allows the attitude cascade's lag"}
  segments.1.rms_position_error_m: {max: 0.01, why: "calm air: holding B is as tight as the take-off hover (measured < 0.1 mm)"}
  max_commanded_tilt_rad: {max: 0.5237, why: "the 30 deg tilt limit is never commanded past"}
  landed: {equals: true, why: "the flight ends on the ground"}
