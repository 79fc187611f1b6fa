# The controller's hover throttle mis-set 25 % low: it believes 0.375 while the mock hovers at 0.5
# (the daemon's default `curve` thrust map, whose curve factor becomes 0.18 instead of 2/3).
name: hover-throttle-low
description: Paper hover point, calm air, controller model hover_throttle 0.375 (truth 0.5), curve map.
mission: paper-hover
mock:
  vehicle: quad-x                # the paper's quadrotor as a PX4 quad-X (not the personality's default SITL airframe)
  estimator: {model: ideal}        # the law judged on exact truth (the calibrated estimate: sitl_mock/estimator.py)
offboard:
  controller:
    model: {hover_throttle: 0.375}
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
