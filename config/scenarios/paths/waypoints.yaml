# config/missions/waypoints-6.yaml flown on the exact-telemetry mock: a minimum-snap path through six points
# judged on the limits its reference kept (recorded reference, central differences: the time allocation makes
# it touch them) and on tracking. Tracking bands: the figure-eight's mock bands (10 mm RMS, 20 mm max at
# 1.33 m/s^2, config/scenarios/hil/figure8.yaml) scaled by this path's peak acceleration over 1.33 m/s^2.
# No band off the mock: no real-SITL flight of this path is recorded yet.
name: waypoints
description: Hover 3 m up, a minimum-snap loop through six points at up to 2.5 m/s and 2 m/s^2, hover, land.
mission: waypoints-6
mock:
  vehicle: quad-x
  estimator: {model: ideal}
criteria:
  mission_complete: {equals: true, why: "the path is flown to its end and both hovers held"}
  segments.1.reference_max_speed_xy_m_s: {min: 2.45, max: 2.503, why: "the time allocation scales the path until it touches the 2.5 m/s asked for (planned 2.4997) and never more"}
  segments.1.reference_max_acc_xy_m_s2: {max: 2.002, why: "the 2 m/s^2 asked for (acc_m_s2), never more"}
  segments.1.reference_max_speed_z_m_s: {max: 1.5, why: "the descent limit (daemon.limits.max_speed_down_m_s), the lower of the two vertical ones"}
  max_commanded_tilt_rad: {max: 0.5237, why: "the 30 deg tilt limit is never commanded past"}
  rate_saturation_fraction: {max: 0.005, why: "as the figure-eight: a body-rate setpoint at its limit on at most 0.5 % of the ticks"}
  landed: {equals: true, why: "the flight ends on the ground"}
targets:
  mock:
    criteria:
      segments.1.rms_tracking_error_m: {max: 0.015, why: "the figure-eight's 10 mm RMS band x 2.0 / 1.33 (peak acceleration ratio): measured 8.0 mm"}
      segments.1.max_tracking_error_m: {max: 0.03, why: "the figure-eight's 20 mm max band x 2.0 / 1.33: measured 12.3 mm"}
