# A shove made through the target's own simulation parameters (docs/disturbances.md): ArduPilot SITL's
# SIM_SHOVE_X 2 m/s^2 (body forward) for SIM_SHOVE_TIME 3000 ms, after which the SITL sets the time back to 0
# itself. PX4 SIH has no parameter that pushes the vehicle: not applicable there (nor on the mock's PX4
# personality, which has the same parameters as SIH). 2 m/s^2 for 3 s is a push the observer can take while it
# lasts (a 0.5 s impulse of 4 m/s^2 is over before any observer answers: robust and pid differ by 1.4x only).
# The same moment for every controller: 10 s after the hover point was reached.
# Figures: kind mock (quad-x, exact state) and the rehearsal --target-kind sitl (ArduPilot's SITL quad);
# robust / pid.
name: shove
description: >
  Take off, hover 2.5 m above the start (mission hover-2p5-30); 10 s after the point was reached the
  vehicle is pushed forward at 2 m/s^2 for 3 s (ArduPilot SITL's SIM_SHOVE_*), through the target's own
  simulation parameters.
mission: hover-2p5-30
mock:
  vehicle: quad-x                # the paper's quadrotor (kind mock only; a rehearsal flies the SITL airframe)
  estimator: {model: ideal}        # the law judged on exact truth (kind mock only)
inject:
  at: {segment: 0, after_reached_s: 10.0}
  disturbance: {kind: shove, accel_frd_m_s2: [2.0, 0.0, 0.0], duration_s: 3.0}
criteria:
  mission_complete: {equals: true, why: "the point was reached and held 35 s"}
  inject_confirmed: {equals: true, why: "every PARAM_SET was echoed with its value: the vehicle flew the push the scenario names"}
  inject_restored: {equals: true, why: "every parameter back at its value before the flight, confirmed"}
  inject_clean_start: {equals: true, why: "no shove was pending before the flight"}
  inject_window_complete: {equals: true, why: "the hold lasts the 20 s of both windows after the push"}
  max_commanded_tilt_rad: {max: 0.5237, why: "the 30 deg tilt limit is never commanded past"}
  landed: {equals: true, why: "the flight ends on the ground"}
targets:
  mock:
    criteria:
      inject_peak_error_m: {max: 0.06, why: "the observer takes the push while it lasts: measured robust 30.8 mm (ardupilot), 2x room; pid 943 mm fails 30x"}
      inject_recovery_time_s: {max: 2.0, why: "back inside the 5 cm band within 2 s: robust never left it, pid 14.6 s"}
      inject_steady_rms_m: {max: 0.01, why: "10-20 s after (the push ended at 3 s): robust 0.0 mm, pid 66 mm"}
      inject_steady_offset_m: {max: 0.005, why: "no offset left: robust 0.0, pid 56 mm"}
  sitl:
    ardupilot:
      criteria:
        inject_peak_error_m: {max: 0.4, why: "2 m/s^2 on the SITL quad by its estimate: rehearsal robust 267 mm, 1.5x room; pid 563 mm fails"}
        inject_recovery_time_s: {max: 9.0, why: "back inside the 5 cm band, the push's end a second step: rehearsal robust 5.9 s, pid 12.8 s fails"}
        inject_steady_rms_m: {max: 0.01, why: "ArduCopter's EKF is mm-level: rehearsal robust 2.7 mm, pid 43 mm"}
        inject_steady_offset_m: {max: 0.005, why: "no offset left: rehearsal robust 0.6 mm, pid 36 mm"}
