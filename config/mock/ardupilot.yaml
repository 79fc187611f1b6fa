# ArduPilot (ArduCopter) personality. Sources: ArduCopter/GCS_MAVLink_Copter.cpp, mode_guided.cpp,
# libraries/GCS_MAVLink/GCS_Common.cpp, ArduCopter/Parameters.cpp; observed on ArduCopter 4.7.0-dev SITL
# (/work/shared/spec/autopilot-mavlink.md).
vehicle: ardupilot-sitl-quad      # config/vehicles/<name>.yaml or a path: ArduPilot SITL's `quad` model
link:
  udp_listen: null               # ArduPilot SITL serves TCP; add --udp-listen for UDP as well
  udp_send: null
  tcp: 127.0.0.1:5760            # SERIAL0
ardupilot:
  streams:                       # Hz on a fresh link: only HEARTBEAT and TIMESYNC until requested (observed)
    HEARTBEAT: 1.0
    SYS_STATUS: 0.0              # EXTENDED_STATUS group
    EXTENDED_SYS_STATE: 0.0      # EXTENDED_STATUS group
    ATTITUDE: 0.0                # EXTRA1 group
    ATTITUDE_QUATERNION: 0.0     # by SET_MESSAGE_INTERVAL only
    LOCAL_POSITION_NED: 0.0      # POSITION group; sent only once the EKF is ready
    ODOMETRY: null               # ArduCopter does not send ODOMETRY
    HIGHRES_IMU: 0.0             # by SET_MESSAGE_INTERVAL only
    GLOBAL_POSITION_INT: 0.0     # POSITION group; sent only once the EKF is ready
    BATTERY_STATUS: 0.0          # EXTRA3 group
    TIMESYNC: 0.1                # assumption: ArduPilot's periodic TIMESYNC request, ~every 10 s
    SYSTEM_TIME: 0.0             # EXTRA3 group
    HOME_POSITION: 0.0
    ATTITUDE_TARGET: 0.0
    POSITION_TARGET_LOCAL_NED: 0.0
  params:
    GUID_OPTIONS: 0              # int32; bit 3 (8): SET_ATTITUDE_TARGET thrust is thrust, else climb rate
    GUID_TIMEOUT: 3.0            # s
    DISARM_DELAY: 10             # int8 s
    WPNAV_SPEED_UP: 250.0        # cm/s
    WPNAV_SPEED_DN: 150.0        # cm/s
    LAND_SPEED: 50.0             # cm/s
    RTL_ALT: 1500.0              # cm
    MOT_THST_HOVER: 0.39         # the real SITL's learned value (PARM in ../shared/sitl/ardupilot-hil-session.BIN)
    ATC_ACCEL_R_MAX: 110000.0    # cdeg/s^2, rate-target acceleration limits (ArduCopter defaults, as logged)
    ATC_ACCEL_P_MAX: 110000.0
    ATC_ACCEL_Y_MAX: 27000.0
    MOT_SPOOL_TIME: 0.5          # s, as logged
    ATC_ANGLE_BOOST: 1           # as logged: GUIDED's thrust is tilt-compensated (set_throttle_out, angle boost)
  ekf_ready_s: 5.0               # real SITL: 20-40 s; short so tests are quick
  takeoff_spool_s: 3.0           # observed: the climb starts ~3 s after the NAV_TAKEOFF ACK
  arming_delay_s: 2.0            # ArduCopter config.h ARMING_DELAY_SEC: the motors stay off 2 s after arming; with
                                 #   MOT_SPOOL_TIME the recorded GUIDED take-offs leave the ground 2.5-2.6 s after arming
  default_takeoff_alt_m: 2.5
  flight_sw_version: [4, 7, 0]
  sitl:                          # ArduPilot SITL's own simulation parameters (sitl_mock/sim_params.py): what the
                                 # harness disturbs a real SITL with, here with the same names, types and defaults
    params:                      # libraries/SITL/SITL.cpp AP_GROUPINFO defaults
      SIM_WIND_SPD: 0.0          # m/s
      SIM_WIND_DIR: 180.0        # deg, where the wind comes from
      SIM_WIND_TURB: 0.0         # m/s
      SIM_WIND_TC: 5.0           # s (the filter's time constant is TC / 2 pi: calc_lowpass_alpha_dt(dt, 1 / TC))
      SIM_WIND_DIR_Z: 0.0        # deg
      SIM_WIND_T: 0              # int8, SIM::WIND_TYPE_SQRT: speed x sqrt(h / T_ALT) below T_ALT
      SIM_WIND_T_ALT: 60.0       # m
      SIM_WIND_T_COEF: 0.01      # (m/s)/m, for SIM_WIND_T 2
      SIM_ENGINE_MUL: 0.0        # scale of the PWM above 1000 of the servos in SIM_ENGINE_FAIL
      SIM_ENGINE_FAIL: 0         # int32 bitmask, bit 0 = servo 1
      SIM_SHOVE_X: 0.0           # m/s^2 body frame
      SIM_SHOVE_Y: 0.0
      SIM_SHOVE_Z: 0.0
      SIM_SHOVE_TIME: 0          # int32 ms
    rate_hz: 1200.0              # SIM_RATE_HZ_DEFAULT (SITL.cpp): the turbulence filter's 0.98 is per step of it
    wind_start_delay_s: 5.0      # AP_HAL_SITL/SITL_State.cpp: "give 5 seconds to calibrate airspeed sensor at 0 wind"
    turbulence_seed: 1
    motor:                       # SIM_Frame.h FrameModel defaults (the SITL quad's motors, SIM_Motor.cpp)
      pwm_min: 1000.0
      pwm_max: 2000.0
      spin_min: 0.15
      spin_max: 0.95
      expo: 0.65                 # propExpo
