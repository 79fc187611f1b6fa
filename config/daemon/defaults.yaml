# Offboard daemon defaults (`offboard run`, `offboard demo`). Override with --config FILE / --set.
vehicle: quad-x                  # config/vehicles/<name>.yaml: the controller's model of the vehicle
daemon:
  rate_hz: 100.0                 # control loop rate (tested up to 500 Hz)
  telemetry_rate_hz: null        # ATTITUDE + LOCAL_POSITION_NED rate requested; null = rate_hz
  autopilot: auto                # auto | px4 | ardupilot (auto: from the HEARTBEAT)
  sysid: null                    # target system; null = the first autopilot heard
  connect_timeout_s: 15.0        # wait this long for an autopilot HEARTBEAT
  estimate_timeout_s: 90.0       # wait this long for attitude + position (ArduPilot EKF: 20-40 s)
  stale_after_s: 0.3             # telemetry older than this stops the law and hands over
  heartbeat_lost_s: 3.0          # no vehicle HEARTBEAT for this long: the vehicle stopped answering
  stream_preroll_s: 1.0          # setpoints streamed before asking for OFFBOARD (PX4 needs a live stream)
  arm_timeout_s: 60.0            # keep retrying arming this long while the vehicle is not ready
  handover: hold                 # hold | land: what the daemon asks for when it stops the law
  mode_confirm_timeout_s: 5.0    # a requested mode must show in the HEARTBEAT within this time
  landing_timeout_s: 120.0
  lockstep_wait_wall_s: 2.0      # lockstep: longest wall-clock wait for the vehicle's next frame
  predict_latency: true          # step the law with the state predicted to the tick time (docs/control-law.md)
  step_on_telemetry: true        # wall clock: step the law as soon as attitude + position are new (docs/links.md);
                                 #   the timer is the watchdog. false: tick on the timer (phase_lock below)
  ardupilot_angle_boost: true     # ArduCopter multiplies GUIDED thrust by 1/cos tilt (ATC_ANGLE_BOOST): send thrust x cos tilt
  phase_lock: true               # timer ticks only: tick 1.5 ms after the telemetry arrives (at the loop rate)
  pin_vehicle_address: true      # UDP: drop datagrams from other addresses than the vehicle's (counted);
                                 #   false for links whose address legitimately changes
  takeoff_altitude_m: 1.5        # climb vertically this much (holding x, y, yaw) before the mission
  takeoff_timeout_s: 30.0        # vehicle time; not there by then (underpowered, mis-set thrust): hand over
  takeoff_waits_for_motors: true # ArduPilot from the ground: the law starts when the motors can fly (arming delay +
                                 #   MOT_SPOOL_TIME, or the vehicle reports it left the ground), not at the arm (docs/daemon.md)
  ardupilot_arming_delay_s: 2.0  # ArduCopter's ARMING_DELAY_SEC (config.h: a build constant, not a parameter)
  ardupilot_spool_time_s: 0.5    # MOT_SPOOL_TIME when it cannot be read (ArduCopter's default)
  takeoff_spool_thrust_of_weight: 0.2  # thrust (x m g) streamed meanwhile: > 0, or ArduCopter never spools up
  limits:                        # what a trajectory may ask for (goto, circle, waypoints, files: docs/trajectories.md),
                                 #   checked before anything flies; PX4's parameters of the same limits and defaults
    max_speed_xy_m_s: 5.0        # horizontal (MPC_XY_CRUISE)
    max_speed_up_m_s: 3.0        # climb (MPC_Z_VEL_MAX_UP)
    max_speed_down_m_s: 1.5      # descent (MPC_Z_VEL_MAX_DN)
    max_acc_xy_m_s2: 3.0         # horizontal (MPC_ACC_HOR); also at most g tan(controller.limits.max_tilt_rad)
    max_acc_up_m_s2: 4.0         # (MPC_ACC_UP_MAX)
    max_acc_down_m_s2: 3.0       # (MPC_ACC_DOWN_MAX)
    max_yaw_rate_rad_s: 0.785    # 45 deg/s (MPC_YAWRAUTO_MAX)
    max_yaw_acc_rad_s2: 1.047    # 60 deg/s^2 (MPC_YAWRAUTO_ACC)
  position_target:               # --controller autopilot: the autopilot's own position control flies the reference (docs/daemon.md)
    rate_hz: 50.0                # SET_POSITION_TARGET_LOCAL_NED (position + velocity + acceleration + yaw) per second
  reference_stream:              # offboard run --reference URL: a planner's SET_POSITION_TARGET_LOCAL_NED (docs/reference-stream.md)
    timeout_s: 0.5               # no target for this long (vehicle time): hold the last received position
    extrapolate_s: 0.1           # between targets, move on with their velocity/acceleration at most this long
  geofence:                      # box in the local ENU frame (x east, y north, z up), m
    min_enu_m: [-100.0, -100.0, -2.0]
    max_enu_m: [100.0, 100.0, 50.0]
  signing:                       # MAVLink 2 signing (offboard/mavlink/signing.py); the key never on the CLI
    key_file: null               # file with the 32-byte key (raw or 64 hex chars), or
    key_env: null                # NAME of an environment variable holding it as 64 hex chars
    link_id: 0                   # link id in outgoing signatures
    require: false               # drop unsigned / badly signed frames (RADIO_STATUS excepted)
