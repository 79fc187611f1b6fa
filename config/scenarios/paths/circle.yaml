# config/missions/circle-r3.yaml flown on the exact-telemetry mock, heading along the tangent: judged on the
# limits its reference kept (recorded reference, central differences), on tracking and on the heading.
# Tracking bands: the figure-eight's mock bands (10 mm RMS, 20 mm max at 1.33 m/s^2 peak acceleration,
# config/scenarios/hil/figure8.yaml) scaled by this path's peak acceleration over 1.33 m/s^2. No band off
# the mock: no real-SITL flight of this path is recorded yet.
name: circle
description: Hover 3 m up, one turn of a 3 m circle at 2 m/s counter-clockwise, heading along the tangent, hover, land.
mission: circle-r3
mock:
  vehicle: quad-x
  estimator: {model: ideal}
criteria:
  mission_complete: {equals: true, why: "the turn is flown to its end and both hovers held"}
  segments.1.reference_max_speed_xy_m_s: {min: 1.98, max: 2.002, why: "it cruises at the 2 m/s asked for and never faster (1 % / 0.1 % for the differences of the recorded reference)"}
  segments.1.reference_max_acc_xy_m_s2: {max: 3.003, why: "the horizontal acceleration limit (daemon.limits.max_acc_xy_m_s2 3 m/s^2), the centripetal v^2/r = 1.33 m/s^2 and the spin-up together: planned 2.71"}
  max_commanded_tilt_rad: {max: 0.5237, why: "the 30 deg tilt limit is never commanded past"}
  rate_saturation_fraction: {max: 0.005, why: "as the figure-eight: a body-rate setpoint at its limit on at most 0.5 % of the ticks"}
  landed: {equals: true, why: "the flight ends on the ground"}
targets:
  mock:
    criteria:
      segments.1.rms_tracking_error_m: {max: 0.02, why: "the figure-eight's 10 mm RMS band x 2.71 / 1.33 (peak acceleration ratio): measured 7.7 mm"}
      segments.1.max_tracking_error_m: {max: 0.041, why: "the figure-eight's 20 mm max band x 2.71 / 1.33: measured 26.0 mm"}
      segments.1.rms_yaw_tracking_error_rad: {max: 0.02, why: "the heading turns at v/r = 0.67 rad/s with its rate and acceleration fed forward; twice the 10 mrad the hover's final yaw error may have (tests/test_daemon_flight.py): measured 6.1 mrad"}
