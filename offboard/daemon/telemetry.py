"""MAVSDK-style telemetry: async iterators over one vehicle's MAVLink stream.

    async with MavConnection("udpin:0.0.0.0:14540", 1, 191) as conn:
        tel = Telemetry(conn, target_system=1)
        async for pos in tel.position_velocity_ned():
            print(pos.north_m, pos.down_m)

Units and frames are in the field names, as in MAVSDK-Python (`north_m`, `roll_deg`); ``states``
gives the law's own :class:`~offboard.control.types.VehicleState` (ENU/FLU) with its vehicle time.
Each iterator owns a bounded subscription that is closed in ``finally`` when the generator ends —
after a ``break`` asyncio finalizes it on its next loop iterations (wrap it in
``contextlib.aclosing`` to close at once) — so an abandoned iterator never keeps buffering.
"""

from __future__ import annotations

import math
from collections.abc import AsyncIterator
from dataclasses import dataclass
from typing import Any

from offboard.control.types import VehicleState
from offboard.daemon.autopilot import MAV_MODE_FLAG_SAFETY_ARMED, AutopilotKind, kind_from_heartbeat, mode_name
from offboard.daemon.state import StateAssembler
from offboard.mavlink.connection import MavConnection


@dataclass(frozen=True, slots=True)
class PositionVelocityNed:
    time_s: float
    north_m: float
    east_m: float
    down_m: float
    north_m_s: float
    east_m_s: float
    down_m_s: float


@dataclass(frozen=True, slots=True)
class EulerAngle:
    """FRD body in NED, degrees (MAVSDK's ``EulerAngle``)."""

    time_s: float
    roll_deg: float
    pitch_deg: float
    yaw_deg: float


@dataclass(frozen=True, slots=True)
class TimedState:
    time_s: float
    state: VehicleState


class Telemetry:
    def __init__(self, conn: MavConnection, target_system: int | None = None,
                 kind: AutopilotKind | None = None) -> None:
        self.conn = conn
        self.target_system = target_system
        self.kind = kind

    def _ours(self, m: Any) -> bool:
        return self.target_system is None or m.get_srcSystem() == self.target_system

    async def _messages(self, types: set[str], maxsize: int = 64) -> AsyncIterator[Any]:
        sub = self.conn.subscribe(types, self._ours, maxsize=maxsize)
        try:
            async for m in sub:
                yield m
        finally:
            sub.close()

    async def position_velocity_ned(self) -> AsyncIterator[PositionVelocityNed]:
        async for m in self._messages({"LOCAL_POSITION_NED"}):
            if all(math.isfinite(v) for v in (m.x, m.y, m.z, m.vx, m.vy, m.vz)):
                yield PositionVelocityNed(m.time_boot_ms * 1e-3, m.x, m.y, m.z, m.vx, m.vy, m.vz)

    async def attitude_euler(self) -> AsyncIterator[EulerAngle]:
        async for m in self._messages({"ATTITUDE"}):
            if all(math.isfinite(v) for v in (m.roll, m.pitch, m.yaw)):
                yield EulerAngle(m.time_boot_ms * 1e-3, math.degrees(m.roll), math.degrees(m.pitch),
                                 math.degrees(m.yaw))

    async def _heartbeats(self) -> AsyncIterator[Any]:
        async for m in self._messages({"HEARTBEAT"}, maxsize=8):
            if m.get_srcComponent() == 1:
                yield m

    async def flight_mode(self) -> AsyncIterator[str]:
        """The mode name on every change (the first HEARTBEAT included)."""
        last = None
        async for m in self._heartbeats():
            kind = self.kind or kind_from_heartbeat(int(m.autopilot)) or "px4"
            mode = mode_name(kind, int(m.custom_mode))
            if mode != last:
                last = mode
                yield mode

    async def armed(self) -> AsyncIterator[bool]:
        last = None
        async for m in self._heartbeats():
            armed = bool(m.base_mode & MAV_MODE_FLAG_SAFETY_ARMED)
            if armed != last:
                last = armed
                yield armed

    async def states(self) -> AsyncIterator[TimedState]:
        """The law's ENU/FLU state each time attitude or position updates (once both are known).
        HEARTBEAT and SYSTEM_TIME go to the assembler too: they corroborate a reboot (a new time
        base is adopted only then, offboard/daemon/state.py)."""
        asm = StateAssembler(self.kind or "px4")
        async for m in self._messages({"ATTITUDE", "ATTITUDE_QUATERNION", "LOCAL_POSITION_NED", "ODOMETRY",
                                       "HEARTBEAT", "SYSTEM_TIME"}):
            if asm.update(m, 0.0) in ("attitude", "position"):
                st = asm.state()
                if st is not None:
                    yield TimedState(asm.state_time_s, st)
