# PX4 personality (default). Sources: src/modules/mavlink/mavlink_main.cpp (MAVLINK_MODE_ONBOARD
# stream rates), src/modules/commander/commander_params.c and mc_pos_control params (defaults),
# ROMFS/px4fmu_common/init.d-posix/px4-rc.mavlink (the SITL offboard link 14580 -> 14540).
vehicle: px4-sih-quadx           # config/vehicles/<name>.yaml or a path: PX4 SIH's airframe 10040 sihsim_quadx
link:
  udp_listen: 127.0.0.1:14580
  udp_send: 127.0.0.1:14540
  tcp: null
px4:
  streams:                       # Hz on the onboard link; null = not a PX4 stream of the mock
    HEARTBEAT: 1.0               # fixed: SET_MESSAGE_INTERVAL on HEARTBEAT answers FAILED
    SYS_STATUS: 5.0
    EXTENDED_SYS_STATE: 5.0
    ATTITUDE: 100.0
    ATTITUDE_QUATERNION: 50.0
    LOCAL_POSITION_NED: 30.0
    ODOMETRY: 30.0
    HIGHRES_IMU: 50.0
    GLOBAL_POSITION_INT: 50.0
    BATTERY_STATUS: 0.5
    TIMESYNC: 10.0
    SYSTEM_TIME: 1.0             # suppressed while lockstep is engaged (the end-of-frame marker is a SYSTEM_TIME)
    HOME_POSITION: 0.5
    ATTITUDE_TARGET: 10.0        # thrust reported as 0 on multicopters (PX4 issue #16465)
    POSITION_TARGET_LOCAL_NED: 10.0
    LINK_NODE_STATUS: 1.0        # id 8 (common.xml, wip): seen at 1.0 Hz on the real SITL's API link
    TIME_ESTIMATE_TO_TARGET: 0.5 # id 380: 0.5 Hz observed
    CURRENT_EVENT_SEQUENCE: 0.3333333  # id 411: every 3 s observed
    CURRENT_MODE: 0.5            # id 436: 0.5 Hz observed (common.xml: "nominally 0.5 Hz")
  params:
    COM_OF_LOSS_T: 1.0           # s
    COM_OBL_RC_ACT: 0            # 0 Position, 1 Altitude, 2 Stabilized, 3 Return, 4 Land, 5 Hold, 6 Terminate, 7 Disarm
    MPC_THR_HOVER: 0.5
    COM_DISARM_PRFLT: 10.0       # s
    COM_DISARM_LAND: 2.0         # s
    MPC_LAND_SPEED: 0.7          # m/s
    MPC_TKO_SPEED: 1.5           # m/s
    MIS_TAKEOFF_ALT: 2.5         # m
    RTL_RETURN_ALT: 30.0         # m (the real SITL's ULog: 30)
    RTL_MIN_DIST: 10.0           # m; the RTL time estimate (TIME_ESTIMATE_TO_TARGET), values from the ULogs:
    RTL_TIME_FACTOR: 1.1
    RTL_TIME_MARGIN: 100         # s (int32)
    MPC_XY_CRUISE: 5.0           # m/s
    MPC_Z_V_AUTO_UP: 3.0         # m/s
    MPC_Z_V_AUTO_DN: 1.5         # m/s
  posctl_no_rc_descent_m_s: 0.5  # observed on PX4 SITL: POSCTL failsafe without RC sinks ~0.5 m/s
  flight_sw_version: [1, 16, 0]
  sih:                           # PX4 SIH's simulation parameters (sitl_mock/sim_params.py): SIH_MASS, SIH_T_MAX,
                                 # SIH_KDV always, at the flown airframe's values
    wind_params: false           # SIH_WIND_N / SIH_WIND_E: PX4 since PR 26467 (2026-02); the real SITL recorded in
                                 # ../shared/sitl (752ecd3d, between v1.16 and v1.17) has neither
