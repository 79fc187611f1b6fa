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
