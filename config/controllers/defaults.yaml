# Every controller key with its default value: the `robust` NDO-SBC. Variant files
# (robust.yaml, paper.yaml, sbc.yaml, pid.yaml) override a few of these; scenarios and --set
# override on top. Units: gains c, k, h in 1/s; a (observer) in 1/s; boundary_width in the unit of
# s = k e1 + e2 (m/s on x, y, z; rad/s on roll, pitch, yaw).
variant: robust
ndo_enabled: true
switching: tanh                  # robust: boundary layer instead of the paper's sign()
gains:
  # The paper's gains (Section 4): c = 1 (3 on z), k = 1, h = 2, gamma = 15, a = 10.
  x:     {c: 1.0, k: 1.0, h: 2.0, gamma: 15.0, a: 10.0, boundary_width: 0.05}
  y:     {c: 1.0, k: 1.0, h: 2.0, gamma: 15.0, a: 10.0, boundary_width: 0.05}
  z:     {c: 3.0, k: 1.0, h: 2.0, gamma: 15.0, a: 10.0, boundary_width: 0.05}
  roll:  {c: 1.0, k: 1.0, h: 2.0, gamma: 15.0, a: 10.0, boundary_width: 0.05}
  pitch: {c: 1.0, k: 1.0, h: 2.0, gamma: 15.0, a: 10.0, boundary_width: 0.05}
  yaw:   {c: 1.0, k: 1.0, h: 2.0, gamma: 15.0, a: 10.0, boundary_width: 0.05}
adaptation:
  dead_zone: 0.01               # no adaptation while |s| < dead_zone (unit of s)
  leakage: 0.0                  # sigma-modification; 0 = off
  delta_max: 2.0                # projection onto [0, delta_max]; null = unbounded (paper)
  freeze_on_saturation: true    # hold delta_hat while the channel's input saturates
  initial: 0.0
command_filter:                 # phi_d, theta_d -> value, rate, acceleration (paper silent)
  enabled: true
  omega_n_rad_s: 40.0
prefilter:                      # step references -> r, r_dot, r_ddot (ndo-sbc.md §6.7)
  enabled: true
  omega_n_rad_s: 1.5
velocity_filter:                # daemon/replay: the law's velocity made consistent with the estimated
  enabled: false                #   position (offboard/control/velocity_filter.py); the paper plant is exact
  omega_rad_s: 2.0              #   crossover: below it the velocity is the position's derivative
drag:                           # rate-output mode: f = -D v in the x, y channels (offboard/control/drag.py)
  enabled: false                #   the paper's model has none
  initial_1_s: null             #   null: the controller model's airframe drag / mass
  adaptive: true                #   learn D from the observer's residual while moving
  gain_s_m2: 0.2                #   gamma: ~5 s to converge at 1 m/s
  min_speed_m_s: 0.3            #   hold D below this horizontal speed (nothing to learn in hover)
  max_1_s: 2.0                  #   projection onto [0, max]
xy_thrust_from_observer: false  # x, y use the thrust the z observer says acts (u1/m + d_z/cos tilt); the paper
                                #   plant's thrust is exact and its z disturbance is a disturbance, not thrust
limits:
  enabled: true
  min_thrust_n: 0.0
  max_thrust_n: null            # null: the vehicle's max_thrust_n
  max_tilt_rad: 0.5236          # 30 deg (PX4 MPC_TILTMAX_AIR is 45 deg; the paper's check is 35 deg)
  max_roll_rate_rad_s: 3.84     # PX4 MC_ROLLRATE_MAX 220 deg/s
  max_pitch_rate_rad_s: 3.84    # PX4 MC_PITCHRATE_MAX 220 deg/s
  max_yaw_rate_rad_s: 3.49      # PX4 MC_YAWRATE_MAX 200 deg/s
  max_u_roll_pitch_n: null      # null: one rotor's full thrust, max_thrust_n / 4
  max_u_yaw_n_m: null           # null: d/b * max_thrust_n / 2
thrust_model: hover             # normalized = hover_throttle * u1 / (m g), as PX4 does (or max | curve)
thrust_lag_s: 0.0               # rate-output mode: motor lag the z observer assumes (0 = none)
pid:
  # PX4 defaults (mc_pos_control, mc_att_control params) for the outer loops; the rate loop in physical units (rad/s^2 per rad/s).
  pos_p_xy: 0.95                # MPC_XY_P
  pos_p_z: 1.0                  # MPC_Z_P
  vel_p_xy: 1.8                 # MPC_XY_VEL_P_ACC
  vel_i_xy: 0.4                 # MPC_XY_VEL_I_ACC
  vel_d_xy: 0.2                 # MPC_XY_VEL_D_ACC
  vel_p_z: 4.0                  # MPC_Z_VEL_P_ACC
  vel_i_z: 2.0                  # MPC_Z_VEL_I_ACC
  vel_d_z: 0.0                  # MPC_Z_VEL_D_ACC
  max_vel_xy_m_s: 12.0          # MPC_XY_VEL_MAX
  max_vel_up_m_s: 3.0           # MPC_Z_VEL_MAX_UP
  max_vel_down_m_s: 1.5         # MPC_Z_VEL_MAX_DN
  max_int_acc_m_s2: 5.0
  att_p_roll_pitch: 6.5         # MC_ROLL_P, MC_PITCH_P
  att_p_yaw: 2.8                # MC_YAW_P
  rate_p_roll_pitch: 25.0       # rate-loop bandwidth ~25 rad/s, well above the attitude loop
  rate_i_roll_pitch: 10.0
  rate_d_roll_pitch: 0.0
  rate_p_yaw: 12.0
  rate_i_yaw: 5.0
  max_rate_int_rad_s2: 10.0
