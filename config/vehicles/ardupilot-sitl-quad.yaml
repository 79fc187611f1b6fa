# ArduPilot SITL's `quad` model (ArduCopter 4.7.0-dev, `--model quad`, copter.parm): the vehicle of
# `sitl-mock --personality ardupilot`, and a controller model for flights against that SITL. SI units.
# Sources: libraries/SITL/SIM_Frame.{h,cpp} and SIM_Motor.cpp (FrameModel defaults: mass 3.0 kg,
# diagonal_size 0.35 m = each motor's distance from the centre, hoverThrOut 0.39, propExpo 0.65,
# refSpd 15.08 m/s at refAngle 45 deg, mdrag_coef 0.2, disc_area 0.385 m^2, slew_max 150/s, no
# moment_inertia: 50 % of the mass on a ring of radius diagonal_size / 2); the PARM records of the real
# SITL (../shared/sitl/ardupilot-hil-session.BIN); and a probe of the real SITL with body-rate chirps,
# steps and chatter (docs/mock-fidelity.md, "ArduPilot body-rate path"), whose identified torque per unit
# rate-loop output and damping the values below reproduce to 1-4 %.
# The SITL `quad` frame is "+" (quad_plus_motors, FRAME_TYPE 0); the mock flies a PX4-normalized X mixer
# with the same roll/pitch/yaw authority (arm_length_m, drag_coeff below).
name: ardupilot-sitl-quad
mass_kg: 3.0                          # kg; SIM_Frame FrameModel.mass
arm_length_m: 0.175                   # m; the lever that gives the mock's X mixer (+-1/sqrt 2 per motor per unit roll,
                                      #   lever l/sqrt 2, 4 motors: 2 T' l) the authority of ArduCopter's "+" mixer
                                      #   (+-0.5 on the two side motors at SIM_Motor's lever diagonal_size = 0.35 m:
                                      #   T' d): 7.0 N m per unit roll/pitch output, 305 rad/s^2 (probe: 294 pitch)
thrust_coeff_n_per_rad2_s2: 2.0e-5    # N/(rad/s)^2; only b*omega^2 matters: with max_thrust_n, omega_max = 1000 rad/s
drag_coeff_n_m_per_rad2_s2: 1.6125e-7 # N·m/(rad/s)^2; SIM_Motor's yaw torque 0.05 diagonal_size command thrust per motor,
                                      #   linearized at hover (command 0.55, 7.36 N) through ArduCopter's +-0.5 yaw mix:
                                      #   0.645 N m per unit yaw output, 14.05 rad/s^2 with izz (probe: 14.1)
ixx_kg_m2: 0.02297                    # kg·m^2; SIM_Frame default: mass 0.25 (diagonal_size / 2)^2
iyy_kg_m2: 0.02297                    # kg·m^2; as ixx
izz_kg_m2: 0.0459                     # kg·m^2; SIM_Frame default: mass 0.5 (diagonal_size / 2)^2
rotor_inertia_kg_m2: 0.0              # kg·m^2; SITL models no rotor gyroscopic moment
gravity_m_s2: 9.80665                 # m/s^2; ArduPilot GRAVITY_MSS
max_thrust_n: 80.011                  # N; m g / hover_throttle (ArduCopter linearizes thrust with MOT_THST_EXPO and
                                      #   SITL's motors apply propExpo = MOT_THST_EXPO, so thrust is linear in the input)
hover_throttle: 0.3677                # normalized; mean SET_ATTITUDE_TARGET thrust (GUID_OPTIONS 8) holding the
                                      #   recorded hovers (0.3678, 0.3676; MOT_THST_HOVER reads 0.39 with the
                                      #   battery-voltage compensation in it)
airframe:
  motor_time_constant_s: 0.003        # s; SITL's motors have no lag (a 150/s slew limit only); fitted: the 400 Hz
                                      #   loop's sample-and-hold and scheduling (the probe's last 7 deg of phase at 6 Hz)
  drag_coeff_frd_n_per_m_s: [0.724, 0.724, 0.724]  # N/(m/s); SIM_Motor's momentum drag, linear in the air speed:
                                      #   4 mdrag_coef sqrt(rho disc_area / 4) sqrt(T_hover / 4), rho 1.157 kg/m^3 at CMAC's
                                      #   584 m; SIM_Frame's areaCd drag 0.10 v^2 N on top is not modelled (0.1 N at 1 m/s)
  angular_damping_n_m_per_rad_s: [0.0444, 0.0444, 0.0887]  # N·m/(rad/s); the same momentum drag on the motors' own
                                      #   motion as the body turns (lever 0.35 m; roll/pitch: the two motors off the
                                      #   axis, yaw: all four): 1.93 1/s on each axis (probe, yaw: 1.9-2.0 1/s)
  rate_control:                       # ArduCopter AC_AttitudeControl_Multi rate PIDs as logged (normalized output)
    style: ardupilot                  # AC_PID: D on the error, target / error / derivative filters, filtered gyro
    p: [0.135, 0.135, 0.3]            # ATC_RAT_RLL_P, ATC_RAT_PIT_P, ATC_RAT_YAW_P
    i: [0.135, 0.135, 0.02]           # ATC_RAT_RLL_I, ATC_RAT_PIT_I, ATC_RAT_YAW_I
    d: [0.0036, 0.0036, 0.0]          # ATC_RAT_RLL_D, ATC_RAT_PIT_D, ATC_RAT_YAW_D
    ff: [0.0, 0.0, 0.0]               # ATC_RAT_*_FF
    int_lim: [0.5, 0.5, 0.5]          # ATC_RAT_*_IMAX
    error_cutoff_hz: [0.0, 0.0, 2.5]  # ATC_RAT_RLL_FLTE, ATC_RAT_PIT_FLTE, ATC_RAT_YAW_FLTE
    target_cutoff_hz: [20.0, 20.0, 20.0]      # ATC_RAT_*_FLTT
    derivative_cutoff_hz: [20.0, 20.0, 20.0]  # ATC_RAT_*_FLTD
    gyro_cutoff_hz: 20.0              # INS_GYRO_FILTER (2-pole); ATTITUDE reports this filtered gyro too
  land_detect_time_s: 1.0             # s; ArduCopter LAND_DETECTOR_TRIGGER_SEC