position_control:                # ArduCopter AC_PosControl / AC_AttitudeControl defaults flown by the mock's PX4-structured
                                 # controller (sitl_mock/position_control.py). Source: the PARM records of the real SITL's
                                 # DataFlash log (../shared/sitl/ardupilot-hil-session.BIN, ArduCopter 4.7.0-dev, copter.parm).
  pos_p_xy: 1.0                  # PSC_POSXY_P, (m/s)/m
  pos_p_z: 1.0                   # PSC_POSZ_P, (m/s)/m
  vel_p_xy: 2.0                  # PSC_VELXY_P, (m/s^2)/(m/s)
  vel_i_xy: 1.0                  # PSC_VELXY_I, (m/s^2)/m
  vel_d_xy: 0.25                 # PSC_VELXY_D, (m/s^2)/(m/s^2)
  vel_p_z: 5.0                   # PSC_VELZ_P, (m/s^2)/(m/s)
  vel_i_z: 2.0                   # PSC_VELZ_I is 0: ArduCopter integrates in its z acceleration loop (PSC_ACCZ_P 0.5,
                                 #   PSC_ACCZ_I 1.0), which this structure has not; assumption: PX4's 2.0 absorbs the
                                 #   hover-thrust error instead
  vel_d_z: 0.0                   # PSC_VELZ_D
  max_vel_xy_m_s: 10.0           # WPNAV_SPEED 1000 cm/s
  max_vel_up_m_s: 2.5            # WPNAV_SPEED_UP 250 cm/s
  max_vel_down_m_s: 1.5          # WPNAV_SPEED_DN 150 cm/s
  max_acc_xy_m_s2: 2.5           # WPNAV_ACCEL 250 cm/s^2 (ArduCopter default; not in the log's PARM list above)
  max_acc_up_m_s2: 2.5           # PILOT_ACCEL_Z 250 cm/s^2
  max_acc_down_m_s2: 2.5         # PILOT_ACCEL_Z 250 cm/s^2
  max_tilt_deg: 30.0             # ANGLE_MAX 3000 cdeg
  thrust_min: 0.12               # assumption: PX4's MPC_THR_MIN (ArduCopter's MOT_SPIN_MIN 0.15 is a motor-output floor,
                                 #   not on this normalized-thrust scale)
  thrust_max: 1.0                # full thrust (MOT_SPIN_MAX 0.95 is likewise a motor-output ceiling)
  thrust_xy_margin: 0.3          # assumption: PX4's MPC_THR_XY_MARG (ArduCopter prioritizes attitude in its mixer)
  att_p: [4.5, 4.5, 4.5]         # ATC_ANG_RLL_P, ATC_ANG_PIT_P, ATC_ANG_YAW_P, 1/s
  yaw_weight: 1.0                # ArduCopter has no yaw de-weighting of the attitude error
  max_rate_deg_s: [220.0, 220.0, 202.5]  # ATC_RATE_R/P/Y_MAX are 0 (no limit); assumption: 220 deg/s roll/pitch,
                                         #   PILOT_Y_RATE 202.5 deg/s yaw
