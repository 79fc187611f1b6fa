# The Python API (`async with offboard.connect(url) as vehicle`, docs/api.md). Override any key with
# connect(url, sets=["api.KEY=VALUE"]); the daemon underneath keeps config/daemon/defaults.yaml
# (connect(url, sets=["daemon.KEY=VALUE"])).
api:
  acceptance_m: 0.1              # a take-off or goto has arrived once the vehicle is within this of its target, m
                                 #   (a mission's hover point accepts at 0.1 m too: config/missions/*.yaml) ...
  rest_speed_m_s: 0.1            # ... and slower than this, m/s (at rest)
  arrival_timeout_s: 15.0        # vehicle time from the reference reaching the target; not arrived by then: NotArrived
                                 #   (the vehicle goes on holding the target)
  telemetry_buffer: 256          # samples a telemetry() reader may fall behind before its oldest are dropped
# mock:px4 / mock:ardupilot: the bundled mock vehicle in-process, in lockstep (sitl_mock's configuration:
# config/mock/; connect(url, sets=["mock.KEY=VALUE"])). The HIL path scenarios' vehicle and estimate
# (config/scenarios/paths/): the paper's quadrotor as a quad-X, reporting its exact truth — so the daemon
# flies the exact-telemetry tuning, as `offboard demo` does.
mock:
  vehicle: quad-x
  estimator: {model: ideal}
