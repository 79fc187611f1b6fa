# config/missions/ellipse-csv.yaml flown on the exact-telemetry mock: a CSV trajectory (positions only,
# splined) entered with a goto lead-in, heading along the velocity; judged on the limits its reference kept
# (recorded reference, central differences), on tracking and on the heading. Tracking bands: the
# figure-eight's mock bands (10 mm RMS, 20 mm max at 1.33 m/s^2, config/scenarios/hil/figure8.yaml) scaled by
# the peak acceleration over 1.33 m/s^2 (3.35 m/s^2 in total, in the lead-in). No band off the mock: no
# real-SITL flight of this path is recorded yet.
name: trajectory-file
description: Hover 3 m up, a lead-in to the start of a 5 m x 6 m ellipse from a CSV file, the ellipse in 24 s heading along the velocity, hover, land.
mission: ellipse-csv
mock:
  vehicle: quad-x
  estimator: {model: ideal}
criteria:
  mission_complete: {equals: true, why: "the lead-in and the file are flown to their end and both hovers held"}
  segments.1.reference_max_speed_xy_m_s: {max: 1.54, why: "the file's own peak (1.537 m/s, the lead-in flies at it), far below the 5 m/s limit"}
  segments.1.reference_max_acc_xy_m_s2: {max: 3.003, why: "the horizontal acceleration limit (3 m/s^2), which the lead-in uses"}
  segments.1.reference_max_speed_z_m_s: {max: 1.5, why: "the descent limit (daemon.limits.max_speed_down_m_s), the lower of the two vertical ones"}
  max_commanded_tilt_rad: {max: 0.5237, why: "the 30 deg tilt limit is never commanded past"}
  rate_saturation_fraction: {max: 0.005, why: "as the figure-eight: a body-rate setpoint at its limit on at most 0.5 % of the ticks"}
  landed: {equals: true, why: "the flight ends on the ground"}
targets:
  mock:
    criteria:
      segments.1.rms_tracking_error_m: {max: 0.025, why: "the figure-eight's 10 mm RMS band x 3.35 / 1.33 (peak acceleration ratio): measured 5.4 mm"}
      segments.1.max_tracking_error_m: {max: 0.05, why: "the figure-eight's 20 mm max band x 3.35 / 1.33: measured 32.8 mm"}
      segments.1.rms_yaw_tracking_error_rad: {max: 0.02, why: "the heading follows the velocity at up to 0.69 rad/s with its rate and acceleration fed forward; twice the 10 mrad the hover's final yaw error may have (tests/test_daemon_flight.py): measured 2.0 mrad"}
