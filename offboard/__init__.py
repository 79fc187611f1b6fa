"""Offboard multicopter flight control over MAVLink with the NDO-SBC law (Wang et al., CCDC 2018)."""

__version__ = "0.1.0"
