"""The Python API, in the spirit of MAVSDK-Python (docs/api.md)::

    async with offboard.connect("udpin://0.0.0.0:14540") as vehicle:
        await vehicle.takeoff(altitude_m=2.5)
        await vehicle.goto(north_m=5, east_m=0, down_m=-3, yaw_deg=90, speed_m_s=2)
        await vehicle.follow(Trajectory.from_csv("path.csv", yaw="velocity"))
        await vehicle.land()

Modules: :mod:`~offboard.api.connect` (the URL, the settings), :mod:`~offboard.api.vehicle` (the commands,
the block), :mod:`~offboard.api.commands` (the reference source the daemon flies), :mod:`~offboard.api.telemetry`,
:mod:`~offboard.api.errors`, :mod:`~offboard.api.config`, :mod:`~offboard.api.mock` (``mock:`` URLs).
"""

from offboard.api.commands import LegResult
from offboard.api.connect import connect
from offboard.api.errors import (
    CommandInterrupted,
    ConnectionFailed,
    FlightEnded,
    NotArrived,
    OffboardError,
    PhaseError,
    Stage,
)
from offboard.api.telemetry import Telemetry
from offboard.api.vehicle import Vehicle

__all__ = ["CommandInterrupted", "ConnectionFailed", "FlightEnded", "LegResult", "NotArrived", "OffboardError",
           "PhaseError", "Stage", "Telemetry", "Vehicle", "connect"]
