# `offboard demo`: the paper's hover scenario flown through MAVLink against the bundled mock vehicle
# (in-process, lockstep, real loopback UDP). d = cos(0.5 t) m/s^2 on x, y, z acts as a force in the
# mock's rigid-body physics. Sections: mock (sitl_mock config overrides), offboard (daemon settings
# overrides: vehicle, daemon, controller), mission (config/missions name or file).
name: demo
mission: paper-hover
mock:
  vehicle: quad-x                # the paper's quadrotor as a PX4 quad-X (not the personality's default SITL airframe)
  estimator: {model: ideal}        # the law judged on exact truth (the calibrated estimate: sitl_mock/estimator.py)
  disturbance:
    - {kind: cosine, channels: [x, y, z], amplitude: 1.0, omega_rad_s: 0.5}
offboard: {}
