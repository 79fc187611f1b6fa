# PX4 personality (default). Sources: src/modules/mavlink/mavlink_main.cpp (MAVLINK_MODE_ONBOARD
# stream rates), src/modules/commander/commander_params.c and mc_pos_control params (defaults),
# ROMFS/px4fmu_common/init.d-posix/px4-rc.mavlink (the SITL offboard link 14580 -> 14540).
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
  params:
    COM_OF_LOSS_T: 1.0           # s
    COM_OBL_RC_ACT: 0            # 0 Position, 1 Altitude, 2 Stabilized, 3 Return, 4 Land, 5 Hold, 6 Terminate, 7 Disarm
    MPC_THR_HOVER: 0.5
    COM_DISARM_PRFLT: 10.0       # s
    COM_DISARM_LAND: 2.0         # s
    MPC_LAND_SPEED: 0.7          # m/s
    MPC_TKO_SPEED: 1.5           # m/s
    MIS_TAKEOFF_ALT: 2.5         # m
    RTL_RETURN_ALT: 30.0         # m (PX4 default 60; lower keeps RTL tests short)
  posctl_no_rc_descent_m_s: 0.5  # observed on PX4 SITL: POSCTL failsafe without RC sinks ~0.5 m/s
  flight_sw_version: [1, 16, 0]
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
