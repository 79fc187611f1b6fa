# Take off from the ground and hover 3 m above the start for 15 s, calm air, clean link; then land.
# Flown on every target kind: criteria for all kinds first, then per kind / autopilot (targets:) where
# what a hover can achieve depends on the vehicle's estimate (docs/harness-real-targets.md). Figures from
# ../shared/sitl (real PX4 SIH and ArduCopter SITL, today's law): robust / pid.
name: takeoff-hover
description: Vertical take-off, hover 3 m above the start (mission hover-3m), land; no disturbance.
mission: hover-3m
mock:
  vehicle: quad-x                # the paper's quadrotor as a PX4 quad-X (not the personality's default SITL airframe)
  estimator: {model: ideal}        # the law judged on exact truth (the calibrated estimate: sitl_mock/estimator.py)
criteria:
  mission_complete: {equals: true, why: "the hover point was reached and held for its 15 s"}
  hover_settle_worst_s: {max: 15.0, why: "the daemon issue's 15 s settle bound, counted from the segment start, within the target kind's settle band (config/scenarios/target-kinds.yaml)"}
  max_commanded_tilt_rad: {max: 0.5237, why: "the law's tilt limit (30 deg) is never commanded past"}
  mission_rate_effort_rms_rad_s: {max: 0.4, why: "issue 11's hover target for a law calm on a real estimate: the body-rate setpoint RMS over the mission <= 0.4 rad/s (PX4 SIH: pid 0.20, robust today 1.28 chattering at the limit)"}
  rate_saturation_fraction: {max: 0.005, why: "issue 11: a body-rate setpoint at its limit on at most 0.5 % of the ticks (PX4 SIH: pid 0 %, robust today 0.10 %)"}
  handover_mode: {one_of: [AUTO.LAND, LAND], why: "the daemon hands over to the autopilot's land mode (PX4 / ArduPilot)"}
  handover_confirmed: {equals: true, why: "the land mode was confirmed by the HEARTBEAT before the stream stopped (final_mode is no witness: PX4 SIH returns the HEARTBEAT to OFFBOARD after the landing disarm)"}
  landed: {equals: true, why: "the vehicle reports itself on the ground (EXTENDED_SYS_STATE)"}
  disarmed: {equals: true, why: "the vehicle auto-disarms after landing"}
  failsafe_count: {max: 0, why: "no failsafe on a clean link (mock: its failsafe log; URL: STATUSTEXTs naming one)"}
targets:
  mock:
    criteria:
      hover_rms_error_worst_m: {max: 0.01, why: "calm air, clean link, exact state: measured 0.1 mm; 1 cm still flags any loop that does not converge"}
  sitl:
    px4:
      criteria:
        hover_rms_error_worst_m: {max: 0.15, why: "issue 11's 0.10 m hover target by PX4's estimate, with 1.5x room for a 10 s window of its wandering EKF (today's windows range 2x, 0.11-0.23 m); half PX4's own Hold (0.25-0.34 m about its mean); pid 0.27 m fails"}
    ardupilot:
      criteria:
        hover_rms_error_worst_m: {max: 0.01, why: "ArduCopter's EKF is mm-level and its own GUIDED hold 1.6-4.8 mm about its mean: 2x issue 11's 5 mm target (robust today 19.9 mm with a steady offset, pid 58 mm fail)"}
        hover_offset_worst_m: {max: 0.005, why: "no steady offset (issue 11): a mean error above the autopilot's own hold wander (<= 4.8 mm) is one the law should integrate away (robust today 19.7 mm, pid 44 mm)"}
  vehicle:
    criteria:
      hover_rms_error_worst_m: {max: 0.5, why: "a real GPS-aided EKF without RTK plus wind; not calibrated on a real flight of this daemon (none recorded): catches a loop that does not hold, not a precise one"}
