# The autopilot's own position control as a baseline (docs/daemon.md, "The autopilot's own controller"): no law of
# this project runs. The daemon streams the mission's reference (position, velocity, acceleration, yaw) as
# SET_POSITION_TARGET_LOCAL_NED (daemon.position_target.rate_hz) and PX4's OFFBOARD / ArduCopter's GUIDED fly it
# with their own cascade and parameters. The rest of controller.* (gains, model, limits) is not used, except
# controller.limits.max_tilt_rad in the reference's tilt check (daemon.limits).
variant: autopilot
