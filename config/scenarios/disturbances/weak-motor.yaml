# A weak motor made through the target's own simulation parameters (docs/disturbances.md): ArduPilot SITL's
# SIM_ENGINE_MUL 0.75 on motor 1 (SIM_ENGINE_FAIL bit 0: its PWM above 1000 x 0.75, which with the SITL
# quad's MOT_SPIN_MIN and thrust expo leaves it 55 % of its hover thrust); PX4 SIH cannot weaken one motor,
# so there every motor's thrust down 28 % (SIH_T_MAX 5.0 -> 3.6 N, issue 19). The same moment for every
# controller: 10 s after the hover point was reached; put back when the hold ends.
# Figures: kind mock (quad-x, exact state) and the rehearsal --target-kind sitl; robust / pid; the real ones
# are issue 19's (PX4 SIH T_MAX: robust peak 152 mm then 48 mm; ArduCopter motor 1: robust 219 mm then 1 mm).
name: weak-motor
description: >
  Take off, hover 2.5 m above the start (mission hover-2p5-30); 10 s after the point was reached motor 1
  weakens (ArduPilot SITL: SIM_ENGINE_MUL 0.75; PX4 SIH: every motor's thrust x 0.72), through the target's
  own simulation parameters; it is restored when the hold ends.
mission: hover-2p5-30
mock:
  vehicle: quad-x                # the paper's quadrotor (kind mock only; a rehearsal flies the SITL airframe)
  estimator: {model: ideal}        # the law judged on exact truth (kind mock only)
inject:
  at: {segment: 0, after_reached_s: 10.0}
  disturbance: {kind: weak_motor, motor: 1, engine_mul: 0.75, thrust_scale_all: 0.72}
criteria:
  mission_complete: {equals: true, why: "the point was reached and held 35 s, the motor weak for the last 25"}
  inject_confirmed: {equals: true, why: "every PARAM_SET was echoed with its value (MUL before FAIL: never a cut motor)"}
  inject_restored: {equals: true, why: "every parameter back at its value before the flight, confirmed (FAIL before MUL)"}
  inject_clean_start: {equals: true, why: "no motor was failed before the flight"}
  inject_window_complete: {equals: true, why: "the hold lasts the 20 s of both windows after the step"}
  max_commanded_tilt_rad: {max: 0.5237, why: "the 30 deg tilt limit is never commanded past"}
  landed: {equals: true, why: "the motor is restored for the landing; the flight ends on the ground"}
targets:
  mock:
    criteria:
      inject_peak_error_m: {max: 0.12, why: "measured robust 67.4 mm (px4: thrust x 0.72), 78.6 mm (ardupilot: motor 1 at 55 %), +50 %; pid 439-565 mm fails 3.7x"}
      inject_recovery_time_s: {max: 2.0, why: "back inside the 5 cm band within 2 s: robust 0.8-0.9 s, pid 6.7-7.0 s"}
      inject_steady_rms_m: {max: 0.01, why: "10-20 s after the hold is back to mm: robust 0.0, pid 3.5-4.0 mm"}
      inject_steady_offset_m: {max: 0.005, why: "no steady offset: robust 0.0, pid 2.4-2.6 mm"}
  sitl:
    px4:
      criteria:
        inject_peak_error_m: {max: 0.35, why: "inside PX4's 0.35 m band, by its estimate: real SIH robust 152 mm (issue 19), rehearsal 192 mm; pid rehearsal 891 mm fails"}
        inject_steady_rms_m: {max: 0.12, why: "10-20 s after: real robust 48 mm, rehearsal 91 mm; pid rehearsal 364 mm fails"}
        inject_steady_offset_m: {max: 0.05, why: "no steady offset: rehearsal robust 3.8 mm, pid 315 mm (at 0.68 hover thrust its integrator has not caught up)"}
    ardupilot:
      criteria:
        inject_peak_error_m: {max: 0.3, why: "the roll / pitch / yaw torque of the lost thrust: real ArduCopter robust 219 mm (issue 19, the + frame), rehearsal 125 mm (the mock's X: the same torque 45 deg off); pid rehearsal 264 mm"}
        inject_recovery_time_s: {max: 3.0, why: "back inside the 5 cm band: rehearsal robust 1.6 s, pid 5.5 s fails"}
        inject_steady_rms_m: {max: 0.01, why: "ArduCopter's EKF is mm-level: real robust 1 mm, rehearsal 3.0 mm, pid 4.4 mm"}
