# The harness issue's robustness requirement: >= 99 % of 200 flights of the paper's hover point pass
# with the robust NDO-SBC on the PX4 personality, over mass +-25 %, hover throttle +-25 % and wind up
# to 5 m/s. Each run's values come from (seed, run index) alone: re-fly one with --rerun SEED.
name: robustness-200
description: >
  paper-hover (climb to (5, 5, 10) m ENU, yaw 0.1 rad, hold 25 s under d = cos(0.5 t) m/s^2 on x, y, z,
  land) x 200 runs, robust controller, PX4: flown mass +-25 % (same motors), controller hover-throttle
  belief +-25 %, constant wind 0-5 m/s from a random direction.
scenario: paper-hover
controller: robust
personality: px4
runs: 200
seed: 20240806
min_success_rate: 0.99
sample:
  mass_rel: {dist: uniform, low: -0.25, high: 0.25}            # 1.5 .. 2.5 kg flown, controller believes 2.0
  hover_throttle_rel: {dist: uniform, low: -0.25, high: 0.25}  # belief 0.375 .. 0.625 (nominal 0.5)
  wind_speed_m_s: {dist: uniform, low: 0.0, high: 5.0}
drop_criteria:
  disturbance_estimate_rms_error: >
    it compares d_hat with the scenario's cos(0.5 t) alone, but here d_hat rightly also carries the wind's
    drag (0.35 N/(m/s): up to 1.2 m/s^2 at 5 m/s on 1.5 kg) and the mass / thrust-map mismatch, which no
    truth series records; tracking (RMS, settle, yaw, tilt) is the requirement
