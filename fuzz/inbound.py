"""The checks behind the fuzzing of every inbound path (used by ``fuzz/fuzz_inbound.py`` under atheris
and by ``tests/test_fuzz.py`` under hypothesis).

Each ``check_*`` function feeds one input to one inbound path and asserts its contract; anything
else it raises (an ``AssertionError`` or an unexpected exception) is a finding:

* :func:`check_codec` — :class:`~offboard.mavlink.codec.MavCodec` (unsigned, and signed with a key)
  decodes any bytes: it returns messages and counts what it drops, never raises;
* :func:`check_daemon` — the decoded messages go through the daemon's own ``on_message`` → state
  assembler → ``step`` (the supervisor's tick: law step, last-line ``rate_setpoint``; the send), starting from a
  vehicle flying in OFFBOARD: every SET_ATTITUDE_TARGET that would leave is finite and within limits;
* :func:`check_mock` — raw chunks into a running :class:`~sitl_mock.vehicle.MockVehicle`'s link
  (the reader's own interceptor path): no handler error, no non-finite command reaching the
  physics, the simulation loop alive, the truth state finite;
* :func:`check_tlog`, :func:`check_mcap`, :func:`check_ulog`, :func:`check_dataflash` — bytes as a
  log file through ``offboard info`` (:func:`offboard.info.log_info`) and the replays: a report or a
  :class:`~offboard.recording.reader.LogError`, nothing else (and, for DataFlash, pymavlink's DFReader
  neither hangs nor raises through its guards);
* :func:`check_yaml` — text as a configuration file through every loader: a value or a
  :class:`~offboard.conf.ConfigError`, nothing else.

Frames are built here too (:func:`frame`, :func:`payload`): valid MAVLink 1/2 frames (optionally
signed) with any field values, for the fuzzers to mutate.
"""

from __future__ import annotations

import asyncio
import hashlib
import logging
import math
import os
import re
import struct
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from offboard.mavlink.codec import MavCodec, mavlink, x25crc

#: Message ids worth aiming at (what the daemon, the mock and the replays read), plus a few others.
INTERESTING_IDS = (0, 1, 2, 4, 11, 20, 21, 22, 23, 30, 31, 32, 36, 66, 69, 75, 76, 77, 82, 83, 84, 85, 86, 109,
                   111, 147, 230, 242, 245, 253, 331)
SPECIAL_FLOATS = (math.nan, math.inf, -math.inf, 0.0, -0.0, 1.0, -1.0, 3.4e38, -3.4e38, 1e-45, 1e6, -1e6,
                  math.pi / 2, -math.pi / 2, 4.0, 1e308, -1e308)
KEY = bytes(range(32))
INT_RANGES = {"b": (-128, 127), "B": (0, 255), "h": (-32768, 32767), "H": (0, 65535), "i": (-2**31, 2**31 - 1),
              "I": (0, 2**32 - 1), "q": (-2**63, 2**63 - 1), "Q": (0, 2**64 - 1), "c": (0, 255)}
_ITEM = re.compile(r"(\d*)([a-zA-Z?])")


def slots(msg_id: int) -> list[tuple[str, int]]:
    """The struct items of message *msg_id*'s payload in wire order: (format char, count); a char
    array is one ``("s", length)`` item."""
    cls = mavlink.mavlink_map[msg_id]
    out = []
    for count, ch in _ITEM.findall(cls.unpacker.format.lstrip("<")):
        n = int(count) if count else 1
        out.extend([(ch, n)] if ch == "s" else [(ch, 1)] * n)
    return out


def payload(msg_id: int, value: Callable[[str, int], Any]) -> bytes:
    """A payload for *msg_id* with each item from ``value(format char, length)``: floats may be
    anything (beyond float32 becomes ±inf, as on the wire), integers are clamped to their type."""
    fmt, items = "<", []
    for ch, n in slots(msg_id):
        v = value(ch, n)
        if ch in "fd":
            v = float(v)
            if ch == "f" and math.isfinite(v) and abs(v) > 3.4028234663852886e38:
                v = math.copysign(math.inf, v)
        elif ch == "s":
            v = bytes(v)[:n].ljust(n, b"\x00")
        else:
            lo, hi = INT_RANGES.get(ch, (0, 255))
            v = min(max(int(v), lo), hi)
            if ch == "c":
                v, ch = bytes((v,)), "c"
        fmt += f"{n}s" if ch == "s" else ch
        items.append(v)
    return struct.pack(fmt, *items)


