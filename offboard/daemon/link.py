"""The daemon's view of one vehicle over a :class:`~offboard.mavlink.connection.MavConnection`.

* The target is the first autopilot (compid 1, autopilot ≠ INVALID) heard on the link, or the
  ``sysid`` given; messages from every other system are ignored and counted.
* Our own HEARTBEAT goes out at 1 Hz as MAV_TYPE_ONBOARD_CONTROLLER (18), MAV_AUTOPILOT_INVALID.
* Commands (COMMAND_LONG) wait for the matching COMMAND_ACK, retrying like MAVSDK (0.5 s × 4
  sends); IN_PROGRESS extends the wait. A command that is never answered raises
  :class:`CommandTimeout`; the result code is returned otherwise (the caller decides).
* Those timeouts count on :attr:`VehicleLink.clock`: the wall clock, or — the daemon in lockstep —
  the vehicle's clock, so a retry comes after the same simulated time in every run and a lockstep
  flight over a lossy link repeats exactly; a wall-clock guard (``wall_guard_s``) still ends a wait
  whose simulated time stopped (the vehicle is gone).
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import struct
from dataclasses import dataclass, field
from typing import Any

from offboard.clock import WallClock
from offboard.mavlink.codec import mavlink
from offboard.mavlink.connection import MavConnection, Subscription

MAV_TYPE_ONBOARD_CONTROLLER = 18
MAV_TYPE_GCS = 6
MAV_AUTOPILOT_INVALID = 8
MAV_COMP_ID_AUTOPILOT1 = 1
MAV_COMP_ID_ONBOARD_COMPUTER = 191
MAV_STATE_ACTIVE = 4

RESULT_NAMES = {0: "ACCEPTED", 1: "TEMPORARILY_REJECTED", 2: "DENIED", 3: "UNSUPPORTED", 4: "FAILED",
                5: "IN_PROGRESS", 6: "CANCELLED"}


class CommandTimeout(TimeoutError):
    """No COMMAND_ACK arrived for a command after all retries."""


class NoVehicle(TimeoutError):
    """No autopilot heartbeat was heard on the link in time."""


@dataclass
class LinkStats:
    other_system: int = 0
    commands: collections.Counter[str] = field(default_factory=collections.Counter)
    heartbeats_sent: int = 0


class VehicleLink:
    def __init__(self, conn: MavConnection, sysid: int | None = None) -> None:
        self.conn = conn
        self.target_system = sysid
        self.target_component = MAV_COMP_ID_AUTOPILOT1
        self.autopilot_field: int | None = None
        self.stats = LinkStats()
        self.statustext: collections.deque[tuple[int, str]] = collections.deque(maxlen=200)
        self._hb_task: asyncio.Task[None] | None = None
        #: What command / parameter timeouts count on (module docstring).
        self.clock: Any = WallClock()
        #: With another clock than the wall's: the longest wall-clock wait for one answer, s.
        self.wall_guard_s = 10.0
        self.vehicle_peer: object = None

    async def next_on_clock(self, sub: Subscription, timeout_s: float) -> Any:
        """The next message of *sub* within *timeout_s* of :attr:`clock`; TimeoutError otherwise."""
        if isinstance(self.clock, WallClock):
            return await sub.get(timeout_s)
        getter = asyncio.ensure_future(sub.get(max(self.wall_guard_s, timeout_s)))
        sleeper = asyncio.ensure_future(self.clock.sleep_until(self.clock.now() + timeout_s))
        try:
            await asyncio.wait({getter, sleeper}, return_when=asyncio.FIRST_COMPLETED)
        finally:
            for task in (getter, sleeper):
                if not task.done():
                    task.cancel()
                    with contextlib.suppress(asyncio.CancelledError):
                        await task
        if getter.cancelled():
            raise TimeoutError
        return getter.result()  # or its TimeoutError (the wall guard) / ConnectionError

    # -- target -------------------------------------------------------------------------------
    def from_target(self, msg: Any) -> bool:
        """True if *msg* comes from the target vehicle (counting the others)."""
        if self.target_system is None or msg.get_srcSystem() == self.target_system:
            return True
        self.stats.other_system += 1
        return False

    async def wait_for_vehicle(self, timeout_s: float) -> Any:
        """Wait for the target's autopilot HEARTBEAT; returns it. :class:`NoVehicle` on timeout."""

        def is_autopilot(m: Any) -> bool:
            if m.get_srcComponent() != MAV_COMP_ID_AUTOPILOT1 or m.autopilot == MAV_AUTOPILOT_INVALID:
                return False
            if m.type == MAV_TYPE_GCS:
                return False
            if self.target_system is not None and m.get_srcSystem() != self.target_system:
                return False
            if not first_peer:  # the first HEARTBEAT taken is the one returned: its sender
                chunk = self.conn.current_chunk
                first_peer.append(chunk.peer if chunk is not None and chunk.datagram else None)
            return True

        first_peer: list[object] = []
        try:
            hb = await self.conn.wait_for({"HEARTBEAT"}, is_autopilot, timeout_s)
        except TimeoutError:
            raise NoVehicle(f"no autopilot HEARTBEAT on {self.conn.endpoint} within {timeout_s:g} s "
                            "(is the vehicle running, and is this the right URL and port?)") from None
        self.target_system = hb.get_srcSystem()
        self.autopilot_field = int(hb.autopilot)
        #: The UDP address the vehicle's HEARTBEAT came from (None on a byte stream).
        self.vehicle_peer = first_peer[0] if first_peer else None
        return hb

    # -- our heartbeat ------------------------------------------------------------------------
    def send_heartbeat(self) -> None:
        self.conn.send(self.conn.mav.heartbeat_encode(MAV_TYPE_ONBOARD_CONTROLLER, MAV_AUTOPILOT_INVALID, 0, 0,
                                                      MAV_STATE_ACTIVE))
        self.stats.heartbeats_sent += 1

    def start_heartbeat(self, clock: Any, period_s: float = 1.0) -> None:
        async def beat() -> None:
            while True:
                self.send_heartbeat()
                await clock.sleep(period_s)

        self._hb_task = asyncio.get_running_loop().create_task(beat(), name="heartbeat")

    async def stop(self) -> None:
        if self._hb_task is not None:
            self._hb_task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._hb_task

    # -- commands -----------------------------------------------------------------------------
    async def command(self, command: int, *params: float, timeout_s: float = 0.5, retries: int = 3) -> int:
        """Send COMMAND_LONG and return the ACK's result (MAV_RESULT); CommandTimeout if none."""
        p = [float(x) for x in params] + [0.0] * (7 - len(params))
        name = mavlink.enums["MAV_CMD"][command].name if command in mavlink.enums["MAV_CMD"] else str(command)

        def is_ack(m: Any) -> bool:
            return m.command == command and m.get_srcSystem() == self.target_system

        with self.conn.subscribe({"COMMAND_ACK"}, is_ack, maxsize=16) as acks:
            for attempt in range(retries + 1):
                self.conn.send(self.conn.mav.command_long_encode(self.target_system or 0, self.target_component,
                                                                 command, attempt, *p))
                deadline = self.clock.now() + timeout_s
                while True:
                    remaining = deadline - self.clock.now()
                    if remaining <= 0:
                        break
                    try:
                        ack = await self.next_on_clock(acks, remaining)
                    except TimeoutError:
                        break
                    if ack.result == 5:  # IN_PROGRESS: keep waiting for the final result
                        deadline = self.clock.now() + timeout_s * (retries + 1)
                        continue
                    self.stats.commands[f"{name}:{RESULT_NAMES.get(ack.result, ack.result)}"] += 1
                    return int(ack.result)
        self.stats.commands[f"{name}:TIMEOUT"] += 1
        raise CommandTimeout(f"{name}: no COMMAND_ACK from system {self.target_system} after {retries + 1} tries")

    async def set_message_interval(self, msg_id: int, rate_hz: float) -> int:
        interval = -1.0 if rate_hz <= 0 else 1e6 / rate_hz
        return await self.command(511, float(msg_id), interval)

    # -- parameters ---------------------------------------------------------------------------
    async def param_set(self, name: str, value: float, param_type: int, timeout_s: float = 1.0,
                        retries: int = 3) -> float:
        """PARAM_SET and wait for the PARAM_VALUE echo; returns the value read back."""
        encoded = _encode_param(value, param_type, self.autopilot_field)

        def is_value(m: Any) -> bool:
            return m.get_srcSystem() == self.target_system and _param_id(m.param_id) == name

        with self.conn.subscribe({"PARAM_VALUE"}, is_value, maxsize=8) as values:
            for _ in range(retries + 1):
                self.conn.send(self.conn.mav.param_set_encode(self.target_system or 0, self.target_component,
                                                              name.encode(), encoded, param_type))
                with contextlib.suppress(TimeoutError):
                    m = await self.next_on_clock(values, timeout_s)
                    return _decode_param(m.param_value, m.param_type, self.autopilot_field)
        raise CommandTimeout(f"PARAM_SET {name}: no PARAM_VALUE echo")

    async def param_get(self, name: str, timeout_s: float = 1.0, retries: int = 3) -> float:
        return (await self.param_read(name, timeout_s, retries))[0]

    async def param_read(self, name: str, timeout_s: float = 1.0, retries: int = 3) -> tuple[float, int]:
        """PARAM_REQUEST_READ by name: (value, MAV_PARAM_TYPE) from the PARAM_VALUE; CommandTimeout if none."""
        def is_value(m: Any) -> bool:
            return m.get_srcSystem() == self.target_system and _param_id(m.param_id) == name

        with self.conn.subscribe({"PARAM_VALUE"}, is_value, maxsize=8) as values:
            for _ in range(retries + 1):
                self.conn.send(self.conn.mav.param_request_read_encode(self.target_system or 0,
                                                                       self.target_component, name.encode(), -1))
                with contextlib.suppress(TimeoutError):
                    m = await self.next_on_clock(values, timeout_s)
                    return _decode_param(m.param_value, m.param_type, self.autopilot_field), int(m.param_type)
        raise CommandTimeout(f"PARAM_REQUEST_READ {name}: no PARAM_VALUE")


MAV_PARAM_TYPE_INT32 = 6
MAV_PARAM_TYPE_REAL32 = 9
_INT_TYPES = {1, 2, 3, 4, 5, 6}


def _param_id(raw: Any) -> str:
    text = raw.decode("ascii", "replace") if isinstance(raw, bytes) else str(raw)
    return text.split("\x00", 1)[0]


def _encode_param(value: float, param_type: int, autopilot: int | None) -> float:
    """PX4 carries integers bytewise in the float; ArduPilot converts the value (notes §3)."""
    if param_type in _INT_TYPES and autopilot != 3:
        return float(struct.unpack("<f", struct.pack("<i", int(value)))[0])
    return float(value)


def _decode_param(raw: float, param_type: int, autopilot: int | None) -> float:
    if param_type in _INT_TYPES and autopilot != 3:
        return float(struct.unpack("<i", struct.pack("<f", raw))[0])
    return float(raw)
