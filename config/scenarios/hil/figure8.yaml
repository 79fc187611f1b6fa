# Figure-eight at 5 m altitude, peak speed 2 m/s, two laps, r, r_dot, r_ddot fed forward
# (config/missions/figure8.yaml: A = 3 m, period 13.33 s). Flown on every target kind; tracking bands per
# kind / autopilot (targets:), set so that the PX4-style pid fails them by >= 3x on RMS
# (docs/harness-real-targets.md). Figures from ../shared/sitl (today's law): robust / pid.
name: figure8
description: Two laps of a 6 m x 3 m figure-eight at 2 m/s peak with analytic feed-forward, then land.
mission: figure8
mock:
  vehicle: quad-x                # the paper's quadrotor as a PX4 quad-X (not the personality's default SITL airframe)
  estimator: {model: ideal}        # the law judged on exact truth (the calibrated estimate: sitl_mock/estimator.py)
criteria:
  mission_complete: {equals: true, why: "both laps flown and the final hover held"}
  tracking_max_speed_m_s: {min: 1.8, why: "the vehicle really flew the 2 m/s trajectory (10 % margin)"}
  max_commanded_tilt_rad: {max: 0.5237, why: "the 30 deg tilt limit is never commanded past"}
  mission_rate_effort_rms_rad_s: {max: 0.6, why: "issue 11's figure-eight target for a law calm on a real estimate: body-rate setpoint RMS over the mission <= 0.6 rad/s (mock 0.41; PX4 SIH: pid 0.27, robust today 1.44; ArduCopter: pid 0.36, robust 0.53)"}
  rate_saturation_fraction: {max: 0.005, why: "issue 11: a body-rate setpoint at its limit on at most 0.5 % of the ticks, the stop after the laps included (mock 0.34 %; ArduCopter robust 0.39 %; PX4 SIH robust today 0.59 %)"}
  landed: {equals: true, why: "the flight ends on the ground"}
targets:
  mock:
    criteria:
      tracking_max_error_steady_m: {max: 0.02, why: "after half a lap, feed-forward of r_dot, r_ddot leaves only the loop's residual: measured 9.5 mm"}
      tracking_rms_error_steady_m: {max: 0.01, why: "RMS of the same: measured 4 mm (23 mm without the NDO, sbc; pid 162 mm fails by 16x)"}
      tracking_max_error_m: {max: 0.6, why: "the lap starts at 2 m/s from a hover (a velocity step the vehicle cannot follow): measured 0.54 m"}
  sitl:
    criteria:
      tracking_max_error_m: {max: 1.0, why: "the entry velocity step of 2 m/s from a hover on the real SITL airframes, weaker than the mock's (T/W 3): ArduCopter robust 0.69 m, pid 0.81 m; PX4 SIH robust 0.50 m"}
    px4:
      criteria:
        tracking_rms_error_steady_m: {max: 0.22, why: "a third of PX4's own position controller on the same figure-eight with position, velocity and acceleration setpoints (0.66 m RMS by its estimate); issue 11's 0.12 m target with 1.8x room; pid 0.88 m fails by 4.0x"}
        tracking_max_error_steady_m: {max: 0.45, why: "twice the RMS band (peak/RMS of this error is 1.5-2.4 on every target); PX4's own controller 0.98 m max; pid 1.31 m fails"}
    ardupilot:
      criteria:
        tracking_rms_error_steady_m: {max: 0.03, why: "ArduCopter's EKF is mm-level, so the error is the loop's own through ArduCopter's attitude and rate loops (mock, exact state: 4 mm); no own-controller figure on this figure-eight is recorded, so the band is set by separation: pid 114.5 mm fails by 3.8x (robust today 23.5 mm)"}
        tracking_max_error_steady_m: {max: 0.06, why: "twice the RMS band (peak/RMS 1.5-2.4 on every target): pid 169 mm fails (robust today 39 mm)"}
  vehicle:
    criteria:
      tracking_rms_error_steady_m: {max: 0.5, why: "a real GPS-aided EKF without RTK plus wind, not calibrated on a real flight of this daemon (none recorded): catches a vehicle that does not follow the figure, below PX4's own SIH figure (0.66 m)"}
      tracking_max_error_steady_m: {max: 1.0, why: "twice the RMS band"}
      tracking_max_error_m: {max: 1.5, why: "the entry step (1.0 m on the SITLs) plus the real estimate's wander"}