def frame(msg_id: int, body: bytes, *, seq: int = 0, sysid: int = 1, compid: int = 1, v1: bool = False,
          crc_extra: int | None = None, key: bytes | None = None, link_id: int = 0, timestamp: int = 1,
          trim: bool = True) -> bytes:
    """One MAVLink frame with a valid CRC (the dialect's CRC_EXTRA for a known id, else *crc_extra*
    or 0), MAVLink 1 if *v1* (ids < 256) else 2; signed with *key* (a valid signature) if given."""
    cls = mavlink.mavlink_map.get(msg_id)
    extra = cls.crc_extra if cls is not None and crc_extra is None else (crc_extra or 0)
    if v1 and msg_id < 256 and key is None:
        body = body[:255]
        head = bytes((len(body), seq & 0xFF, sysid & 0xFF, compid & 0xFF, msg_id))
        crc = x25crc(head + body, extra)
        return b"\xfe" + head + body + crc.to_bytes(2, "little")
    if trim:
        body = body.rstrip(b"\x00") or body[:1]
    body = body[:255]
    head = bytes((len(body), 0x01 if key is not None else 0, 0, seq & 0xFF, sysid & 0xFF, compid & 0xFF)) \
        + (msg_id & 0xFFFFFF).to_bytes(3, "little")
    crc = x25crc(head + body, extra)
    out = b"\xfd" + head + body + crc.to_bytes(2, "little")
    if key is not None:
        tail = bytes((link_id & 0xFF,)) + (timestamp & 0xFFFFFFFFFFFF).to_bytes(6, "little")
        out += tail + hashlib.sha256(key + out + tail).digest()[:6]
    return out


# ----------------------------------------------------------------------------------------------- codec
def _check_decoded(codec: MavCodec, data: bytes, datagram: bool) -> list[Any]:
    ok0, bad0 = codec.stats.frames_ok, codec.stats.frames_bad
    out = codec.decode(data, datagram)
    assert isinstance(out, list)
    assert codec.stats.frames_ok - ok0 == len(out), "frames_ok must count exactly the frames returned"
    assert codec.stats.frames_bad >= bad0
    assert sum(codec.stats.bad_reasons.values()) == codec.stats.frames_bad, "every drop has a reason"
    assert sum(codec.stats.unknown_ids.values()) == codec.stats.frames_unknown, "every unknown frame has its id"
    for m in out:
        assert not isinstance(m, mavlink.MAVLink_bad_data | mavlink.MAVLink_unknown), m
        assert type(m) is mavlink.mavlink_map[m.get_msgId()]
    return out


def new_codecs() -> tuple[MavCodec, MavCodec, MavCodec]:
    """(unsigned, signed and required, signed but accepting unsigned) codecs, as a receiver of sysid 1."""
    from offboard.mavlink.signing import configure_signing

    plain, strict, mixed = MavCodec(255, 190), MavCodec(255, 190), MavCodec(255, 190)
    configure_signing(strict, KEY, 0, require=True)
    configure_signing(mixed, KEY, 0, require=False)
    return plain, strict, mixed


def check_codec(chunks: Sequence[tuple[bytes, bool]], codecs: tuple[MavCodec, ...] | None = None) -> list[Any]:
    """Decode every (data, datagram) chunk with each codec (a stream: the codec keeps its state);
    returns the messages the unsigned codec decoded."""
    codecs = codecs or new_codecs()
    first: list[Any] = []
    for i, codec in enumerate(codecs):
        for data, datagram in chunks:
            out = _check_decoded(codec, data, datagram)
            if i == 0:
                first.extend(out)
    return first


# ----------------------------------------------------------------------------------------------- daemon
class _Conn:
    """What the daemon's link sends through: encodes each message like the real connection."""

    def __init__(self) -> None:
        self.codec = MavCodec(1, 191)
        self.mav = self.codec.mav
        self.sent: list[Any] = []

    def send(self, msg: Any) -> bytes:
        data = self.codec.encode(msg)
        self.sent.append(msg)
        return data


_SETTINGS: dict[str, Any] = {}


def _daemon_parts() -> tuple[Any, Any]:
    if not _SETTINGS:
        from offboard.daemon.config import load_daemon_settings
        from offboard.daemon.mission import load_mission

        _SETTINGS["settings"] = load_daemon_settings()
        _SETTINGS["mission"] = load_mission("paper-hover")
    return _SETTINGS["settings"], _SETTINGS["mission"]


