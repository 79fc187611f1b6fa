# PX4 SIH's quadrotor, airframe 10040 sihsim_quadx (PX4 main between v1.16 and v1.17, default parameters):
# the vehicle of `sitl-mock --personality px4`, and a controller model for flights against
# `make px4_sitl sihsim_quadx`. SI units. Sources: the SIH_* and MC_* values the real SITL ran with
# (initial parameters of ../shared/sitl/px4-sih-*.ulg; = src/modules/simulation/simulator_sih/sih_params.yaml
# defaults) and SIH's model (src/modules/simulation/simulator_sih/sih.cpp, generate_force_and_torques):
# per motor T = SIH_T_MAX u (linear in the command), roll torque SIH_L_ROLL T_MAX (-u0+u1+u2-u3),
# yaw torque SIH_Q_MAX (u0+u1-u2-u3), force -SIH_KDV v, moment -SIH_KDW w, u lagged by SIH_T_TAU.
name: px4-sih-quadx
mass_kg: 1.0                          # kg; SIH_MASS
arm_length_m: 0.28284                 # m, centre to rotor; SIH_L_ROLL = SIH_L_PITCH = 0.2 m is the lever about
                                      #   each axis of rotors at 45 deg (CA_ROTOR*_PX/PY = +-1): 0.2 * sqrt(2)
thrust_coeff_n_per_rad2_s2: 4.5594e-6 # N/(rad/s)^2; SIH_T_MAX 5 N at 10000 rpm (1047.2 rad/s, SIH's esc_status
                                      #   throttle_to_rpm full scale): 5 / 1047.2^2. Only b*omega^2 matters to SIH
drag_coeff_n_m_per_rad2_s2: 9.1188e-8 # N·m/(rad/s)^2; SIH_Q_MAX / SIH_T_MAX = 0.1 / 5 = 0.02 m of torque per N of thrust
ixx_kg_m2: 0.025                      # kg·m^2; SIH_IXX (SIH_IXY = SIH_IXZ = SIH_IYZ = 0)
iyy_kg_m2: 0.025                      # kg·m^2; SIH_IYY
izz_kg_m2: 0.03                       # kg·m^2; SIH_IZZ
rotor_inertia_kg_m2: 0.0              # kg·m^2; SIH models no rotor gyroscopic moment
gravity_m_s2: 9.8084                  # m/s^2; SIH's LatLonAlt::Wgs84::gravity at SIH_LOC_LAT0 47.3977 deg (Somigliana)
max_thrust_n: 20.0                    # N; 4 x SIH_T_MAX
hover_throttle: 0.49042               # normalized; m g / max_thrust_n exactly, so the thrust curve is linear (f = 0) as
                                      #   SIH's (THR_MDL_FAC = 0: PX4 passes normalized thrust straight to the motors);
                                      #   the real SITL hovered at 0.490-0.492 (mean thrust sent, hover recordings)
airframe:
  motor_time_constant_s: 0.05         # s; SIH_T_TAU (SIH lags the command, the mock the rotor speed: the same
                                      #   first-order thrust response about hover)
  drag_coeff_frd_n_per_m_s: [1.0, 1.0, 1.0]     # N/(m/s); SIH_KDV, isotropic (SIH applies -KDV v in the world frame)
  angular_damping_n_m_per_rad_s: [0.025, 0.025, 0.025]  # N·m/(rad/s); SIH_KDW
  rate_control:                       # PX4 mc_rate_control as logged (normalized torque per rad/s etc.)
    p: [0.15, 0.15, 0.2]              # MC_ROLLRATE_P, MC_PITCHRATE_P, MC_YAWRATE_P
    i: [0.2, 0.2, 0.1]                # MC_ROLLRATE_I, MC_PITCHRATE_I, MC_YAWRATE_I
    d: [0.003, 0.003, 0.0]            # MC_ROLLRATE_D, MC_PITCHRATE_D, MC_YAWRATE_D
    ff: [0.0, 0.0, 0.0]               # MC_*RATE_FF
    int_lim: [0.3, 0.3, 0.3]          # MC_RR_INT_LIM, MC_PR_INT_LIM, MC_YR_INT_LIM
    yaw_torque_cutoff_hz: 2.0         # MC_YAW_TQ_CUTOFF: the yaw torque is low-passed at 2 Hz (why yaw rate lags)
  land_detect_time_s: 1.0             # s; LNDMC_TRIG_TIME
# Rate-loop check (linearized at hover, sitl_mock.multirotor.torque_per_unit_n_m): 1 unit of normalized roll
# torque moves each command by 1/sqrt(2) and gives l T_max / 2 = 2.83 N·m (= 4 SIH_L_ROLL SIH_T_MAX / sqrt(2)):
# 113 rad/s^2; yaw 0.02 x 20 = 0.4 N·m: 13.3 rad/s^2, damped by SIH_KDW / SIH_IZZ = 0.83 1/s.
