# Wang et al., CCDC 2018, Section 4: hover at (5, 5, 10) m, yaw 0.1 rad, from X(0) = 0, with
# d_i = cos(0.5 t) on all six channels, the paper's gains, 30 s.
name: paper
description: "Paper Section 4: hover at (5, 5, 10) m, psi = 0.1 rad, d_i = cos(0.5 t) on all channels"
vehicle: paper-quad
sim:
  duration_s: 30.0
  plant_dt_s: 0.001
  control_dt_s: 0.001
initial:
  position_m: [0.0, 0.0, 0.0]
  velocity_m_s: [0.0, 0.0, 0.0]
  euler_rad: [0.0, 0.0, 0.0]
  euler_rate_rad_s: [0.0, 0.0, 0.0]
target:
  position_m: [5.0, 5.0, 10.0]
  yaw_rad: 0.1
disturbance:
  - {kind: cosine, channels: [all], amplitude: 1.0, omega_rad_s: 0.5}
controller:
  variant: robust
  gains:
    x:     {c: 1.0, k: 1.0, h: 2.0, gamma: 15.0, a: 10.0}
    y:     {c: 1.0, k: 1.0, h: 2.0, gamma: 15.0, a: 10.0}
    z:     {c: 3.0, k: 1.0, h: 2.0, gamma: 15.0, a: 10.0}
    roll:  {c: 1.0, k: 1.0, h: 2.0, gamma: 15.0, a: 10.0}
    pitch: {c: 1.0, k: 1.0, h: 2.0, gamma: 15.0, a: 10.0}
    yaw:   {c: 1.0, k: 1.0, h: 2.0, gamma: 15.0, a: 10.0}
