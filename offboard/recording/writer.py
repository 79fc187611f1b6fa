"""Flight recording to MCAP: JSON messages with a JSON Schema on every channel (Foxglove opens it).

    with Recorder("flight.mcap", metadata={"vehicle": "quad-x"}, config=to_plain(settings)) as rec:
        rec.inbound_frame(chunk.rx_time_s, chunk.data, chunk.datagram)
        rec.tick(t_s, state_time_s, "flying")
        rec.state(t_s, state)
        rec.control(t_s, out, ref)
        rec.setpoint(t_s, sp.thrust_norm, sp.body_rates_frd_rad_s, time_boot_ms)

Channels (schemas in :mod:`offboard.recording.schemas`): ``/mavlink/in``, ``/mavlink/out``,
``/vehicle/state``, ``/vehicle/pose`` (``foxglove.PoseInFrame``, frame ``world`` = ENU),
``/tf`` (``foxglove.FrameTransform`` world → base_link, FLU), ``/control/signals``, ``/setpoint``
(and any other topic with the same schema, e.g. ``/recorded/setpoint``), for the autopilot's own position
control ``/control/reference`` (each step's reference) and ``/position_target`` (each target sent), ``/events``,
``/daemon/tick`` and any ``series`` topic. A channel is registered when first written.

**Time.** Every message carries its own times in its fields (``t_rx_s``, ``t_s``, ...). The MCAP
``log_time`` is, by default, the ``t_s`` (or ``t_rx_s``) argument of the call in ns — so the
owner must pass one time base to every call. An owner that mixes clocks (the daemon: monotonic
receive times, vehicle times for the law) passes ``clock=time.monotonic``: ``log_time`` is then
the recorder's clock at the call (for an inbound chunk, that is its receive time, since the chunk
is recorded as it is read) and ``publish_time`` the ``t_s`` argument. A non-finite or negative
time is stamped with the previous message's log time. ``sequence`` is a file-wide write counter:
messages are in the file in the order of the calls, and :mod:`offboard.recording.reader` yields
them in that order — the order a replay must follow.

**Crash safety.** Chunks are closed by size (``chunk_size``) *and* by time: the first write after
``flush_interval_s`` (wall clock) since the chunk was opened closes it and flushes the file to the
OS. Schemas, channels, metadata and the ``config.json`` attachment are on disk before the first
message. A SIGKILL therefore loses at most the open chunk (≤ ``flush_interval_s`` of data) and the
rest stays readable by the streaming reader (no summary needed). ``close()`` (idempotent; also
on leaving the ``with`` block, exception or not) writes the summary and indexes; an owner calls it
on SIGINT/SIGTERM. Calls after ``close()`` are counted in ``dropped_after_close`` and ignored.

**JSON.** NaN/±inf are omitted from the message (see :mod:`offboard.recording.schemas`); the fast
path serializes with ``allow_nan=False`` and only a failing message is cleaned and re-serialized.
"""

from __future__ import annotations

import base64
import collections
import datetime
import io
import json
import math
import platform
import struct
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from mcap.opcode import Opcode
from mcap.records import MessageIndex
from mcap.writer import LIBRARY_IDENTIFIER, CompressionType, Writer

from offboard import __version__, frames
from offboard.control.types import ControlOutput, Reference, VehicleState
from offboard.recording import schemas as S

try:  # optional accelerator: same output semantics, floats in shortest round-trip form, ~15x faster
    import orjson
except ImportError:  # pragma: no cover
    orjson = None

_ENCODE = json.JSONEncoder(separators=(",", ":"), allow_nan=False).encode
_COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}


def _clean(value: Any) -> Any:
    """*value* without non-finite floats (dropped from objects, lists keep None in place)."""
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items() if not (isinstance(v, float) and not math.isfinite(v))}
    if isinstance(value, list | tuple):
        return [None if isinstance(v, float) and not math.isfinite(v) else _clean(v) for v in value]
    return value


def to_json(msg: dict[str, Any]) -> bytes:
    """Compact JSON; a non-finite float is omitted (never NaN, Infinity or null)."""
    if orjson is not None:
        try:
            out: bytes = orjson.dumps(msg)
        except TypeError:  # e.g. numpy scalars: the standard encoder takes float subclasses
            pass
        else:
            # orjson writes NaN/inf as null; our messages hold no None, so null means "clean it".
            return out if b"null" not in out else orjson.dumps(_clean(msg))
    try:
        return _ENCODE(msg).encode()
    except ValueError:
        return _ENCODE(_clean(msg)).encode()


