# Controller tuning for exact telemetry on a fast airframe: the bundled mock's `quad-x` (the paper's
# quadrotor, a PX4-style rate loop at about 78 rad/s) reporting its truth (`estimator.model: ideal`).
# `offboard demo` and `offboard hil run` fly it automatically whenever the embedded mock reports exact
# truth (offboard/demo.py fly_mock); elsewhere select it with `--set tuning=exact-telemetry`.
# These were the daemon's defaults before real SITLs were flown (docs/control-law.md "Rate-output
# mode"): a position loop crossing over near 5.5 rad/s, which the fast rate loop leaves 48 deg of
# phase margin. On PX4 SIH's slower rate loop (60 ms + 44 ms delay) the same loop has 8 deg and chatters
# at the rate limit on a real estimate: config/daemon/defaults.yaml is the tuning for real autopilots.
# Layered over config/daemon/defaults.yaml (under --config / --set).
controller:
  gains:
    x:     {c: 1.0, k: 1.0, h: 2.0, boundary_width: 1.0, a: 30.0}
    y:     {c: 1.0, k: 1.0, h: 2.0, boundary_width: 1.0, a: 30.0}
    z:     {gamma: 0.0}
    roll:  {c: 6.5}
    pitch: {c: 6.5}
    yaw:   {c: 2.8}
  command_filter: {omega_n_rad_s: 40.0}
  velocity_filter: {enabled: false}   # exact position and velocity agree already
  drag: {enabled: false}              # the observer at a = 30 carries quad-x's small drag
  xy_thrust_from_observer: false      # the demo's z disturbance (cos 0.5 t) is a disturbance, not thrust
  thrust_model: curve
  thrust_lag_s: 0.03
