"""The YAML defaults, installed as the package ``offboard._config`` (pyproject.toml, setup.py) so
that :data:`offboard.conf.CONFIG_DIR` finds them through the import system in every install."""
