# The quadrotor of Wang et al., CCDC 2018, Table 1 (nominal parameters). SI units.
name: paper-quad
mass_kg: 2.0                       # Table 1: m
arm_length_m: 0.5                  # Table 1: l (centre to rotor)
thrust_coeff_n_per_rad2_s2: 3.16e-5   # Table 1: b
drag_coeff_n_m_per_rad2_s2: 7.32e-7   # Table 1: d
ixx_kg_m2: 6.114e-3                # Table 1: Ix
iyy_kg_m2: 6.114e-3                # Table 1: Iy
izz_kg_m2: 1.223e-2                # Table 1: Iz
rotor_inertia_kg_m2: 1.55e-5       # Table 1: Jr
gravity_m_s2: 9.81                 # standard gravity (the paper's u1 -> 19.6 N implies g ~ 9.8)
max_thrust_n: 78.48                # 4·m·g: the thrust bound used by ndo-sbc.md §6 (not in the paper)
hover_throttle: 0.25               # m·g / max_thrust_n for a linear thrust map