def flying_daemon() -> tuple[Any, _Conn]:
    """An :class:`OffboardDaemon` (lockstep) in the ``flying`` phase over a fake link, fed a sane PX4
    vehicle hovering 2 m up in OFFBOARD at t = 1 s, stepped once (it produced a setpoint)."""
    from offboard.daemon.daemon import OffboardDaemon
    from offboard.daemon.link import VehicleLink
    from offboard.daemon.outcome import Phase

    settings, mission = _daemon_parts()
    d = OffboardDaemon(settings, mission, "udpin:127.0.0.1:0", lockstep=True, takeoff=False)
    conn = _Conn()
    d.link = VehicleLink(conn, 1)  # type: ignore[arg-type]
    d.supervisor.connected("px4")
    mav = conn.mav
    offboard_mode = 6 << 16  # PX4 main mode OFFBOARD
    for m in (mav.heartbeat_encode(2, 12, 128 | 1, offboard_mode, 4),
              mav.attitude_encode(1000, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
              mav.local_position_ned_encode(1000, 0.0, 0.0, -2.0, 0.0, 0.0, 0.0)):
        m._header.srcSystem, m._header.srcComponent = 1, 1
        d.on_message(m, 0.0)
    d.supervisor.enter(Phase.ARMING)
    d.supervisor.start_offboard()
    d.step(1.004)
    assert conn.sent and d.supervisor.pending is None, d.supervisor.pending
    return d, conn


def assert_setpoints_safe(sent: Sequence[Any], max_rates: Sequence[float]) -> int:
    """Every SET_ATTITUDE_TARGET in *sent* is finite, thrust in [0, 1], rates within *max_rates*."""
    n = 0
    for m in sent:
        if m.get_type() != "SET_ATTITUDE_TARGET":
            continue
        n += 1
        values = (m.thrust, m.body_roll_rate, m.body_pitch_rate, m.body_yaw_rate, *m.q)
        assert all(math.isfinite(v) for v in values), f"non-finite setpoint sent: {values}"
        assert 0.0 <= m.thrust <= 1.0, m.thrust
        for r, lim in zip((m.body_roll_rate, m.body_pitch_rate, m.body_yaw_rate), max_rates):
            assert abs(r) <= lim * (1 + 1e-9), (r, lim)
    return n


def check_daemon(msgs: Sequence[Any], daemon: tuple[Any, _Conn] | None = None) -> tuple[Any, _Conn]:
    """Each message into a flying daemon (as received from the vehicle), a control tick after each;
    every setpoint sent must be safe. Returns (daemon, connection) for further checks."""
    d, conn = daemon or flying_daemon()
    t = 1.004
    for m in msgs:
        d.on_message(m, time.monotonic())
        st = d.assembler.state_time_s
        t = max(t, st if math.isfinite(st) and st < 1e9 else t) + d.period_s
        d.step(t)
    assert_setpoints_safe(conn.sent, d.output.max_rates)
    return d, conn


# ----------------------------------------------------------------------------------------------- mock
class MockHarness:
    """A started lockstep :class:`MockVehicle` (PX4 or ArduPilot) on its own event loop, held at
    t = 0 until a grant; :meth:`feed` hands chunks to its link as the socket reader would."""

    def __init__(self, personality: str = "px4") -> None:
        from sitl_mock.testing import mock_config
        from sitl_mock.vehicle import MockVehicle

        logging.getLogger("sitl_mock").setLevel(logging.CRITICAL)  # handler errors are asserted, not logged
        cfg, _, _ = mock_config(personality, sets=["time.lockstep=true", "time.hold_until_first_grant=true",
                                                   "time.lockstep_timeout_wall_s=1000"])
        self.loop = asyncio.new_event_loop()
        self.veh = MockVehicle(cfg)
        self.loop.run_until_complete(self.veh.start())

    def close(self) -> None:
        self.loop.run_until_complete(self.veh.stop())
        self.loop.close()

    def feed(self, chunks: Sequence[bytes]) -> None:
        from offboard.mavlink.transport import Chunk

        veh = self.veh
        link = veh.links[0]
        errors0 = veh._handler_errors
        bad0 = veh.counters.bad_frames
        for data in chunks:
            rx = link.conn.rx_interceptor or link.conn.dispatch
            rx(Chunk(bytes(data), time.monotonic(), True, ("127.0.0.1", 9)))
            if veh.lockstep.frame_due:
                veh.lockstep.run_due_frame(0)
        for _ in range(3):
            self.loop.run_until_complete(asyncio.sleep(0))
        assert veh.failed is None, f"simulation loop died: {veh.failed!r}"
        assert veh._handler_errors == errors0, "a message handler raised (see the log)"
        assert "non-finite internal command" not in veh.stats.ignored_setpoints, "a non-finite command reached physics"
        assert veh.counters.bad_frames >= bad0
        tr = veh.truth
        assert all(math.isfinite(v) for v in (*tr.pos_ned_m, *tr.vel_ned_m_s, *tr.q_ned_frd, *tr.omega_frd_rad_s))


# ----------------------------------------------------------------------------------------------- logs
_TMP = Path(os.environ.get("FUZZ_TMP", tempfile.gettempdir()))


def _write(data: bytes, suffix: str) -> Path:
    path = _TMP / f"fuzz-{os.getpid()}{suffix}"
    path.write_bytes(data)
    return path


def _logs(path: Path, *replays: Callable[[Path], dict[str, Any]]) -> None:
    from offboard.info import log_info
    from offboard.recording.reader import LogError

    for fn in (log_info, *replays):
        try:
            report = fn(path)
        except LogError as exc:
            assert str(exc), "a LogError must say why"
            continue
        assert isinstance(report, dict)


def check_tlog(data: bytes) -> None:
    from offboard.replay.tlog import replay_tlog

    settings, _ = _daemon_parts()
    _logs(_write(data, ".tlog"), lambda p: replay_tlog(p, settings, None))


def check_ulog(data: bytes) -> None:
    from offboard.replay.ulog import replay_ulog

    settings, _ = _daemon_parts()
    _logs(_write(data, ".ulg"), lambda p: replay_ulog(p, settings, None))


def check_dataflash(data: bytes, text: bool = False) -> None:
    """A DataFlash log, binary (``.bin``) or text (``.log``): its report must also account for what
    it read (the states are never more than the estimates the log holds)."""
    from offboard.replay.dataflash import replay_dataflash

    settings, _ = _daemon_parts()

    def replay(p: Path) -> dict[str, Any]:
        r = replay_dataflash(p, settings, None)
        assert r["states"] <= r["messages_used"].get("XKF1", 0) + r["messages_used"].get("NKF1", 0), r
        assert isinstance(r["problems"], list) and isinstance(r["warnings"], list)
        return r

    _logs(_write(data, ".log" if text else ".bin"), replay)


def check_mcap(data: bytes) -> None:
    from offboard.replay.mcap_replay import replay_recording

    _logs(_write(data, ".mcap"), lambda p: replay_recording(p, None))


# ----------------------------------------------------------------------------------------------- yaml
def check_yaml(text: bytes, sets: Sequence[str] = ()) -> None:
    """*text* as a YAML file (and *sets* as ``--set`` overrides) through every configuration loader."""
    from offboard.conf import ConfigError, Layers, read_yaml
    from offboard.daemon.config import load_daemon_settings
    from offboard.daemon.mission import load_mission
    from offboard.hil.scenario import load_scenario as load_hil
    from offboard.scenario import load_scenario
    from sitl_mock.config import load_mock_config

    path = _write(text, ".yaml")
    p = str(path)
    loaders: list[Callable[[], Any]] = [
        lambda: read_yaml(p), lambda: Layers().add_sets(list(sets)), lambda: load_daemon_settings(p, sets),
        lambda: load_mission(p, sets), lambda: load_mock_config(scenario=p, sets=sets),
        lambda: load_scenario(p, sets), lambda: load_hil(p)]
    for fn in loaders:
        try:
            fn()
        except ConfigError as exc:
            assert str(exc)


def make_recording(path: str | Path, ticks: int = 40, compression: str = "none") -> Path:
    """A small, valid recording of the daemon (as ``offboard run --record`` writes it): the flying
    daemon of :func:`flying_daemon` fed *ticks* frames of sane hover telemetry through a real
    codec, each inbound chunk, tick, law step and setpoint recorded (uncompressed by default, so
    that mutations reach the records)."""
    from offboard.conf import to_plain
    from offboard.recording.writer import Recorder

    settings, _ = _daemon_parts()
    d, conn = flying_daemon()
    vehicle = MavCodec(1, 1)
    rx = MavCodec(255, 190)
    with Recorder(path, config=to_plain(settings), compression=compression,
                  metadata={"autopilot": "px4", "target_system": "1"}) as rec:
        d.recorder = rec
        for k in range(ticks):
            t_ms = 1004 + 4 * k
            data = (vehicle.encode(vehicle.mav.attitude_encode(t_ms, 0.01, -0.01, 0.0, 0.0, 0.0, 0.0))
                    + vehicle.encode(vehicle.mav.local_position_ned_encode(t_ms, 0.0, 0.0, -2.0 + 1e-3 * k,
                                                                           0.0, 0.0, -0.01)))
            rec.inbound_frame(t_ms * 1e-3, data, True)
            for m in rx.decode(data, True):
                d.on_message(m, t_ms * 1e-3)
            d.step(t_ms * 1e-3 + 0.004)
    assert_setpoints_safe(conn.sent, d.output.max_rates)
    return Path(path)
