"""Package list for setuptools; everything else is in pyproject.toml.

``config/`` (the YAML defaults, at the repository root) is installed as the package
``offboard._config`` (``[tool.setuptools.package-dir]`` in pyproject.toml) and found through the
import system (:data:`offboard.conf.CONFIG_DIR`), in an editable install and a wheel alike.
pyproject.toml's ``packages.find`` cannot add a package whose folder has another name, hence the
list here: every package under ``offboard/`` and ``sitl_mock/`` as ``packages.find`` finds them
(namespace packages included, its default in pyproject.toml), plus that one.
"""

from setuptools import find_namespace_packages, setup

setup(packages=[*find_namespace_packages(include=["offboard*", "sitl_mock*"]), "offboard._config"])
