"""Helpers for tests (and the daemon's closed-loop tests) that drive a :class:`MockVehicle`.

* :func:`free_port` — a port number the OS just handed out (MAVSDK does not fail on port clashes, so
  never use fixed ports in tests);
* :func:`mock_config` — the mock's configuration on free ports, with ``--set`` style overrides;
* :class:`Gcs` — a minimal ground station on :class:`~offboard.mavlink.connection.MavConnection`:
  commands with their COMMAND_ACK, setpoints, parameters, and a setpoint stream paced in the
  vehicle's *simulated* time.
"""

from __future__ import annotations

import asyncio
import contextlib
import socket
from collections.abc import Sequence
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from offboard.mavlink.connection import MavConnection
from sitl_mock.config import MockConfig, load_mock_config

GCS_SYSID, GCS_COMPID = 245, 190  #: MAVSDK's ground-station ids


def free_port(kind: int = socket.SOCK_DGRAM) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def mock_config(personality: str = "px4", sets: Sequence[str] = (), speedup: float = 1e9,
                udp: bool = True, tcp: bool = False) -> tuple[MockConfig, int, int]:
    """(config, vehicle port, client port) with UDP (and/or TCP) on fresh ports.

    UDP: the vehicle listens on the first port and sends to the second (PX4 style). TCP: the
    vehicle serves on the first port (the second is unused).
    """
    p_vehicle = free_port(socket.SOCK_STREAM if tcp and not udp else socket.SOCK_DGRAM)
    p_client = free_port()
    link: dict[str, Any] = {"udp_listen": None, "udp_send": None, "tcp": None}
    if udp:
        link["udp_listen"] = f"127.0.0.1:{p_vehicle}"
        link["udp_send"] = f"127.0.0.1:{p_client}"
    if tcp:
        link["tcp"] = f"127.0.0.1:{p_vehicle if not udp else free_port(socket.SOCK_STREAM)}"
    cfg = load_mock_config(personality, sets=sets,
                           overrides=[({"link": link, "time": {"speedup": speedup}}, "mock_config()")])
    return cfg, p_vehicle, p_client


class Gcs:
    """A ground station: ``async with Gcs("udpin:127.0.0.1:P", remote=("127.0.0.1", Q)) as gcs``."""

    def __init__(self, url: str, remote: tuple[str, int] | None = None, sysid: int = GCS_SYSID,
                 compid: int = GCS_COMPID) -> None:
        self.conn = MavConnection(url, sysid, compid, remotes=[remote] if remote else [])
        self.mav = self.conn.mav
        self.target = (1, 1)
        self._stream: asyncio.Task[None] | None = None

    async def __aenter__(self) -> Gcs:
        await self.conn.open()
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.stop_stream()
        await self.conn.close()

    def send(self, msg: Any) -> None:
        self.conn.send(msg)

    async def recv(self, kind: str, timeout_s: float = 5.0, predicate: Any = None) -> Any:
        return await self.conn.wait_for({kind}, predicate, timeout_s)

    async def command(self, command: int, *params: float, target: tuple[int, int] | None = None,
                      timeout_s: float = 3.0, is_int: bool = False) -> Any:
        """Send COMMAND_LONG (or COMMAND_INT) and return the matching COMMAND_ACK."""
        p = [*params, *([0.0] * (7 - len(params)))]
        ts, tc = target or self.target
        with self.conn.subscribe({"COMMAND_ACK"}, lambda m: m.command == command) as sub:
            if is_int:
                self.send(self.mav.command_int_encode(ts, tc, 0, command, 0, 0, p[0], p[1], p[2], p[3],
                                                      int(p[4]), int(p[5]), p[6]))
            else:
                self.send(self.mav.command_long_encode(ts, tc, command, 0, *p))
            return await sub.get(timeout_s)

    async def arm(self, force: bool = False) -> int:
        ack = await self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0, 2989.0 if force else 0.0)
        return int(ack.result)

    async def disarm(self, force: bool = False) -> int:
        ack = await self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0.0, 21196.0 if force else 0.0)
        return int(ack.result)

    async def set_mode(self, main: int, sub: int = 0, base: int = 1) -> int:
        """DO_SET_MODE: PX4 (main, sub) custom mode, or an ArduPilot mode number as *main*."""
        ack = await self.command(mavlink.MAV_CMD_DO_SET_MODE, float(base), float(main), float(sub))
        return int(ack.result)

    def attitude_rates(self, rates_frd: tuple[float, float, float], thrust: float, type_mask: int = 128,
                       q: Sequence[float] = (1.0, 0.0, 0.0, 0.0), target: tuple[int, int] | None = None) -> None:
        """One SET_ATTITUDE_TARGET (default: body rates FRD rad/s + normalized thrust)."""
        ts, tc = target or self.target
        self.send(self.mav.set_attitude_target_encode(0, ts, tc, type_mask, list(q), *rates_frd, thrust))

    def position_target(self, pos_ned: Sequence[float] | None = None, vel_ned: Sequence[float] | None = None,
                        yaw: float | None = None) -> None:
        mask = 0b111 << 6 | (1 << 11)
        if pos_ned is None:
            mask |= 0b111
        if vel_ned is None:
            mask |= 0b111 << 3
        if yaw is None:
            mask |= 1 << 10
        ts, tc = self.target
        self.send(self.mav.set_position_target_local_ned_encode(0, ts, tc, mavlink.MAV_FRAME_LOCAL_NED, mask,
                                                                *(pos_ned or (0, 0, 0)), *(vel_ned or (0, 0, 0)),
                                                                0, 0, 0, yaw or 0.0, 0.0))

    async def start_stream(self, clock: Any, period_s: float, rates_frd: tuple[float, float, float] = (0.0, 0.0, 0.0),
                           thrust: float = 0.5) -> None:
        """Stream attitude-rate setpoints every *period_s* of the vehicle's simulated *clock*."""
        await self.stop_stream()
        self.stream_rates, self.stream_thrust = rates_frd, thrust

        async def loop() -> None:
            while True:
                self.attitude_rates(self.stream_rates, self.stream_thrust)
                await clock.sleep(period_s)

        self._stream = asyncio.get_running_loop().create_task(loop())

    async def stop_stream(self) -> None:
        task, self._stream = self._stream, None
        if task is not None:
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await task

    async def param_set(self, name: str, value: float, param_type: int) -> Any:
        self.send(self.mav.param_set_encode(*self.target, name.encode(), value, param_type))
        return await self.recv("PARAM_VALUE", 3.0, lambda m: m.param_id == name)

    async def param_get(self, name: str) -> Any:
        self.send(self.mav.param_request_read_encode(*self.target, name.encode(), -1))
        return await self.recv("PARAM_VALUE", 3.0, lambda m: m.param_id == name)


