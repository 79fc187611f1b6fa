# The default NDO-SBC: every departure from the paper is a key in defaults.yaml (see README,
# "Control law choices"). Nothing to override here.
variant: robust
