# ArduPilot SITL's `quad` model (ArduCopter 4.7.0-dev, `--model quad`, copter.parm): the vehicle of
# `sitl-mock --personality ardupilot`, and a controller model for flights against that SITL. SI units.
# Sources: libraries/SITL/SIM_Frame.{h,cpp} FrameModel defaults (mass 3.0 kg, diagonal_size 0.35 m,
# hoverThrOut 0.39, propExpo 0.65 = MOT_THST_EXPO, refSpd 15.08 m/s at refAngle 45 deg); the PARM and
# CTUN records of the real SITL (../shared/sitl/ardupilot-hil-session.BIN); the recorded flights
# (../shared/sitl/ardupilot-*.mcap) for what the sources leave open (marked "fitted", see docs/mock-fidelity.md).
# The SITL `quad` frame is "+" (quad_plus_motors, FRAME_TYPE 0); the mock flies a PX4-normalized X mixer
# with the same roll/pitch authority (arm_length_m below).
name: ardupilot-sitl-quad
mass_kg: 3.0                          # kg; SIM_Frame FrameModel.mass
arm_length_m: 0.0875                  # m; the lever that gives the mock's X mixer (+-1/sqrt 2 per motor per unit roll,
                                      #   lever l/sqrt 2, 4 motors: 2 T' l) the authority of ArduCopter's "+" mixer
                                      #   (+-0.5 on the two side motors, lever d = diagonal_size / 2 = 0.175 m: T' d)
thrust_coeff_n_per_rad2_s2: 2.0e-5    # N/(rad/s)^2; only b*omega^2 matters: with max_thrust_n, omega_max = 1000 rad/s
drag_coeff_n_m_per_rad2_s2: 1.7e-7    # N·m/(rad/s)^2; fitted: yaw-rate response of the recorded figure-eights
ixx_kg_m2: 0.033                      # kg·m^2; fitted: roll/pitch-rate response of the recorded figure-eights
iyy_kg_m2: 0.033                      # kg·m^2; as ixx (symmetric frame)
izz_kg_m2: 0.06                       # kg·m^2; fitted with drag_coeff (only their ratio matters to the yaw loop)
rotor_inertia_kg_m2: 0.0              # kg·m^2; SITL models no rotor gyroscopic moment
gravity_m_s2: 9.80665                 # m/s^2; ArduPilot GRAVITY_MSS
max_thrust_n: 80.011                  # N; m g / hover_throttle (ArduCopter linearizes thrust with MOT_THST_EXPO and
                                      #   SITL's motors apply propExpo = MOT_THST_EXPO, so thrust is linear in the input)
hover_throttle: 0.3677                # normalized; mean SET_ATTITUDE_TARGET thrust (GUID_OPTIONS 8) holding the
                                      #   recorded hovers (0.3678, 0.3676; MOT_THST_HOVER reads 0.39 with the
                                      #   battery-voltage compensation in it)
airframe:
  motor_time_constant_s: 0.02         # s; fitted (SITL limits the motor slew, SIM_Frame slew_max)
  drag_coeff_frd_n_per_m_s: [0.26, 0.26, 0.26]  # N/(m/s); SITL's areaCd drag m g (v / refSpd)^2 (refSpd 15.08 m/s at 45 deg)
                                                #   linearized at 2 m/s: m g 2 / 15.08^2
  angular_damping_n_m_per_rad_s: [0.0, 0.0, 0.0]  # N·m/(rad/s); none modelled
  rate_control:                       # ArduCopter AC_AttitudeControl_Multi rate PIDs as logged (normalized output)
    p: [0.135, 0.135, 0.3]            # ATC_RAT_RLL_P, ATC_RAT_PIT_P, ATC_RAT_YAW_P
    i: [0.135, 0.135, 0.02]           # ATC_RAT_RLL_I, ATC_RAT_PIT_I, ATC_RAT_YAW_I
    d: [0.0036, 0.0036, 0.0]          # ATC_RAT_RLL_D, ATC_RAT_PIT_D, ATC_RAT_YAW_D
    ff: [0.0, 0.0, 0.0]               # ATC_RAT_*_FF
    int_lim: [0.5, 0.5, 0.5]          # ATC_RAT_*_IMAX
    error_cutoff_hz: [0.0, 0.0, 2.5]  # ATC_RAT_RLL_FLTE, ATC_RAT_PIT_FLTE, ATC_RAT_YAW_FLTE
  land_detect_time_s: 1.0             # s; ArduCopter LAND_DETECTOR_TRIGGER_SEC
