# Cascaded PID baseline (PX4-style), gains under `pid:` in defaults.yaml; limits as robust.
variant: pid
