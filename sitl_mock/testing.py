"""Helpers for tests (and the daemon's closed-loop tests) that drive a :class:`MockVehicle`.

* :func:`free_port` — a port number the OS just handed out (MAVSDK does not fail on port clashes, so
  never use fixed ports in tests);
* :func:`mock_config` — the mock's configuration on free ports, with ``--set`` style overrides;
* :class:`Gcs` — a minimal ground station on :class:`~offboard.mavlink.connection.MavConnection`:
  commands with their COMMAND_ACK, setpoints, parameters, and a setpoint stream paced in the
  vehicle's *simulated* time;
* :func:`junk_datagrams` / :class:`Flooder` — unrelated traffic for load tests: valid frames from
  other systems and other components, frames with a bad CRC or an unknown message id, random
  bytes; sent in bursts paced in simulated time.
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import random
import socket
from collections.abc import Sequence
from typing import Any

from offboard.mavlink.codec import MavCodec
from offboard.mavlink.connection import MavConnection
from offboard.mavlink.dialect import mavlink
from sitl_mock.config import MockConfig, load_mock_config

GCS_SYSID, GCS_COMPID = 245, 190  #: MAVSDK's ground-station ids


def free_port(kind: int = socket.SOCK_DGRAM) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def mock_config(personality: str = "px4", sets: Sequence[str] = (), speedup: float = 1e9,
                udp: bool = True, tcp: bool = False, vehicle: str | None = None,
                estimator: str = "ideal", memory: str | None = None) -> tuple[MockConfig, int, int]:
    """(config, vehicle port, client port) with UDP (and/or TCP) on fresh ports; *vehicle* None:
    the personality's default vehicle.

    UDP: the vehicle listens on the first port and sends to the second (PX4 style). TCP: the
    vehicle serves on the first port (the second is unused). *memory*: an in-process link
    ``mem:MEMORY`` too (:mod:`offboard.mavlink.memory`). *estimator* is the estimator model
    (``estimator.model``): ``ideal`` here, unlike the shipped default ``ekf``, because protocol and
    dynamics tests compare telemetry with truth exactly; a ``sets`` entry still overrides it.
    """
    p_vehicle = free_port(socket.SOCK_STREAM if tcp and not udp else socket.SOCK_DGRAM)
    p_client = free_port()
    link: dict[str, Any] = {"udp_listen": None, "udp_send": None, "tcp": None, "memory": memory}
    if udp:
        link["udp_listen"] = f"127.0.0.1:{p_vehicle}"
        link["udp_send"] = f"127.0.0.1:{p_client}"
    if tcp:
        link["tcp"] = f"127.0.0.1:{p_vehicle if not udp else free_port(socket.SOCK_STREAM)}"
    cfg = load_mock_config(personality, vehicle, sets=[f"estimator.model={estimator}", *sets],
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
    """A scripted controller for lockstep runs (tests, :mod:`offboard.bench.mock`), on the caller's event loop.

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


#: Kinds of junk :func:`junk_datagrams` makes (each datagram holds frames of one kind).
JUNK_KINDS = ("other_system", "other_component", "bad_crc", "unknown_id", "garbage")