def _xyz(v: tuple[float, float, float]) -> dict[str, float]:
    return {"x": v[0], "y": v[1], "z": v[2]}


def _euler(v: tuple[float, float, float]) -> dict[str, float]:
    return {"roll": v[0], "pitch": v[1], "yaw": v[2]}


def _pqr(v: tuple[float, float, float]) -> dict[str, float]:
    return {"p": v[0], "q": v[1], "r": v[2]}


def _ch(v: tuple[float, ...]) -> dict[str, float]:
    return {"x": v[0], "y": v[1], "z": v[2], "roll": v[3], "pitch": v[4], "yaw": v[5]}


def reference_dict(ref: Reference) -> dict[str, Any]:
    return {"pos_enu_m": _xyz(ref.pos_enu_m), "vel_enu_m_s": _xyz(ref.vel_enu_m_s),
            "acc_enu_m_s2": _xyz(ref.acc_enu_m_s2), "yaw_rad": ref.yaw_rad, "yaw_rate_rad_s": ref.yaw_rate_rad_s,
            "yaw_acc_rad_s2": ref.yaw_acc_rad_s2}


def reference_from_dict(d: Mapping[str, Any]) -> Reference:
    """Inverse of :func:`reference_dict`; an omitted (non-finite) value comes back as NaN."""
    def v3(o: Mapping[str, Any]) -> tuple[float, float, float]:
        return (o.get("x", math.nan), o.get("y", math.nan), o.get("z", math.nan))

    # Positional, in field order (pos, yaw, vel, acc, yaw rate, yaw acceleration): once per replayed step.
    return Reference(v3(d["pos_enu_m"]), d.get("yaw_rad", math.nan), v3(d["vel_enu_m_s"]), v3(d["acc_enu_m_s2"]),
                     d.get("yaw_rate_rad_s", math.nan), d.get("yaw_acc_rad_s2", math.nan))


_MESSAGE_HEAD = struct.Struct("<BQHIQQ")


