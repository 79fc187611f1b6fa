# The controller's hover throttle mis-set 25 % high: it believes 0.625 while the mock hovers at 0.5.
# The `curve` thrust map cannot represent 0.625 with T/W = 3 (its curve factor would be 1.24 > 1, the
# loader refuses it), so this uses PX4's linear `hover` map n = h u1 / (m g) — with h = 0.625 it asks
# for 41 % more thrust than the weight at first; the z observer must absorb it.
name: hover-throttle-high
description: Paper hover point, calm air, controller model hover_throttle 0.625 (truth 0.5), linear hover map.
mission: paper-hover
mock:
  vehicle: quad-x                # the paper's quadrotor as a PX4 quad-X (not the personality's default SITL airframe)
  estimator: {model: ideal}        # the law judged on exact truth (the calibrated estimate: sitl_mock/estimator.py)
offboard:
  controller:
    thrust_model: hover
    model: {hover_throttle: 0.625}
criteria:
  mission_complete: {equals: true, why: "the point was reached and held"}
  settle_time_s: {max: 15.0, why: "the daemon issue's settle bound, within the target kind's settle band (config/scenarios/target-kinds.yaml)"}
  max_commanded_tilt_rad: {max: 0.5237, why: "the 30 deg tilt limit is never commanded past"}
  landed: {equals: true, why: "the flight ends on the ground"}
targets:
  mock:
    criteria:
      rms_position_error_m: {max: 0.03, why: "the daemon issue's 3 cm bound: the observer absorbs the thrust-map error"}
  sitl:
    px4:
      criteria:
        rms_position_error_m: {max: 0.15, why: "the PX4 SIH hover band (takeoff-hover: issue 11's 0.10 m with room for the EKF's wander): the absorbed thrust-map error must not show above it"}
    ardupilot:
      criteria:
        rms_position_error_m: {max: 0.03, why: "the daemon issue's 3 cm bound, as on the mock: ArduCopter's EKF adds mm"}
  vehicle:
    criteria:
      rms_position_error_m: {max: 0.5, why: "the vehicle hover band (takeoff-hover): a real GPS-aided EKF plus wind, uncalibrated"}
