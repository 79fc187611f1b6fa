"""Offboard multicopter flight control over MAVLink with the NDO-SBC law (Wang et al., CCDC 2018)."""

from __future__ import annotations

from typing import Any

__version__ = "0.1.0"

#: Public names loaded on first use (``offboard.Trajectory``), so ``import offboard`` stays light.
_LAZY = dict.fromkeys(("Trajectory", "Limits", "TrajectorySource", "TrajectoryError"), "offboard.trajectory")
#: The Python API (docs/api.md): ``async with offboard.connect(url) as vehicle``.
_LAZY |= dict.fromkeys(("connect", "Vehicle", "Telemetry", "LegResult", "Stage", "OffboardError", "PhaseError",
                        "FlightEnded", "CommandInterrupted", "NotArrived", "ConnectionFailed"), "offboard.api")


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'offboard' has no attribute {name!r}")
    import importlib

    return getattr(importlib.import_module(module), name)


def __dir__() -> list[str]:
    return sorted([*globals(), *_LAZY])
