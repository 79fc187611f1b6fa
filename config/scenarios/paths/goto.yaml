# config/missions/goto-10m.yaml flown on the exact-telemetry mock: a planned straight leg judged on the limits
# its reference kept (from the recorded reference by central differences, independent of the planner) and on
# tracking. Tracking bands: the figure-eight's mock bands (config/scenarios/hil/figure8.yaml: 10 mm RMS, 20 mm
# max, at a peak reference acceleration of 1.33 m/s^2) scaled by this path's peak acceleration over 1.33 m/s^2
# (the feed-forward leaves a residual that grows with the acceleration and jerk demanded). No band off the
# mock: no real-SITL flight of this path is recorded yet to set one by.
name: goto
description: Hover 3 m up, a 10 m goto north at 3 m/s (2 m/s^2), hover at the target, land.
mission: goto-10m
mock:
  vehicle: quad-x                  # the paper's quadrotor as a PX4 quad-X
  estimator: {model: ideal}        # the law judged on exact truth
criteria:
  mission_complete: {equals: true, why: "the leg is flown to its end and both hovers held"}
  segments.1.reference_max_speed_xy_m_s: {min: 2.97, max: 3.003, why: "it cruises at the 3 m/s asked for (the ramps take 4.2 m of the 10 m) and never faster (0.1 % for the differences of the recorded reference)"}
  segments.1.reference_max_acc_xy_m_s2: {max: 2.002, why: "the 2 m/s^2 asked for (acc_m_s2), never more"}
  max_commanded_tilt_rad: {max: 0.5237, why: "the 30 deg tilt limit is never commanded past"}
  rate_saturation_fraction: {max: 0.005, why: "as the figure-eight: a body-rate setpoint at its limit on at most 0.5 % of the ticks"}
  landed: {equals: true, why: "the flight ends on the ground"}
targets:
  mock:
    criteria:
      segments.1.rms_tracking_error_m: {max: 0.015, why: "the figure-eight's 10 mm RMS band x 2.0 / 1.33 (peak acceleration ratio): measured 8.2 mm"}
      segments.1.max_tracking_error_m: {max: 0.03, why: "the figure-eight's 20 mm max band x 2.0 / 1.33: measured 15.5 mm"}
