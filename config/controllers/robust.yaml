# The default NDO-SBC: every departure from the paper is a key in defaults.yaml (see
# docs/control-law.md). Nothing to override here.
variant: robust
