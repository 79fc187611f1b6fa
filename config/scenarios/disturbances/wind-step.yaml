# A wind step with turbulence made through the target's own simulation parameters (docs/disturbances.md):
# ArduPilot SITL's SIM_WIND_* (SIM_WIND_T 1: the vehicle feels the full speed at 2.5 m, where the SITL's
# default square-law profile would give 0.82 m/s; SIM_WIND_TC 0.1: a 16 ms rise), PX4 SIH's SIH_WIND_N / E
# (PX4 since PR 26467, Feb 2026; without them: not applicable). The same moment for every controller: 10 s
# after the hover point was reached. 4 m/s from the north-east is what every airframe can hold below the
# 30 deg tilt limit: the drag is 0.7 m/s^2 on quad-x (0.35 N/(m/s), 2 kg), 0.97 m/s^2 on ArduPilot's SITL
# quad (0.724 N/(m/s), 3 kg) and 4 m/s^2 (22 deg) on PX4 SIH's (SIH_KDV 1 N/(m/s), 1 kg); at 6 m/s SIH's
# would need 31 deg and both controllers drift (measured: 6.2 m off).
# Figures: the mock, `offboard hil run config/scenarios/disturbances --controller robust --controller pid`
# (kind mock: quad-x, exact state), and the rehearsal `--target-kind sitl` (each personality's SITL airframe
# and fitted estimate); robust / pid. docs/disturbances.md has the tables.
name: wind-step
description: >
  Take off, hover 2.5 m above the start (mission hover-2p5-30); 10 s after the point was reached a wind
  of 4 m/s from the north-east (45 deg) with 1 m/s of turbulence starts, through the target's own
  simulation parameters; it stops when the hold ends.
mission: hover-2p5-30
mock:
  vehicle: quad-x                # the paper's quadrotor (kind mock only; a rehearsal flies the SITL airframe)
  estimator: {model: ideal}        # the law judged on exact truth (kind mock only)
inject:
  at: {segment: 0, after_reached_s: 10.0}
  disturbance: {kind: wind, speed_m_s: 4.0, from_deg: 45.0, turbulence_m_s: 1.0}
criteria:
  mission_complete: {equals: true, why: "the point was reached and held 35 s, the wind on for the last 25"}
  inject_confirmed: {equals: true, why: "every PARAM_SET of the wind was echoed with its value: the vehicle flew the disturbance the scenario names"}
  inject_restored: {equals: true, why: "every parameter back at its value before the flight, confirmed: the next flight starts clean"}
  inject_clean_start: {equals: true, why: "no wind, turbulence or failed motor was set before the flight (a leftover would disturb the 10 s before the step)"}
  inject_window_complete: {equals: true, why: "the hold lasts the 20 s of both windows after the step"}
  max_commanded_tilt_rad: {max: 0.5237, why: "the 30 deg tilt limit is never commanded past"}
  landed: {equals: true, why: "the wind is off for the landing; the flight ends on the ground"}
targets:
  mock:
    criteria:
      inject_peak_error_m: {max: 0.03, why: "the observer takes the drag step in flight: measured robust 12.1 mm (px4 with SIH_WIND), 11.5 mm (ardupilot), 2.5x room; pid 338-342 mm fails 11x"}
      inject_recovery_time_s: {max: 2.0, why: "back inside the 5 cm band within 2 s: robust never left it (0 s), pid 10.3 s"}
      inject_steady_rms_m: {max: 0.01, why: "10-20 s after the step the hold is the turbulence's: robust 0.0 (px4: SIH has none) / 2.0 mm (ardupilot), pid 25-27 mm"}
      inject_steady_offset_m: {max: 0.005, why: "no steady offset under a constant wind (the NDO's d-hat carries it): robust 0.0 / 0.2 mm, pid 22 mm (its integrator still winding)"}
  sitl:
    px4:
      criteria:
        inject_peak_error_m: {max: 0.8, why: "4 m/s^2 of drag on SIH's 1 kg at once, by PX4's wandering estimate: rehearsal robust 542 mm (tilt 29.5 deg), 1.5x room; pid 1707 mm fails"}
        inject_recovery_time_s: {max: 5.0, why: "back inside PX4's 0.35 m band: rehearsal robust 2.1 s, pid 19.8 s"}
        inject_steady_rms_m: {max: 0.12, why: "the EKF's wander (hover 45-49 mm real) plus what is left of the wind: rehearsal robust 87 mm, pid 228 mm"}
        inject_steady_offset_m: {max: 0.05, why: "no steady offset beyond a 10 s mean of PX4's estimate: rehearsal robust 12 mm, pid 123 mm"}
    ardupilot:
      criteria:
        inject_peak_error_m: {max: 0.22, why: "0.97 m/s^2 of drag on the SITL quad: rehearsal robust 143 mm, 1.5x room; pid 281 mm fails"}
        inject_recovery_time_s: {max: 4.0, why: "back inside the 5 cm band: rehearsal robust 2.5 s, pid 9.9 s"}
        inject_steady_rms_m: {max: 0.01, why: "ArduCopter's EKF is mm-level: rehearsal robust 3.3 mm (the turbulence), pid 24.9 mm"}
        inject_steady_offset_m: {max: 0.005, why: "no steady offset above the autopilot's own hold wander (<= 4.8 mm): rehearsal robust 0.4 mm, pid 19.7 mm"}