def junk_datagrams(n: int, seed: int = 0, vehicle: tuple[int, int] = (1, 1),
                   max_frames: int = 8, system_time: bool = True) -> list[tuple[str, int, bytes]]:
    """*n* datagrams of unrelated traffic as ``(kind, frames, data)``, reproducible from *seed*.

    * ``other_system``: valid frames from systems other than ``vehicle[0]`` — an autopilot HEARTBEAT,
      ATTITUDE, LOCAL_POSITION_NED (far from the vehicle's), SYSTEM_TIME (a far-future time; not with
      ``system_time=False``, e.g. towards a lockstep mock, which takes any SYSTEM_TIME as a grant), STATUSTEXT;
    * ``other_component``: the vehicle's system id from a camera / companion component, ATTITUDE,
      LOCAL_POSITION_NED and ODOMETRY with wrong values;
    * ``bad_crc``: the vehicle's own ids, ATTITUDE with a wrong checksum;
    * ``unknown_id``: the vehicle's own ids, well-formed frames of unassigned message ids;
    * ``garbage``: random bytes (counted as one "frame").
    """
    rng = random.Random(seed)
    sysid, compid = vehicle
    codecs: dict[tuple[int, int], MavCodec] = {}

    def codec(s: int, c: int) -> MavCodec:
        if (s, c) not in codecs:
            codecs[(s, c)] = MavCodec(s, c)
        return codecs[(s, c)]

    def telemetry(mav: Any, t_ms: int) -> Any:
        pick = rng.randrange(3)
        if pick == 0:
            return mav.attitude_encode(t_ms, 1.0, -1.0, 3.0, 5.0, 5.0, 5.0)
        if pick == 1:
            return mav.local_position_ned_encode(t_ms, 50.0, -50.0, -40.0, 9.0, 9.0, 9.0)
        return mav.odometry_encode(t_ms * 1000, 1, 12, 50.0, 50.0, -40.0, [0.0, 1.0, 0.0, 0.0], 9.0, 9.0, 9.0,
                                   0.0, 0.0, 0.0, [float("nan")] * 21, [float("nan")] * 21)

    out: list[tuple[str, int, bytes]] = []
    for _ in range(n):
        kind = JUNK_KINDS[rng.randrange(len(JUNK_KINDS))]
        if kind == "garbage":
            out.append((kind, 1, rng.randbytes(rng.randrange(8, 260))))
            continue
        k = rng.randrange(1, max_frames + 1)
        frames = []
        for _ in range(k):
            t_ms = rng.randrange(0, 10**9)
            if kind == "other_system":
                c = codec(rng.choice([s for s in (2, 3, 42, 200, 254) if s != sysid]), 1)
                mav = c.mav
                pick = rng.randrange(4)
                if pick == 1 and not system_time:
                    pick = 3
                msg = (mav.heartbeat_encode(2, 12, 0x9D, 393216, 4) if pick == 0 else
                       mav.system_time_encode(0, t_ms) if pick == 1 else
                       mav.statustext_encode(2, b"junk from another system") if pick == 2 else telemetry(mav, t_ms))
                frames.append(c.encode(msg))
            elif kind == "other_component":
                c = codec(sysid, rng.choice([100, 154, 191, 197]))
                frames.append(c.encode(telemetry(c.mav, t_ms) if rng.random() < 0.8 else
                                       c.mav.heartbeat_encode(18, 8, 0, 0, 4)))
            elif kind == "bad_crc":
                c = codec(sysid, compid)
                f = bytearray(c.encode(c.mav.attitude_encode(t_ms, 1.0, -1.0, 3.0, 5.0, 5.0, 5.0)))
                f[-1] ^= 0x5A
                frames.append(bytes(f))
            else:  # unknown_id: a MAVLink 2 frame whose id no dialect assigns (CRC arbitrary)
                payload = rng.randbytes(rng.randrange(1, 40))
                msg_id = rng.randrange(60_000, 2**24)
                frames.append(bytes((0xFD, len(payload), 0, 0, rng.randrange(256), sysid, compid))
                              + msg_id.to_bytes(3, "little") + payload + rng.randbytes(2))
        out.append((kind, k, b"".join(frames)))
    return out


class Flooder:
    """Sends junk (:func:`junk_datagrams`) to a UDP *target*: ``frames_per_burst`` frames per burst,
    one burst every *period_s* of a (simulated) *clock* in :meth:`run`. ``sent`` counts frames per
    kind, ``datagrams`` the datagrams handed to the kernel (a full socket buffer drops the rest)."""

    def __init__(self, target: tuple[str, int], frames_per_burst: int, seed: int = 0,
                 vehicle: tuple[int, int] = (1, 1), pool: int = 4000, system_time: bool = True) -> None:
        self.target = target
        self.frames_per_burst = frames_per_burst
        self._pool = junk_datagrams(pool, seed, vehicle, system_time=system_time)
        self._i = 0
        self.sent: collections.Counter[str] = collections.Counter()
        self.datagrams = 0
        self.send_errors = 0
        self.bursts = 0
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.setblocking(False)

    def burst(self) -> int:
        """Send one burst now; returns the frames sent."""
        frames = 0
        pool, sock = self._pool, self._sock
        while frames < self.frames_per_burst:
            kind, k, data = pool[self._i]
            self._i = (self._i + 1) % len(pool)
            try:
                sock.sendto(data, self.target)
            except OSError:
                self.send_errors += 1
                continue
            self.sent[kind] += k
            self.datagrams += 1
            frames += k
        self.bursts += 1
        return frames

    async def run(self, clock: Any, period_s: float, until_s: float | None = None) -> None:
        """Burst every *period_s* of *clock* (e.g. ``MockVehicle.clock``) until *until_s* or cancelled."""
        t = clock.now()
        while until_s is None or t < until_s:
            self.burst()
            t += period_s
            await clock.sleep_until(t)

    def close(self) -> None:
        self._sock.close()
