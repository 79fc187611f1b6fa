# Sliding backstepping without the disturbance observer (d_hat = 0): the robust law minus the NDO.
variant: sbc
ndo_enabled: false