position_control:                # PX4 mc_pos_control / mc_att_control parameters (sitl_mock/position_control.py).
                                 # Source: the initial parameters of the real SITL's ULogs (../shared/sitl/px4-sih-*.ulg,
                                 # PX4 main between v1.16 and v1.17, airframe 10040, defaults), which match
                                 # src/modules/mc_pos_control/*_params.c and mc_att_control_params.c except where noted.
  pos_p_xy: 0.95                 # MPC_XY_P, (m/s)/m
  pos_p_z: 1.0                   # MPC_Z_P, (m/s)/m
  vel_p_xy: 1.8                  # MPC_XY_VEL_P_ACC, (m/s^2)/(m/s)
  vel_i_xy: 0.4                  # MPC_XY_VEL_I_ACC, (m/s^2)/m
  vel_d_xy: 0.2                  # MPC_XY_VEL_D_ACC, (m/s^2)/(m/s^2)
  vel_p_z: 4.0                   # MPC_Z_VEL_P_ACC
  vel_i_z: 2.0                   # MPC_Z_VEL_I_ACC
  vel_d_z: 0.0                   # MPC_Z_VEL_D_ACC
  max_vel_xy_m_s: 12.0           # MPC_XY_VEL_MAX, m/s
  max_vel_up_m_s: 3.0            # MPC_Z_VEL_MAX_UP, m/s
  max_vel_down_m_s: 1.5          # MPC_Z_VEL_MAX_DN, m/s
  max_acc_xy_m_s2: 3.0           # MPC_ACC_HOR, m/s^2 (slew of the commanded velocity, see position_control.py)
  max_acc_up_m_s2: 4.0           # MPC_ACC_UP_MAX, m/s^2
  max_acc_down_m_s2: 3.0         # MPC_ACC_DOWN_MAX, m/s^2
  max_tilt_deg: 45.0             # MPC_TILTMAX_AIR, deg
  thrust_min: 0.12               # MPC_THR_MIN
  thrust_max: 1.0                # MPC_THR_MAX
  thrust_xy_margin: 0.3          # MPC_THR_XY_MARG
  att_p: [4.0, 4.0, 2.8]         # MC_ROLL_P, MC_PITCH_P (4.0 in the ULogs; 6.5 in older PX4), MC_YAW_P, 1/s
  yaw_weight: 0.4                # MC_YAW_WEIGHT
  max_rate_deg_s: [220.0, 220.0, 200.0]  # MC_ROLLRATE_MAX, MC_PITCHRATE_MAX, MC_YAWRATE_MAX, deg/s
estimator:                       # EKF2 on SIH, fitted to ../shared/sitl/px4-sih-hover-2p5-30-{robust,pid}.ulg:
  # vehicle_local_position / vehicle_attitude minus their *_groundtruth, two 40 s hover windows
  # (30-70 s and 155-195 s). Per axis: window std, 1/e correlation time, and the std of the estimate's
  # sample-to-sample increments (8 ms); sigma, tau_s and smooth_s reproduce all three when the model
  # is measured the same way (docs/mock-fidelity.md). Order: north, east, down / roll, pitch, yaw.
  position_rate_hz: 125.0        # vehicle_local_position is published at 125 Hz (ULog)
  attitude_rate_hz: 250.0        # vehicle_attitude at 250 Hz (ULog)
  delay_s: 0.0                   # best-fit lag estimate vs truth |lag| < 20 ms (EKF2's output predictor)
  position_ned_m:                # measured std 0.07-0.08 / 0.23-0.30 / 0.23-0.29 m; 1/e 2.1-2.4 / 4.4-4.7 / 3.3-4.6 s
    mean: [0.12, -0.11, 0.0]     # north +0.13/+0.12, east -0.12/-0.06 in both hovers and the figure-eight; down varies
    sigma: [0.10, 0.35, 0.34]
    tau_s: [3.0, 10.0, 10.0]
    smooth_s: [0.45, 0.5, 0.8]   # the estimate's 2nd differences at 8 ms: 0.12 / 0.27 / 0.16 mm (a smooth output)
  velocity_ned_m_s:              # measured std 0.09-0.10 / 0.31-0.39 / 0.13-0.15 m/s; increments 0.003 / 0.009 / 0.007 m/s;
    # error PSD, (m/s)^2/Hz, in 0.1-0.3 / 0.3-1 / 1-3 / 3-10 Hz: north 3.4e-3 4.4e-4 2.2e-5 1.8e-6,
    # east 2.6e-2 2.5e-3 1.5e-4 1.9e-5, down 1.2e-2 1.8e-3 1.4e-4 1.3e-5 (Welch, both hovers). The slow
    # lagged part carries the wander and the 0.3-3 Hz fall; the fast part the jitter (fit: within 2x per band).
    mean: [0.02, 0.0, 0.0]
    sigma: [0.113, 0.50, 0.157]
    tau_s: [3.0, 10.0, 3.5]
    smooth_s: [0.2, 0.5, 0.1]
    fast_sigma: [0.0045, 0.020, 0.0126]
    fast_tau_s: [0.06, 0.06, 0.06]
  attitude_rad:                  # measured std 0.9-1.3 / 0.3-0.6 / 1.9-2.5 deg; 1/e 2.5-3.1 / 1.6-2.9 / 3.3-4.1 s
    mean: [0.0, 0.0, 0.0]        # window means vary between flights (pitch 0 to -2.1 deg): not a fixed bias
    sigma: [0.0230, 0.0089, 0.0459]
    tau_s: [4.0, 3.0, 6.0]
    smooth_s: [0.02, 0.02, 0.3]
  gyro_noise_rad_s: 0.01         # upper bound: vehicle_angular_velocity z vs truth, 0.017 rad/s residual at best lag