class LockstepController:
    """A scripted controller for lockstep runs (tests, ``bench_mock``), on the caller's event loop.

    Per frame: wait for the vehicle's end-of-frame marker (SYSTEM_TIME with ``time_boot_ms`` = the
    granted time), hand the frame's messages to *script* — which may return ``(rates_frd, thrust)``
    to send as SET_ATTITUDE_TARGET — then grant the next ``frame_ms``. With *record* every received
    message is kept as ``(type, fields)`` for comparing runs. The setpoint and the next grant go
    out in one datagram (setpoint first), which halves the controller's sends per frame.
    """

    def __init__(self, gcs: Gcs, frame_ms: int, script: Any = None, record: bool = False) -> None:
        self.gcs = gcs
        self.frame_ms = frame_ms
        self.script = script
        self.record = record
        self.recorded: list[tuple[str, dict[str, Any]]] = []
        self.frames = 0

    async def run(self, until_ms: int, timeout_s: float = 5.0) -> None:
        gcs = self.gcs
        with gcs.conn.subscribe(maxsize=100_000) as sub:
            granted = self.frame_ms
            gcs.send(gcs.mav.system_time_encode(0, granted))
            frame: list[Any] = []
            while True:
                msg = await sub.get(timeout_s)
                if self.record:
                    self.recorded.append((msg.get_type(), msg.to_dict()))
                if msg.get_type() != "SYSTEM_TIME" or msg.get_srcSystem() != 1 or msg.time_boot_ms != granted:
                    frame.append(msg)
                    continue
                self.frames += 1
                out = self.script(granted, frame) if self.script is not None else None
                frame = []
                if granted >= until_ms:
                    return
                granted += self.frame_ms
                codec, mav = gcs.conn.codec, gcs.mav
                data = codec.encode(mav.system_time_encode(0, granted))
                if out is not None:
                    (rates, thrust), (ts, tc) = out, gcs.target
                    data = codec.encode(mav.set_attitude_target_encode(0, ts, tc, 128, [1.0, 0.0, 0.0, 0.0],
                                                                       *rates, thrust)) + data
                gcs.conn.transport.send(data)
