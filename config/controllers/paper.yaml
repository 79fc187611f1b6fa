# The paper's law exactly (for reproduction and study): sign(s), delta_hat_dot = gamma |s|
# unbounded, no limits and step references. The command filter stays: the paper needs phi_d,
# theta_d derivatives and does not say how to get them.
variant: paper
switching: sign
adaptation:
  dead_zone: 0.0
  leakage: 0.0
  delta_max: null
  freeze_on_saturation: false
  initial: 0.0
prefilter:
  enabled: false
limits:
  enabled: false
