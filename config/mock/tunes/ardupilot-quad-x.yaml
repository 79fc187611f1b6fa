# ArduCopter's tune of the paper's quadrotor (config/vehicles/quad-x.yaml) in the ArduPilot mock:
# layered over config/mock/ardupilot.yaml whenever the ArduPilot personality flies `quad-x` (the demo,
# the HIL suite's scenarios), under a scenario and --set (sitl_mock/config.py).
#
# ATC_ACCEL_R/P_MAX bound how fast ArduCopter lets a body-rate target change (input_shaping_ang_vel);
# they are a tune of the airframe, which AUTOTUNE sets from its measured response. The defaults
# (110 000 cdeg/s^2 = 19 rad/s^2, what copter.parm's SITL quad logs: config/mock/ardupilot.yaml) suit
# that 3 kg frame; the paper's quadrotor has 7.36 N m / 6.11e-3 kg m^2 = 1 204 rad/s^2 per unit of
# roll/pitch output, 60 times more and beyond the parameters' 180 000 cdeg/s^2 range. With the
# defaults the target rate lags the law's rate reversals (3.84 rad/s takes 0.2 s) and the airframe
# overshoots a 30 deg tilt command to 43.5 deg (measured: docs/harness.md). 0 is ArduCopter's
# "no limit" (the body-rate command is the target, as PX4 takes it). Yaw keeps its default.
ardupilot:
  params:
    ATC_ACCEL_R_MAX: 0.0
    ATC_ACCEL_P_MAX: 0.0
