# Default airframe of the rigid-body mock (sitl_mock/multirotor.py): the quadrotor of Wang et al.,
# CCDC 2018, Table 1, as a PX4 quad-X. SI units. Values not in Table 1 are marked as assumptions.
name: quad-x
mass_kg: 2.0                          # kg; Table 1: m
arm_length_m: 0.25                    # m, centre to rotor; assumption: 500 mm wheelbase, typical of a 2 kg
                                      #   quad X (e.g. Holybro X500); Table 1's l = 0.5 m is not used here
thrust_coeff_n_per_rad2_s2: 3.16e-5   # N/(rad/s)^2; Table 1: b
drag_coeff_n_m_per_rad2_s2: 7.32e-7   # N·m/(rad/s)^2; Table 1: d
ixx_kg_m2: 6.114e-3                   # kg·m^2; Table 1: Ix
iyy_kg_m2: 6.114e-3                   # kg·m^2; Table 1: Iy
izz_kg_m2: 1.223e-2                   # kg·m^2; Table 1: Iz
rotor_inertia_kg_m2: 1.55e-5          # kg·m^2; Table 1: Jr (rotor gyroscopic term)
gravity_m_s2: 9.81                    # m/s^2; standard gravity, as paper-quad.yaml
max_thrust_n: 58.86                   # N, all four rotors at full command; assumption: thrust/weight 3
                                      #   (3·m·g), so omega_max = sqrt(58.86/(4 b)) = 682 rad/s (6.5 krpm)
hover_throttle: 0.5                   # normalized; PX4 MPC_THR_HOVER default. With m·g/max_thrust_n = 1/3
                                      #   the thrust curve T/T_max = f u^2 + (1-f) u has f = 2/3
airframe:
  motor_time_constant_s: 0.03         # s; assumption: first-order rotor-speed lag of 10-inch props (30-50 ms)
  drag_coeff_frd_n_per_m_s: [0.35, 0.35, 0.5]  # N/(m/s) along body x, y, z; assumption: rotor-drag order
                                               #   of magnitude for a 2 kg quad (1.75 N = 0.09 g at 5 m/s)
  rate_control:                       # normalized torque (1 = mixer full scale) per rad/s, PX4 mc_rate_control
    p: [0.15, 0.15, 0.1]              # MC_ROLLRATE_P, MC_PITCHRATE_P (PX4 defaults 0.15); MC_YAWRATE_P =
                                      #   0.5 x PX4 default 0.2, for damping 0.86 on this airframe (see below)
    i: [0.2, 0.2, 0.05]               # MC_ROLLRATE_I, MC_PITCHRATE_I (defaults 0.2); MC_YAWRATE_I = 0.5 x 0.1
    d: [0.003, 0.003, 0.0]            # MC_ROLLRATE_D, MC_PITCHRATE_D, MC_YAWRATE_D (PX4 defaults)
    ff: [0.0, 0.0, 0.0]               # MC_*RATE_FF (PX4 defaults)
    int_lim: [0.3, 0.3, 0.3]          # MC_RR_INT_LIM, MC_PR_INT_LIM, MC_YR_INT_LIM (PX4 defaults)
  land_detect_time_s: 1.0             # s; PX4 LNDMC_TRIG_TIME default
# Rate-loop check (linearized at hover; sitl_mock.multirotor.torque_per_unit_n_m): 1 unit of normalized
# torque is K = l·T_max·s/2 = 7.36 N·m on roll/pitch and (d/b)·T_max·s = 1.36 N·m on yaw, s = 2fh+1-f = 1.
# With a = K/J and motor lag tau: tau·s^2 + (1 + a·D)·s + a·P = 0 gives damping 0.99 (roll/pitch,
# natural frequency 78 rad/s) and 0.86 (yaw, 19 rad/s); PX4's yaw P = 0.2 would give 0.61.
