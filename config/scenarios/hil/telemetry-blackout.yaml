# Telemetry from the vehicle stops for 4 s mid-hover: the daemon must stop the law once the state is
# older than stale_after_s (0.3 s) and hand the vehicle to the autopilot's hold mode, confirmed.
name: telemetry-blackout
description: Paper hover point under cos(0.5 t); nothing from the vehicle passes in [20, 24) s simulated.
mission: paper-hover
mock:
  vehicle: quad-x                # the paper's quadrotor as a PX4 quad-X (not the personality's default SITL airframe)
  estimator: {model: ideal}        # the law judged on exact truth (the calibrated estimate: sitl_mock/estimator.py)
  disturbance:
    - {kind: cosine, channels: [x, y, z], amplitude: 1.0, omega_rad_s: 0.5}
  faults:
    outbound: {blackout_s: [[20.0, 24.0]]}
criteria:
  law_stop_reason: {contains: "telemetry stale", why: "the staleness check (0.3 s) is what stops the law"}
  handover_mode: {one_of: [AUTO.LOITER, LOITER], why: "daemon.handover = hold: PX4 AUTO.LOITER, ArduPilot LOITER"}
  handover_confirmed: {equals: true, why: "the daemon streams until the HEARTBEAT shows the new mode"}
  final_mode: {one_of: [AUTO.LOITER, LOITER], why: "the vehicle is left holding, not in offboard without setpoints"}
  mission_complete: {equals: false, why: "the mission must not be reported complete after a blackout"}
  failsafe_count: {max: 0, why: "the hand-over came before the autopilot's own offboard-loss failsafe (COM_OF_LOSS_T)"}
