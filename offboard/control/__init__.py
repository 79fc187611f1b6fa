"""The pure control core: no asyncio, sockets, pymavlink, files or clock reads in this package.

Every controller is a plain object stepped with ``step(t_s, state, reference)`` and returns a
:class:`~offboard.control.types.ControlOutput` carrying the command and its internal signals.
"""

from offboard.control.config import CHANNELS, ControllerConfig
from offboard.control.factory import make_controller, make_velocity_filter
from offboard.control.types import ControlOutput, ControlSignals, Reference, VehicleState

__all__ = ["CHANNELS", "ControlOutput", "ControlSignals", "ControllerConfig", "Reference",
           "VehicleState", "make_controller", "make_velocity_filter"]