class FastWriter(Writer):
    """``mcap.writer.Writer`` with a cheaper ``add_message`` (the hot path at 500 Hz).

    It does exactly what the library's does — statistics, chunk message index, the Message record
    appended to the open chunk, chunk closed past ``chunk_size`` — in one ``struct.pack`` instead of
    a dataclass and six small writes. It relies on the library's internals, so it checks them when
    built and falls back to the library's method if they are not as expected; a test checks that
    both write the same bytes.
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        try:
            cb = self._Writer__chunk_builder  # type: ignore[attr-defined]
            self._fast = (cb is not None and isinstance(cb.record_writer._buffer, io.BytesIO)
                          and isinstance(cb.message_indices, dict) and isinstance(cb.num_messages, int)
                          and hasattr(self, "_Writer__statistics") and hasattr(self, "_Writer__chunk_size")
                          and callable(getattr(self, "_Writer__finalize_chunk", None)))
        except AttributeError:
            self._fast = False

    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int,
                    sequence: int = 0) -> None:
        if not self._fast:
            super().add_message(channel_id, log_time, data, publish_time, sequence)
            return
        stats = self._Writer__statistics  # type: ignore[attr-defined]
        if stats.message_count == 0:
            stats.message_start_time = log_time
        elif log_time < stats.message_start_time:
            stats.message_start_time = log_time
        if log_time > stats.message_end_time:
            stats.message_end_time = log_time
        stats.channel_message_counts[channel_id] += 1
        stats.message_count += 1
        cb = self._Writer__chunk_builder  # type: ignore[attr-defined]
        if cb.num_messages == 0:
            cb.message_start_time = log_time
        elif log_time < cb.message_start_time:
            cb.message_start_time = log_time
        if log_time > cb.message_end_time:
            cb.message_end_time = log_time
        idx = cb.message_indices.get(channel_id)
        if not idx:
            idx = cb.message_indices[channel_id] = MessageIndex(channel_id=channel_id, records=[])
        buf = cb.record_writer._buffer
        offset = buf.tell()
        idx.records.append((log_time, offset))
        cb.num_messages += 1
        buf.write(_MESSAGE_HEAD.pack(Opcode.MESSAGE, 22 + len(data), channel_id, sequence, log_time, publish_time))
        buf.write(data)
        if offset + 31 + len(data) > self._Writer__chunk_size:  # type: ignore[attr-defined]
            self._Writer__finalize_chunk()  # type: ignore[attr-defined]


class Recorder:
    """An MCAP flight recording (see the module docstring for channels, time and crash safety)."""

    def __init__(self, path: str | Path, *, metadata: Mapping[str, str] | None = None, config: Any = None,
                 chunk_size: int = 1 << 20, flush_interval_s: float = 1.0, compression: str = "zstd",
                 clock: Callable[[], float] | None = None) -> None:
        self.path = Path(path)
        self._fh = open(self.path, "wb")
        self._closed = False
        try:
            self._w = FastWriter(self._fh, chunk_size=chunk_size, compression=_COMPRESSION[compression])
            self._w.start(profile="", library=f"offboard-ndo-sbc {__version__}; {LIBRARY_IDENTIFIER}")
            meta = {"software": "offboard-ndo-sbc", "version": __version__,
                    "created_utc": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
                    "python": platform.python_version(), "log_time": "clock" if clock else "t_s"}
            meta.update({str(k): str(v) for k, v in (metadata or {}).items()})
            self._w.add_metadata("offboard", meta)
            if config is not None:
                text = json.dumps(config, indent=1, allow_nan=False)
                self._w.add_metadata("config", {"json": text})
                self._w.add_attachment(create_time=time.time_ns(), log_time=0, name="config.json",
                                       media_type="application/json", data=text.encode())
        except BaseException:
            self._fh.close()
            raise
        self.metadata = meta
        self._clock = clock
        self._flush_s = flush_interval_s
        self._chunk_t0 = time.monotonic()
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._series_keys: dict[str, tuple[str, ...]] = {}
        self._seq = 0
        self._last_ns = 0
        self.counts: collections.Counter[str] = collections.Counter()
        self.dropped_after_close = 0
        self.skipped_non_finite_pose = 0
        self._w.flush()

    # -- plumbing ---------------------------------------------------------------------------------
    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def closed(self) -> bool:
        return self._closed

    def _channel(self, topic: str, schema: dict[str, Any]) -> int:
        cid = self._channels.get(topic)
        if cid is None:
            name = schema["title"]
            sid = self._schemas.get(name)
            if sid is None:
                sid = self._w.register_schema(name=name, encoding="jsonschema", data=S.encoded(schema))
                self._schemas[name] = sid
            cid = self._w.register_channel(topic=topic, message_encoding="json", schema_id=sid)
            self._channels[topic] = cid
        return cid

    def _write(self, topic: str, schema: dict[str, Any], t_s: float, msg: dict[str, Any] | bytes) -> None:
        if self._closed:
            self.dropped_after_close += 1
            return
        cid = self._channels.get(topic) or self._channel(topic, schema)
        pub = int(t_s * 1e9) if 0.0 <= t_s < 1.0e10 else self._last_ns
        if self._clock is not None:
            tc = self._clock()
            log = int(tc * 1e9) if 0.0 <= tc < 1.0e10 else self._last_ns
        else:
            log = pub
        self._last_ns = log
        self._seq += 1
        self._w.add_message(channel_id=cid, log_time=log, data=msg if isinstance(msg, bytes) else to_json(msg),
                            publish_time=pub, sequence=self._seq & 0xFFFFFFFF)
        self.counts[topic] += 1
        now = time.monotonic()
        if now - self._chunk_t0 >= self._flush_s:
            self._w.flush()
            self._chunk_t0 = now

    def flush(self) -> None:
        """Close the open chunk and hand everything to the OS (an owner may call it when idle)."""
        if not self._closed:
            self._w.flush()
            self._chunk_t0 = time.monotonic()

    def close(self) -> None:
        """Write the summary and indexes and close the file (idempotent)."""
        if self._closed:
            return
        self._closed = True
        try:
            self._w.finish()
        finally:
            self._fh.close()

    # -- channels ---------------------------------------------------------------------------------
    def inbound_frame(self, t_rx_s: float, data: bytes, datagram: bool, *, ignored: str | None = None,
                      t_mono_s: float | None = None, topic: str = "/mavlink/in") -> None:
        """A received chunk exactly as read (a datagram, or any piece of a byte stream); *ignored*:
        why it was not decoded; *t_mono_s*: its wall-clock receive time (a real link); *topic*:
        ``/mavlink/in`` for the vehicle's link, ``/reference/in`` for a live reference stream's."""
        msg: dict[str, Any] = {"t_rx_s": t_rx_s, "datagram": bool(datagram), "len": len(data),
                               "data": base64.b64encode(data).decode("ascii")}
        if ignored is not None:
            msg["ignored"] = ignored
        if t_mono_s is not None:
            msg["t_mono_s"] = t_mono_s
        self._write(topic, S.MAVLINK_IN, t_rx_s, msg)

    def outbound_frame(self, t_s: float, data: bytes) -> None:
        self._write("/mavlink/out", S.MAVLINK_OUT, t_s,
                    {"t_s": t_s, "len": len(data), "data": base64.b64encode(data).decode("ascii")})

    def state(self, t_s: float, st: VehicleState, *, topic: str = "/vehicle/state", pose: bool = True) -> None:
        """The state (ENU/FLU) and, with *pose*, ``/vehicle/pose`` + ``/tf`` for Foxglove's 3D panel."""
        self._write(topic, S.VEHICLE_STATE, t_s,
                    {"t_s": t_s, "pos_enu_m": _xyz(st.pos_enu_m), "vel_enu_m_s": _xyz(st.vel_enu_m_s),
                     "euler_rad": _euler(st.euler_rad), "euler_rate_rad_s": _euler(st.euler_rate_rad_s),
                     "rotor_gyro_rad_s": st.rotor_gyro_rad_s})
        if pose:
            p, e = st.pos_enu_m, st.euler_rad
            if not all(math.isfinite(v) for v in (*p, *e)):
                self.skipped_non_finite_pose += 1
                return
            w, x, y, z = frames.quat_from_euler(*e)
            # Built as text (both share it): every value is finite here, and repr(float) is JSON.
            r = float.__repr__
            ns = round(t_s * 1e9) if 0.0 < t_s < 1.0e10 else 0
            stamp = f'"timestamp":{{"sec":{ns // 1_000_000_000},"nsec":{ns % 1_000_000_000}}}'
            pos = f'{{"x":{r(float(p[0]))},"y":{r(float(p[1]))},"z":{r(float(p[2]))}}}'
            q = f'{{"x":{r(x)},"y":{r(y)},"z":{r(z)},"w":{r(w)}}}'
            self._write("/vehicle/pose", S.POSE_IN_FRAME, t_s,
                        f'{{{stamp},"frame_id":"world","pose":{{"position":{pos},"orientation":{q}}}}}'.encode())
            self._write("/tf", S.FRAME_TRANSFORM, t_s,
                        f'{{{stamp},"parent_frame_id":"world","child_frame_id":"base_link","translation":{pos},'
                        f'"rotation":{q}}}'.encode())

    def control(self, t_s: float, out: ControlOutput, ref: Reference, *, topic: str = "/control/signals") -> None:
        """One controller step: output, internal signals, and the reference it was given."""
        sg = out.signals
        msg: dict[str, Any] = {
            "t_s": t_s, "thrust_n": out.thrust_n, "thrust_norm": out.thrust_norm,
            "body_rates_flu_rad_s": _pqr(out.body_rates_flu_rad_s),
            "ref": _ch(sg.ref), "ref_rate": _ch(sg.ref_rate), "ref_acc": _ch(sg.ref_acc),
            "e1": _ch(sg.e1), "e2": _ch(sg.e2), "s": _ch(sg.s), "delta_hat": _ch(sg.delta_hat), "d_hat": _ch(sg.d_hat),
            "euler_desired_rad": _euler(sg.euler_desired_rad),
            "u_xy_cmd": {"x": sg.u_xy_cmd[0], "y": sg.u_xy_cmd[1]},
            "u_xy_applied": {"x": sg.u_xy_applied[0], "y": sg.u_xy_applied[1]},
            "thrust_demand_n": sg.thrust_demand_n, "thrust_saturated": bool(sg.thrust_saturated),
            "tilt_saturated": bool(sg.tilt_saturated), "attitude_saturated": bool(sg.attitude_saturated),
            "drag_1_s": sg.drag_1_s, "reference": reference_dict(ref),
        }
        if out.u_attitude is not None:
            ua = out.u_attitude
            msg["u_attitude"] = {"u2": ua[0], "u3": ua[1], "u4": ua[2]}
        self._write(topic, S.CONTROL_SIGNALS, t_s, msg)

    def setpoint(self, t_s: float, thrust_norm: float, body_rates_frd_rad_s: tuple[float, float, float],
                 time_boot_ms: int, *, topic: str = "/setpoint") -> None:
        """A setpoint as sent (thrust 0..1, body rates FRD). Other topics: recorded / vehicle setpoints."""
        self._write(topic, S.SETPOINT, t_s,
                    {"t_s": t_s, "time_boot_ms": int(time_boot_ms), "thrust_norm": thrust_norm,
                     "body_rates_frd_rad_s": _pqr(body_rates_frd_rad_s)})

    def reference(self, t_s: float, ref: Reference, *, topic: str = "/control/reference") -> None:
        """One step of an output stage without a law (the autopilot's own position control): its reference."""
        self._write(topic, S.REFERENCE_STEP, t_s, {"t_s": t_s, "reference": reference_dict(ref)})

    def position_target(self, t_s: float, time_boot_ms: int, coordinate_frame: int, type_mask: int,
                        pos_ned_m: tuple[float, float, float], vel_ned_m_s: tuple[float, float, float],
                        acc_ned_m_s2: tuple[float, float, float], yaw_ned_rad: float, yaw_rate_ned_rad_s: float,
                        *, topic: str = "/position_target") -> None:
        """A SET_POSITION_TARGET_LOCAL_NED as sent (NED, MAV_FRAME_LOCAL_NED)."""
        self._write(topic, S.POSITION_TARGET, t_s,
                    {"t_s": t_s, "time_boot_ms": int(time_boot_ms), "coordinate_frame": int(coordinate_frame),
                     "type_mask": int(type_mask), "pos_ned_m": _xyz(pos_ned_m), "vel_ned_m_s": _xyz(vel_ned_m_s),
                     "acc_ned_m_s2": _xyz(acc_ned_m_s2), "yaw_ned_rad": yaw_ned_rad,
                     "yaw_rate_ned_rad_s": yaw_rate_ned_rad_s})

    def event(self, t_s: float, kind: str, text: str) -> None:
        self._write("/events", S.EVENT, t_s, {"t_s": t_s, "kind": str(kind), "text": str(text)})

    def tick(self, t_s: float, state_time_s: float, phase: str, *, reset: bool = False, step: bool | None = None,
             target_system: int | None = None, trigger: str | None = None, t_mono_s: float | None = None) -> None:
        """One daemon control tick (see :mod:`offboard.replay.mcap_replay` for the contract)."""
        msg: dict[str, Any] = {"t_s": t_s, "state_time_s": state_time_s, "phase": str(phase), "reset": bool(reset)}
        if step is not None:
            msg["step"] = bool(step)
        if target_system is not None:
            msg["target_system"] = int(target_system)
        if trigger is not None:
            msg["trigger"] = trigger
        if t_mono_s is not None:
            msg["t_mono_s"] = t_mono_s
        self._write("/daemon/tick", S.TICK, t_s, msg)

    def series(self, t_s: float, topic: str, values: Mapping[str, float]) -> None:
        """A row of numbers on *topic*; the schema is built from the first row's keys, which every
        later row on the topic must repeat (a ``ValueError`` otherwise). Booleans become 0/1."""
        keys = tuple(values)
        known = self._series_keys.get(topic)
        if known is None:
            if topic in self._channels or topic in S.CHANNELS_BY_TOPIC:
                raise ValueError(f"series topic {topic!r} is taken by another channel")
            if "t_s" in keys:
                raise ValueError("series: 't_s' is added by the recorder; do not pass it")
            self._series_keys[topic] = keys
            self._channel(topic, S.series_schema(topic, keys))
        elif known != keys:
            raise ValueError(f"series {topic!r}: keys {keys} differ from the first row's {known}")
        msg = {"t_s": t_s}
        for k, v in values.items():
            msg[k] = float(v)
        self._write(topic, {}, t_s, msg)  # the channel is registered above

    def copy(self, topic: str, schema: dict[str, Any], t_s: float, msg: dict[str, Any] | bytes) -> None:
        """Write an already-built message on *topic* with *schema*: a dict, or JSON bytes as read
        from another recording on a channel with the same schema (written as they are)."""
        self._write(topic, schema, t_s, msg)

    def attach(self, name: str, media_type: str, data: bytes) -> None:
        """An extra attachment (e.g. the mission file)."""
        if not self._closed:
            self._w.add_attachment(create_time=time.time_ns(), log_time=self._last_ns, name=name,
                                   media_type=media_type, data=data)
