# Issue 6: payload mass change mid-flight. The paper hover (cos(0.5 t) on x, y, z) is flown with the
# nominal 2.0 kg (what the controller's model believes too); at t = 30.5 s simulated the mock picks up
# +30 % (0.6 kg, at rest relative to the body: velocity continuous, inertia scaled with the mass). At
# the old hover thrust that is a step of g (1 - m0/m1) = 2.26 m/s^2 downwards, 2.47 m/s^2 at this
# time (u1 carries g - d_z with d_z = cos(15.25) = -0.91): the observer must absorb it in flight.
# Timing (measured, lockstep, robust controller): the point is reached at 9.9 s (px4) / 15.1 s
# (ardupilot) and the hold ends 25 s later, so at 30.5 s both have settled for > 15 s and the metrics'
# window (the last 10 s of the hold: [24.9, 34.9] s px4, [30.1, 40.1] s ardupilot) holds the change
# and its whole transient on both personalities (px4: 4.4 s of hold after it; ardupilot: 9.6 s).
# The response to the change is measured by payload_* metrics (offboard/hil/runner.py payload_response:
# from the mock's payload event to the end of its hover segment; recovery = back within 2 cm for good).
# settle_time_s counts from the switch into offboard, so it is not used here.
name: payload-30pct
description: >
  Paper hover point under cos(0.5 t); +30 % mass (0.6 kg) picked up at t = 30.5 s, mid-hold, with the
  controller still modelling 2.0 kg.
mission: paper-hover
mock:
  vehicle: quad-x                # the paper's quadrotor as a PX4 quad-X (not the personality's default SITL airframe)
  estimator: {model: ideal}        # the law judged on exact truth (the calibrated estimate: sitl_mock/estimator.py)
  disturbance:
    - {kind: cosine, channels: [x, y, z], amplitude: 1.0, omega_rad_s: 0.5}
  payload:
    - {t_s: 30.5, add_mass_pct: 30.0}
criteria:
  mission_complete: {equals: true, why: "the point was reached and held 25 s, the payload picked up during the hold"}
  max_position_error_last_10s_m: {max: 0.08, why: "the payload transient's peak, in the window on both personalities: measured 61.1 mm (px4 and ardupilot, 0.46 s after the change) vs 9.9 mm before it; +30 % margin"}
  rms_position_error_m: {max: 0.03, why: "the daemon issue's 3 cm RMS bound still holds with the change inside the last 10 s: measured 16.4 mm px4, 16.7 mm ardupilot (6.6 mm without payload)"}
  payload_recovery_time_s: {max: 2.0, why: "back within 2 cm of the point for good within 2 s of the change (measured 1.13 s by hand from series.npz, px4 and ardupilot)"}
  payload_peak_error_after_event_m: {max: 0.08, why: "the transient's peak: measured 61.1 mm, 0.46 s after the change; +30 % margin"}
  final_position_error_m: {max: 0.02, why: "recovered by the end of the hold (>= 4.4 s after the change; 2 cm reached after 1.13 s): measured 12.6 mm px4, 9.6 mm ardupilot, the cosine's own level (9.8 / 7.4 mm without payload)"}
  final_yaw_error_rad: {min: -0.01, max: 0.01, why: "10 mrad, as paper-hover: a centred payload exerts no yaw torque"}
  max_commanded_tilt_rad: {max: 0.5237, why: "the 30 deg tilt limit is never commanded past"}
  max_tilt_rad: {max: 0.576, why: "as paper-hover: the airframe overshoots the 30 deg command by at most 3 deg (the take-off step; the payload adds no tilt)"}
  landed: {equals: true, why: "the mock's own AUTO.LAND / LAND (tuned for 2.0 kg) brings the 2.6 kg vehicle down"}
  disarmed: {equals: true, why: "and disarms"}