tuning: null                     # a tuning profile over these defaults: config/controllers/tuning/NAME.yaml or a file
                                 #   (exact-telemetry: the bundled mock reporting its truth; offboard demo picks it)
controller:
  # Tuned for real autopilots: PX4 SIH and ArduCopter SITL flown closed loop (docs/control-law.md,
  # "A law that stays calm on a real estimate"). Rate-output mode uses only stage 1 of the attitude
  # backstepping (alpha = phi_d_dot - c e), so c on roll/pitch/yaw is the attitude P gain: 4.0 and 2.8,
  # PX4's MC_ROLL_P / MC_YAW_P as the real SITL logs them. PX4's rate loop answers a body-rate setpoint
  # with about 60 ms of lag plus 44 ms of delay (SIH), so the x, y position loop must cross over near
  # 2.5 rad/s to keep 45+ deg of phase margin: c = k = h = 0.5 with a 2 m/s boundary layer
  # (delta_max/boundary = 1 1/s) gives K_p = 2.75 1/s^2, K_d = 2.0 1/s. The x, y observer is slow (a = 2):
  # it differentiates the estimated velocity, whose jitter a fast observer turns into rate commands. The
  # figure-eight is then tracked by feed-forward, with the vehicle's linear drag in the model (learnt in
  # flight, `drag`), and the velocity made consistent with the estimated position (`velocity_filter`).
  # z keeps no switching term (gamma 0); the observer does the disturbance rejection.
  gains:
    x:     {c: 0.5, k: 0.5, h: 0.5, boundary_width: 2.0, a: 2.0}
    y:     {c: 0.5, k: 0.5, h: 0.5, boundary_width: 2.0, a: 2.0}
    z:     {gamma: 0.0}
    roll:  {c: 4.0}
    pitch: {c: 4.0}
    yaw:   {c: 2.8}
  command_filter: {omega_n_rad_s: 40.0}
  velocity_filter: {enabled: true, omega_rad_s: 2.0}
  drag: {enabled: true}
  # The thrust model (hover throttle, thrust curve, mass) is the law's belief; the z observer measures
  # its error, and x, y take the thrust that really acts from it (ArduCopter also boosts thrust by
  # 1/cos tilt in GUIDED; SIH's thrust is linear where the curve model is not).
  xy_thrust_from_observer: true
  # The mock (and PX4 with THR_MDL_FAC = 0) passes normalized thrust to rotors whose thrust goes as
  # omega^2: the curve map keeps the z loop's gain at its design value (the linear `hover` map was
  # 1.5x off at hover on quad-x). The z observer is fed the thrust the rotors deliver after the
  # motor lag (quad-x airframe.motor_time_constant_s), not the one just sent.
  thrust_model: curve
  thrust_lag_s: 0.03
  # Never command less than 0.2 m g in flight: at zero thrust the airframe has no roll / pitch
  # authority (PX4: MPC_THR_MIN; ArduCopter: MOT_SPIN_MIN). Without it, the climb-out after
  # ArduCopter's 1.6 s spool under 30 ms latency cut the thrust to 0 and the mock rolled through 175 deg.
  limits: {min_thrust_of_weight: 0.2}
