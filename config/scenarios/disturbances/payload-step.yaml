# A 30 % payload step made through the target's own simulation parameters (docs/disturbances.md): PX4 SIH's
# SIH_MASS x 1.3 (its inertia unchanged: a payload at the centre of mass); ArduPilot SITL has no mass
# parameter, so there its weight's force equivalent, SIM_SHOVE_Z = 0.3 g body-down for 20 s (the same steady
# thrust; it accelerates g dm/m0 = 2.94 m/s^2 at the change where the payload does g dm/m1 = 2.26). The mock's
# own payload-30pct (config/scenarios/hil) stays what it is (+0.6 kg with the inertia scaled, under the
# paper's cos(0.5 t)). The same moment for every controller: 10 s after the hover point was reached.
# Figures: kind mock (quad-x, exact state) and the rehearsal --target-kind sitl; robust / pid; the real
# PX4 SIH figures are issue 19's (SIH_MASS 1.0 -> 1.3 kg once the vehicle had held 2.5 m for 10 s).
name: payload-step
description: >
  Take off, hover 2.5 m above the start (mission hover-2p5-30); 10 s after the point was reached the vehicle
  becomes 30 % heavier (PX4 SIH: SIH_MASS; ArduPilot SITL: its weight as a body-down shove), through the
  target's own simulation parameters; it ends with the hold.
mission: hover-2p5-30
mock:
  vehicle: quad-x                # the paper's quadrotor (kind mock only; a rehearsal flies the SITL airframe)
  estimator: {model: ideal}        # the law judged on exact truth (kind mock only)
inject:
  at: {segment: 0, after_reached_s: 10.0}
  disturbance: {kind: payload, add_mass_pct: 30.0}
criteria:
  mission_complete: {equals: true, why: "the point was reached and held 35 s, the payload on for the last 25 (ArduPilot: 20)"}
  inject_confirmed: {equals: true, why: "every PARAM_SET was echoed with its value: the vehicle flew the disturbance the scenario names"}
  inject_restored: {equals: true, why: "every parameter back at its value before the flight, confirmed: the next flight starts clean"}
  inject_clean_start: {equals: true, why: "nothing disturbing was set before the flight"}
  inject_window_complete: {equals: true, why: "the hold lasts the 20 s of both windows after the step"}
  max_commanded_tilt_rad: {max: 0.5237, why: "the 30 deg tilt limit is never commanded past"}
  landed: {equals: true, why: "the mass is back for the landing; the flight ends on the ground"}
targets:
  mock:
    criteria:
      inject_peak_error_m: {max: 0.08, why: "the observer absorbs the weight step in flight: measured robust 51.6 mm (px4), 49.1 mm (ardupilot), +50 %; pid 415-436 mm fails 5x (payload-30pct's 0.08 m bound, the same step)"}
      inject_recovery_time_s: {max: 2.0, why: "back inside the 5 cm band within 2 s (payload-30pct's bound): robust 0.5 / 0 s, pid 6.5 s"}
      inject_steady_rms_m: {max: 0.01, why: "10-20 s after the step the hold is back to mm: robust 0.0 mm, pid 3.1-3.2 mm"}
      inject_steady_offset_m: {max: 0.005, why: "no steady offset: robust 0.0, pid 2.0-2.1 mm"}
  sitl:
    px4:
      criteria:
        inject_peak_error_m: {max: 0.35, why: "the step stays inside PX4's 0.35 m band, by its estimate: real SIH robust 103 mm (issue 19), rehearsal 192 mm (the EKF's wander, peak 9 s after); pid 687 mm real, 698 mm rehearsal fails"}
        inject_steady_rms_m: {max: 0.12, why: "10-20 s after: real robust 50 mm, rehearsal 90 mm; pid 136 mm real, 207 mm rehearsal fails"}
        inject_steady_offset_m: {max: 0.05, why: "no steady offset beyond a 10 s mean of PX4's estimate: rehearsal robust 3.7 mm; pid 84 mm real, 65 mm rehearsal fails"}
    ardupilot:
      criteria:
        inject_peak_error_m: {max: 0.1, why: "the force equivalent on the SITL quad: rehearsal robust 47 mm, 2x room; pid 410 mm fails"}
        inject_recovery_time_s: {max: 2.0, why: "back inside the 5 cm band: rehearsal robust 0 s (never left), pid 6.3 s"}
        inject_steady_rms_m: {max: 0.01, why: "ArduCopter's EKF is mm-level: rehearsal robust 2.9 mm, pid 4.7 mm"}
