"""The live reference stream's link: a second MAVLink connection (``offboard run --reference URL``) on
which another program — a planner in another process or language — streams
SET_POSITION_TARGET_LOCAL_NED, flown by the law through a
:class:`~offboard.daemon.reference_stream.StreamSource`.

What goes over it:

* **in**: SET_POSITION_TARGET_LOCAL_NED (the source decides what is flown and what is refused:
  :mod:`offboard.daemon.reference_stream`), addressed to the vehicle's system id or broadcast (0), any
  component — a planner written for PX4's offboard mode addresses the autopilot, component 1, and the
  daemon stands in for it here. COMMAND_LONG MAV_CMD_NAV_LAND (21) ends the stream's flight: the
  daemon lands the vehicle (``land requested (reference link)``) and answers ACCEPTED; any other
  command is answered UNSUPPORTED (the planner does not fly the vehicle's modes: the daemon does).
* **out**: the daemon's own HEARTBEAT (1 Hz, component 191) and, once the vehicle is known, its
  HEARTBEAT, ATTITUDE, LOCAL_POSITION_NED and EXTENDED_SYS_STATE, relayed re-encoded under the
  vehicle's own system and component ids, so the planner sees the state it plans from without a
  link of its own to the autopilot (a real vehicle usually has one radio).

Every frame in is recorded in the flight's MCAP on ``/reference/in`` (the vehicle time it arrived at)
with the source's log lines as ``mission`` events; the counts (accepted, refused per reason) are in the
``reference link`` event at the end. Sans logic of its own: what a target means lives in the source.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
from typing import Any

from offboard.daemon.link import (
    MAV_AUTOPILOT_INVALID,
    MAV_COMP_ID_ONBOARD_COMPUTER,
    MAV_STATE_ACTIVE,
    MAV_TYPE_ONBOARD_CONTROLLER,
)
from offboard.daemon.outcome import Phase, Stop, StopCause
from offboard.daemon.reference_stream import MSG_SET_POSITION_TARGET_LOCAL_NED, StreamSource
from offboard.mavlink.codec import MavCodec
from offboard.mavlink.connection import MavConnection

MAV_CMD_NAV_LAND = 21
MAV_RESULT_ACCEPTED = 0
MAV_RESULT_UNSUPPORTED = 3
MSG_COMMAND_LONG = 76
#: The vehicle's messages relayed to the planner.
RELAYED = frozenset({"HEARTBEAT", "ATTITUDE", "LOCAL_POSITION_NED", "EXTENDED_SYS_STATE"})


class ReferenceLink:
    """The reference connection beside a running :class:`~offboard.daemon.daemon.OffboardDaemon`.

    ``async with ReferenceLink(url, source, daemon):`` opens it; targets are stamped with the daemon's
    vehicle time (:attr:`FlightSupervisor.now_s`) as they arrive, so the source extrapolates and times
    out on the clock the law is stepped on. It never touches the vehicle's link except to listen."""

    def __init__(self, url: str, source: StreamSource, daemon: Any, *, heartbeat_period_s: float = 1.0) -> None:
        self.url = url
        self.source = source
        self.daemon = daemon
        self.heartbeat_period_s = heartbeat_period_s
        self.conn = MavConnection(url, system_id=1, component_id=MAV_COMP_ID_ONBOARD_COMPUTER)
        self.frames_in = 0
        self.relayed = 0
        self.commands: dict[str, int] = {}
        self._relay: MavCodec | None = None
        self._tasks: list[asyncio.Task[None]] = []

    async def __aenter__(self) -> ReferenceLink:
        await self.conn.open()
        self.conn.on_message.append(self._on_message)
        self.conn.on_chunk.append(self._record_chunk)
        loop = asyncio.get_running_loop()
        self._tasks = [loop.create_task(self._heartbeat(), name="reference heartbeat"),
                       loop.create_task(self._attach(), name="reference relay")]
        return self

    async def __aexit__(self, *exc: object) -> None:
        for task in self._tasks:
            task.cancel()
        for task in self._tasks:
            with contextlib.suppress(asyncio.CancelledError):
                await task
        refused = {r.name.lower(): n for r, n in self.source.refused.items()}
        counts = {"frames_in": self.frames_in, "accepted": self.source.accepted, "relayed": self.relayed,
                  "refused": refused, "commands": self.commands}
        self.daemon.event("reference link: " + json.dumps(counts, sort_keys=True), "link")
        await self.conn.close()

    # -- in -----------------------------------------------------------------------------------
    def _now_s(self) -> float:
        return float(self.daemon.supervisor.now_s)

    def _record_chunk(self, ch: Any) -> None:
        rec = self.daemon.recorder
        if rec is not None:
            rec.inbound_frame(self._now_s(), ch.data, ch.datagram, t_mono_s=ch.rx_time_s, topic="/reference/in")

    def _on_message(self, msg: Any, chunk: Any) -> None:
        self.frames_in += 1
        msg_id = msg.get_msgId()
        if msg_id == MSG_SET_POSITION_TARGET_LOCAL_NED:
            vehicle = getattr(self.daemon, "link", None)
            self.source.our_system = vehicle.target_system if vehicle is not None else None
            self.source.offer(msg, self._now_s())
        elif msg_id == MSG_COMMAND_LONG:
            self._command(msg)

    def _command(self, msg: Any) -> None:
        cmd = int(msg.command)
        if cmd == MAV_CMD_NAV_LAND:
            self.daemon.supervisor.request(Stop(StopCause.LAND_REQUESTED, "reference link"))
            result = MAV_RESULT_ACCEPTED
        else:
            result = MAV_RESULT_UNSUPPORTED
        key = f"{cmd}:{'accepted' if result == MAV_RESULT_ACCEPTED else 'unsupported'}"
        self.commands[key] = self.commands.get(key, 0) + 1
        self.conn.send(self.conn.mav.command_ack_encode(cmd, result, 0, 0, int(msg.get_srcSystem()),
                                                        int(msg.get_srcComponent())))

    # -- out ----------------------------------------------------------------------------------
    async def _heartbeat(self) -> None:
        while True:
            self.conn.send(self.conn.mav.heartbeat_encode(MAV_TYPE_ONBOARD_CONTROLLER, MAV_AUTOPILOT_INVALID, 0, 0,
                                                          MAV_STATE_ACTIVE))
            await asyncio.sleep(self.heartbeat_period_s)

    async def _attach(self) -> None:
        """Once the daemon knows its vehicle: relay its state to the planner."""
        await self.daemon.wait_phase(Phase.STARTING)  # entered once the vehicle's HEARTBEAT is known
        link = self.daemon.link
        self._relay = MavCodec(link.target_system, link.target_component)
        link.conn.on_message.append(self._relay_message)

    def _relay_message(self, msg: Any, chunk: Any) -> None:
        if self._relay is None or msg.get_type() not in RELAYED or not self.daemon.link.from_target(msg):
            return
        self.conn.transport.send(self._relay.encode(msg))
        self.relayed += 1
