# The paper's Section 4 hover point flown through MAVLink against the mock (= `offboard demo`).
name: paper-hover
description: >
  Climb to (5, 5, 10) m ENU with yaw 0.1 rad and hold 25 s under d = cos(0.5 t) m/s^2 on x, y, z
  (a force in the mock's rigid-body physics), then land.
mission: paper-hover
mock:
  vehicle: quad-x                # the paper's quadrotor as a PX4 quad-X (not the personality's default SITL airframe)
  estimator: {model: ideal}        # the law judged on exact truth (the calibrated estimate: sitl_mock/estimator.py)
  disturbance:
    - {kind: cosine, channels: [x, y, z], amplitude: 1.0, omega_rad_s: 0.5}
criteria:
  mission_complete: {equals: true, why: "the point was reached within 5 cm and held for 25 s"}
  settle_time_s: {max: 15.0, why: "the daemon issue's bound: settled to 5 cm within 15 s of offboard"}
  rms_position_error_m: {max: 0.03, why: "the daemon issue's bound: RMS hover error over the last 10 s <= 3 cm"}
  final_yaw_error_rad: {min: -0.01, max: 0.01, why: "10 mrad, the bound of tests/test_daemon_flight.py"}
  max_commanded_tilt_rad: {max: 0.5237, why: "the law's tilt limit (30 deg) is never commanded past"}
  max_tilt_rad: {max: 0.576, why: "the airframe may overshoot the 30 deg command by 1-2 deg, never by more than 3"}
  disturbance_estimate_rms_error: {max: 0.06, why: "z observer a = 10 1/s: |d - d_hat| amplitude 0.5/sqrt(0.25+100) = 0.05 -> RMS 0.035 (x, y: a = 30, 0.012); measured 0.048 z"}
  landed: {equals: true, why: "the flight ends on the ground"}
  disarmed: {equals: true, why: "and disarmed"}
