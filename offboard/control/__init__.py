"""The pure control core: no asyncio, sockets, pymavlink, files or clock reads in this package.

Every controller is a plain object stepped with ``step(t_s, state, reference)`` and returns a
:class:`~offboard.control.types.ControlOutput` carrying the command and its internal signals.

The names below are loaded on first use (PEP 562), so importing :mod:`offboard.control.types`
alone — as the mock vehicle does for its recordings — does not load the laws.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from offboard.control.config import CHANNELS, ControllerConfig
    from offboard.control.factory import make_controller, make_velocity_filter
    from offboard.control.types import ControlOutput, ControlSignals, Reference, VehicleState

__all__ = ["CHANNELS", "ControlOutput", "ControlSignals", "ControllerConfig", "Reference",
           "VehicleState", "make_controller", "make_velocity_filter"]

_HOME = {"CHANNELS": "config", "ControllerConfig": "config", "make_controller": "factory",
         "make_velocity_filter": "factory",
         "ControlOutput": "types", "ControlSignals": "types", "Reference": "types", "VehicleState": "types"}


def __getattr__(name: str) -> Any:
    module = _HOME.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f"{__name__}.{module}"), name)