estimator:                       # EKF3 in SITL, fitted to ../shared/sitl/ardupilot-hil-session.BIN (XKF1 core 0 and ATT
  # vs SITL truth SIM2 / SIM, hover windows 50-62 s and 80-92 s) and to the recorded LOCAL_POSITION_NED.
  # Order: north, east, down / roll, pitch, yaw.
  position_rate_hz: 400.0        # ArduCopter's main loop (SCHED_LOOP_RATE 400): the EKF output every loop
  attitude_rate_hz: 400.0
  delay_s: 0.0                   # velocity lag ~0; position lags truth 16-26 ms in the figure-eight (not modelled)
  position_ned_m:                # XKF1 - SIM2 in 12 s hover windows (10 Hz): std 4-6 / 3-4 / 7-18 mm, 1/e 1.8-2.3 s.
    # In so short a window a 2 s Gauss-Markov process would show a 1/e time of 1.1 s: the error is
    # slow and smooth. tau 20 s with a 1 s lag gives window std 0.32 sigma and 1/e 1.9 s (simulated
    # with the same windows), and lets a position loop follow it, as the recorded hovers show (the
    # robust law's hover held 1.2-1.5 mm about its mean by this estimate).
    mean: [0.0, 0.0, 0.0]        # SIM2's origin differs from the EKF's by (-1, 2, 9) cm: not an estimate error
    sigma: [0.015, 0.012, 0.03]
    tau_s: [20.0, 20.0, 20.0]
    smooth_s: [1.0, 1.0, 1.0]
  velocity_ned_m_s:              # hover std 4-6 / 3-4 / 1-2 mm/s, 1/e ~2 s
    mean: [-0.016, 0.015, 0.0]   # LOCAL_POSITION_NED reports (-0.016, +0.015) m/s while the position stays put (both
                                 #   recorded hovers, and vs SIM2 in all four flights): a bias, not motion
    sigma: [0.005, 0.004, 0.002]
    tau_s: [2.0, 2.0, 2.0]
    smooth_s: [0.1, 0.1, 0.1]    # recorded velocity increments 0.08-0.10 mm/s per 10 ms (x, y): a smooth output
  attitude_rad:                  # ATT vs SIM: roll/pitch +0.17 +/- 0.02 deg, yaw +0.1..0.6 +/- 0.2..0.4 deg
    mean: [0.0030, 0.0029, 0.0]
    sigma: [0.0004, 0.0004, 0.0060]
    tau_s: [2.0, 2.0, 3.0]
    smooth_s: [0.02, 0.02, 0.02]
  gyro_noise_rad_s: 0.0002       # SITL's gyro: radians(0.04) U(-1, 1) per sample (SIM_GYR1_RND 0), then INS_GYRO_FILTER;
                                 #   the probe's 400 Hz RATE log: sample-to-sample 0.0002-0.0003 rad/s (roll, pitch)
