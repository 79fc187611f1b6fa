# Figure-eight at 5 m altitude, peak speed 2 m/s, two laps, r, r_dot, r_ddot fed forward
# (config/missions/figure8.yaml: A = 3 m, period 13.33 s).
name: figure8
description: Two laps of a 6 m x 3 m figure-eight at 2 m/s peak with analytic feed-forward, then land.
mission: figure8
mock:
  vehicle: quad-x                # the paper's quadrotor as a PX4 quad-X (not the personality's default SITL airframe)
  estimator: {model: ideal}        # the law judged on exact truth (the calibrated estimate: sitl_mock/estimator.py)
criteria:
  mission_complete: {equals: true, why: "both laps flown and the final hover held"}
  tracking_max_speed_m_s: {min: 1.8, why: "the vehicle really flew the 2 m/s trajectory (10 % margin)"}
  tracking_max_error_steady_m: {max: 0.02, why: "after half a lap, feed-forward of r_dot, r_ddot leaves only the loop's residual: measured 9.5 mm"}
  tracking_rms_error_steady_m: {max: 0.01, why: "RMS of the same: measured 4 mm (23 mm without the NDO, sbc)"}
  tracking_max_error_m: {max: 0.6, why: "the lap starts at 2 m/s from a hover (a velocity step the vehicle cannot follow): measured 0.54 m"}
  max_commanded_tilt_rad: {max: 0.5237, why: "the 30 deg tilt limit is never commanded past"}
  landed: {equals: true, why: "the flight ends on the ground"}
