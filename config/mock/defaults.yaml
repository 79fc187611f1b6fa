# Mock vehicle (sitl_mock) defaults shared by both personalities. Personality files (px4.yaml,
# ardupilot.yaml) override these; a mock scenario file (--scenario) and --set KEY=VALUE override both.
# Units are in the key names; frames: NED world, FRD body (MAVLink's).
personality: px4                 # px4 | ardupilot
physics_dt_s: 0.001              # 1 kHz rigid-body step (sitl_mock/multirotor.py), whole microseconds
initial:
  position_ned_m: [0.0, 0.0, 0.0]   # relative to home; z = 0 is on the ground
  yaw_deg: 0.0                      # heading, deg clockwise from north
home:                            # PX4 SITL's default home (Zurich, PX4_HOME_LAT/LON/ALT)
  lat_deg: 47.397742
  lon_deg: 8.545594
  alt_amsl_m: 488.0
wind_ned_m_s: [0.0, 0.0, 0.0]    # constant air velocity, NED m/s
disturbance: []                  # shared disturbance models (sitl_mock/disturbances.py); x, y, z in ENU m/s^2
payload: []                      # in-flight mass changes on the simulated clock, in increasing t_s, e.g.
                                 #   [{t_s: 25.0, add_mass_pct: 30.0}] or [{t_s: 25.0, add_mass_kg: 0.6}]
                                 #   (negative: a drop; optional inertia_kg_m2 [Ixx, Iyy, Izz] after it)
battery:                         # reported only; it never drains
  cells: 4
  cell_voltage_v: 4.0
  current_a: 0.5
  remaining_pct: 100
link:
  udp_listen: null               # set per personality
  udp_send: null
  tcp: null
  system_id: 1
  component_id: 1                # MAV_COMP_ID_AUTOPILOT1 (MAVSDK only discovers compid 1)
  coalesce_frames: true          # frames of one batch of steps share UDP datagrams of <= 1200 B (PX4 packs too)
  memory: null                   # NAME: an in-process link mem:NAME (offboard/mavlink/memory.py; offboard demo, HIL)
signing:                         # MAVLink 2 signing (offboard/mavlink/signing.py); the key never on the CLI
  key_file: null                 # file with the 32-byte key (raw or 64 hex chars), or
  key_env: null                  # NAME of an environment variable holding it as 64 hex chars
  link_id: 0                     # link id in outgoing signatures
  require: false                 # drop unsigned / badly signed frames (RADIO_STATUS excepted)
time:
  lockstep: false                # --lockstep: honour SYSTEM_TIME grants (see sitl_mock/vehicle.py)
  speedup: 1.0                   # simulated s per wall s when free-running (1e9: as fast as possible)
  lockstep_timeout_wall_s: 0.5   # no grant for this long (wall) -> free-run at speedup, counted as a stall
  hold_until_first_grant: false  # lockstep: stay at t = 0 until the first grant (deterministic start)
  epoch_unix_us: 1700000000000000  # time_unix_usec = epoch + sim time (2023-11-14T22:13:20Z)
  max_batch_steps: 20            # physics steps between event-loop yields (sockets served in between)
faults:                          # link faults, per direction (inbound = to the vehicle); sim-clock times
  seed: 1
  inbound:  {loss_pct: 0.0, latency_ms: 0.0, jitter_ms: 0.0, duplicate_pct: 0.0, reorder_pct: 0.0,
             corrupt_pct: 0.0, blackout_s: [], late_duplicate_hz: 0.0, late_duplicate_age_s: [],
             late_duplicate_windows_s: []}
  outbound: {loss_pct: 0.0, latency_ms: 0.0, jitter_ms: 0.0, duplicate_pct: 0.0, reorder_pct: 0.0,
             corrupt_pct: 0.0, blackout_s: [], late_duplicate_hz: 0.0, late_duplicate_age_s: [],
             late_duplicate_windows_s: []}
  # late_duplicate_*: late_duplicate_hz times per simulated second (within late_duplicate_windows_s
  # [start, end) windows, or always if none), a packet sent late_duplicate_age_s ago (the ages in
  # turn) is sent again: what a duplicating or buffering link does.
position_control:                # the mock autopilot's own position/attitude control (sitl_mock/position_control.py):
                                 # Hold / Land / Takeoff / failsafes; gains per personality in px4.yaml, ardupilot.yaml
  rate_hz: 250.0                 # runs at 250 Hz simulated (PX4 mc_pos_control follows the EKF, ~100-250 Hz)
  arrive_radius_m: 0.15          # a takeoff / return leg is done within this distance
estimator:                       # what telemetry reports and the autopilot flies on (sitl_mock/estimator.py)
  model: ekf                     # ekf: truth through the error model below | ideal: exact truth
  seed: 1                        # seed of the error processes (lockstep runs stay identical)
  # position_rate_hz, attitude_rate_hz, delay_s, position_ned_m, velocity_ned_m_s, attitude_rad and
  # gyro_noise_rad_s: each personality file gives the error model fitted to its real SITL.
record:                          # sitl-mock --record FILE.mcap (sitl_mock/recording.py); simulated clock
  truth_rate_hz: 50.0            # ground truth (/truth/state, /vehicle/pose, /tf, /truth/disturbance); 0: none
