# A bad link both ways: 20 % packet loss and 30 ms latency on telemetry and on setpoints.
name: loss-latency
description: Paper hover point under cos(0.5 t), 20 % loss + 30 ms latency in both directions.
mission: paper-hover
mock:
  vehicle: quad-x                # the paper's quadrotor as a PX4 quad-X (not the personality's default SITL airframe)
  estimator: {model: ideal}        # the law judged on exact truth (the calibrated estimate: sitl_mock/estimator.py)
  disturbance:
    - {kind: cosine, channels: [x, y, z], amplitude: 1.0, omega_rad_s: 0.5}
  faults:
    inbound: {loss_pct: 20.0, latency_ms: 30.0}
    outbound: {loss_pct: 20.0, latency_ms: 30.0}
criteria:
  mission_complete: {equals: true, why: "the point was reached and held"}
  settle_time_s: {max: 15.0, why: "the daemon issue's settle bound"}
  rms_position_error_m: {max: 0.03, why: "the daemon issue's 3 cm bound (docs/harness.md: 9.4 mm measured with this link)"}
  max_commanded_tilt_rad: {max: 0.5237, why: "the 30 deg tilt limit is never commanded past"}
  max_tilt_rad: {max: 1.0472, why: "60 deg, twice the command: the delay may make the airframe overshoot it (0.72 rad PX4, 0.78 ArduPilot), never toward a flip (without the thrust floor the ArduPilot mock rolled through 175 deg here)"}
  landed: {equals: true, why: "the flight ends on the ground"}
  failsafe_count: {max: 0, why: "loss never starves the stream long enough for the offboard-loss failsafe"}
