"""Fuzzing of every inbound path with hypothesis (bounded; the long runs are ``fuzz/fuzz_inbound.py``
under atheris). The checks themselves are in ``fuzz/inbound.py``, shared with atheris.

Contract: the MAVLink codec never raises and counts every frame it drops; no non-finite or
out-of-limit setpoint ever leaves the daemon, and non-finite telemetry does not stop a flight; the
mock vehicle's handlers never raise and no non-finite command reaches its physics; the log readers
give a report or a ``LogError``; the configuration loaders give a value or a ``ConfigError``; and a
lockstep flight with a peer spraying malformed and NaN frames at both ends still completes.
"""

from __future__ import annotations

import asyncio
import math
import socket
import sys
from pathlib import Path
from typing import Any

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "fuzz"))
import inbound  # noqa: E402

from offboard.conf import ConfigError, read_yaml  # noqa: E402
from offboard.mavlink.codec import MavCodec, mavlink  # noqa: E402
from offboard.mavlink.signing import signing_timestamp  # noqa: E402

SHARED_LOGS = ROOT.parent / "shared" / "logs"
FAST = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                       HealthCheck.function_scoped_fixture])
KNOWN_IDS = sorted(mavlink.mavlink_map)
TELEMETRY = (30, 31, 32, 331, 0, 245, 2, 253)  # what the daemon's assembler reads

floats = st.one_of(st.sampled_from(inbound.SPECIAL_FLOATS), st.floats(), st.floats(-10, 10))


@st.composite
def field_values(draw: Any, msg_id: int) -> bytes:
    """A payload of *msg_id* with every item drawn (floats: NaN, ±inf, huge, anything)."""
    def value(ch: str, n: int) -> Any:
        if ch == "s":
            return draw(st.binary(max_size=n))
        if ch in "fd":
            return draw(floats)
        lo, hi = inbound.INT_RANGES.get(ch, (0, 255))
        return draw(st.one_of(st.sampled_from([lo, hi, 0, 1]), st.integers(lo, hi)))
    return inbound.payload(msg_id, value)


@st.composite
def frames(draw: Any, ids: Any = None, sysid: Any = None) -> bytes:
    """A valid frame (CRC right) of a known id with drawn values: MAVLink 1 or 2, signed or not."""
    msg_id = draw(ids if ids is not None else st.one_of(st.sampled_from(inbound.INTERESTING_IDS),
                                                        st.sampled_from(KNOWN_IDS)))
    body = draw(field_values(msg_id))
    key = draw(st.sampled_from([None, None, inbound.KEY, bytes(32)]))
    return inbound.frame(msg_id, body, seq=draw(st.integers(0, 255)),
                         sysid=draw(sysid if sysid is not None else st.sampled_from([1, 1, 2, 0, 255])),
                         compid=draw(st.sampled_from([1, 0, 190])), v1=draw(st.booleans()) and key is None,
                         key=key, timestamp=draw(st.integers(0, 2**48 - 1)), trim=draw(st.booleans()))


@st.composite
def unknown_frames(draw: Any) -> bytes:
    """A frame with a valid CRC (for some CRC_EXTRA) of a message id the dialect does not know."""
    msg_id = draw(st.integers(0, 2**24 - 1).filter(lambda i: i not in mavlink.mavlink_map))
    return inbound.frame(msg_id, draw(st.binary(min_size=1, max_size=255)), crc_extra=draw(st.integers(0, 255)),
                         v1=draw(st.booleans()) and msg_id < 256)


@st.composite
def mutated(draw: Any, base: Any) -> bytes:
    """*base* with bytes overwritten, cut, or doubled."""
    data = bytearray(draw(base))
    for _ in range(draw(st.integers(0, 4))):
        op = draw(st.integers(0, 3))
        if op == 0 and data:
            data[draw(st.integers(0, len(data) - 1))] = draw(st.integers(0, 255))
        elif op == 1:
            data = data[:draw(st.integers(0, len(data)))]
        elif op == 2 and data:
            i = draw(st.integers(0, len(data) - 1))
            data[i:i] = draw(st.binary(max_size=8))
        else:
            data = data + bytes(data)
    return bytes(data)


chunk_data = st.one_of(st.binary(max_size=400), frames(), unknown_frames(), mutated(frames()),
                       st.lists(frames(), min_size=2, max_size=5).map(b"".join))
chunks = st.lists(st.tuples(chunk_data, st.booleans()), max_size=8)


# ----------------------------------------------------------------------------------------------- (a) codec
@FAST
@given(chunks)
def test_codec_never_raises_and_counts_what_it_drops(cs: list[tuple[bytes, bool]]) -> None:
    inbound.check_codec(cs)


@FAST
@given(frames(sysid=st.just(1)))
def test_a_valid_unsigned_frame_decodes_to_its_message(data: bytes) -> None:
    if data[0] == 0xFD and data[2] & 0x01:
        return  # signed: the next test
    plain, strict, mixed = inbound.new_codecs()
    msg_id = data[5] if data[0] == 0xFE else int.from_bytes(data[7:10], "little")
    for codec in (plain, mixed):
        out = codec.decode(data, True)
        assert [m.get_msgId() for m in out] == [msg_id] and codec.stats.frames_bad == 0
    out = strict.decode(data, True)
    if msg_id in (109,):  # RADIO_STATUS may come unsigned
        assert len(out) == 1
    else:
        assert out == [] and strict.stats.bad_reasons == {"unsigned": 1}


@FAST
@given(st.sampled_from(KNOWN_IDS).flatmap(lambda i: st.tuples(st.just(i), field_values(i))))
def test_signed_frames_pass_with_the_key_only(item: tuple[int, bytes]) -> None:
    msg_id, body = item
    ts = signing_timestamp() + 1000
    good = inbound.frame(msg_id, body, key=inbound.KEY, timestamp=ts)
    forged = inbound.frame(msg_id, body, key=bytes(32), timestamp=ts)
    _, strict, mixed = inbound.new_codecs()
    for codec in (strict, mixed):
        assert [m.get_msgId() for m in codec.decode(good, True)] == [msg_id]
        assert codec.decode(forged, True) == []
        assert codec.stats.bad_reasons == {"bad signature": 1}


@FAST
@given(frames(), st.data())
def test_bad_crc_truncated_and_unknown_frames_are_dropped_and_counted(data: bytes, draw: Any) -> None:
    bad = bytearray(data)
    bad[-1 if not (data[0] == 0xFD and data[2] & 1) else -14] ^= 1 << draw.draw(st.integers(0, 7))
    cut = data[:draw.draw(st.integers(1, len(data) - 1))]
    unknown = draw.draw(unknown_frames())
    for frame_ in (bytes(bad), cut, unknown):
        codec = MavCodec(255, 190)
        assert codec.decode(frame_, datagram=True) == []
        cs = codec.stats
        # An unknown id is counted as such (its CRC cannot be checked), everything else as bad.
        assert (cs.frames_unknown, cs.frames_bad) == ((1, 0) if frame_ is unknown else (0, 1)), (frame_.hex(), cs)
        assert cs.frames_ok == 0
    # Whole frames back to back are all decoded, also behind the garbage (which is counted).
    if not (data[0] == 0xFD and data[2] & 1):
        codec = MavCodec(255, 190)
        assert len(codec.decode(data * 3, True)) == 3
        assert len(codec.decode(b"\x00\x01garbage" + data, True)) == 1 and codec.stats.frames_bad >= 1


# ----------------------------------------------------------------------------------------------- (b) daemon
telemetry_frames = st.lists(st.one_of(frames(ids=st.sampled_from(TELEMETRY), sysid=st.just(1)),
                                      frames(sysid=st.sampled_from([1, 2]))), max_size=12)


@FAST
@given(telemetry_frames)
def test_daemon_sends_only_safe_setpoints_whatever_the_telemetry(fs: list[bytes]) -> None:
    codec = MavCodec(255, 190)
    msgs = [m for f in fs for m in codec.decode(f, True)]
    inbound.check_daemon(msgs)


def _message(msg_id: int, values: list[Any]) -> Any:
    m = mavlink.mavlink_map[msg_id](*values)
    m._header.srcSystem, m._header.srcComponent = 1, 1
    return m


huge = st.one_of(st.sampled_from([math.nan, math.inf, -math.inf, 1e308, -1e308, 1e30, -1e-300]), st.floats())


@FAST
@given(st.lists(st.tuples(st.sampled_from([30, 31, 32]), st.lists(huge, min_size=7, max_size=7),
                          st.integers(-2**40, 2**40)), min_size=1, max_size=10))
def test_daemon_with_out_of_wire_range_field_values(items: list[tuple[int, list[float], int]]) -> None:
    """Field values beyond what the wire can carry (1e308, negative times): the daemon's last line
    of defence still lets nothing unsafe out."""
    msgs = []
    for msg_id, v, t in items:
        if msg_id == 30:
            msgs.append(_message(30, [t, *v[:6]]))
        elif msg_id == 31:
            msgs.append(_message(31, [t, *v[:4], *v[4:7], [0.0] * 4]))
        else:
            msgs.append(_message(32, [t, *v[:6]]))
    inbound.check_daemon(msgs)


@FAST
@given(st.lists(st.tuples(st.sampled_from([30, 31, 32, 331]), st.data()), min_size=1, max_size=8))
def test_non_finite_telemetry_does_not_stop_a_flight(items: list[tuple[int, Any]]) -> None:
    """Telemetry with a NaN or inf field is dropped and counted; the flight goes on (a setpoint per
    tick, the law not stopped) on the last good state."""
    msgs = []
    for msg_id, data in items:
        def value(ch: str, n: int, data: Any = data) -> Any:
            # Integers 1: ODOMETRY frame_id LOCAL_NED (read), times 1 ms.
            return data.draw(st.sampled_from([math.nan, math.inf, -math.inf])) if ch == "f" else 1
        body = inbound.payload(msg_id, value)
        msgs.extend(MavCodec(255, 190).decode(inbound.frame(msg_id, body, trim=False), True))
    d, conn = inbound.flying_daemon()
    sent0 = len(conn.sent)
    # Hold the state time: the ticks stay within the staleness limit of the last good sample.
    for m in msgs:
        d.on_message(m, 0.0)
        d.step(1.008)
    assert d.supervisor.pending is None
    assert len(conn.sent) - sent0 == len(msgs)
    assert sum(d.assembler.stats.non_finite.values()) == len(msgs)
    assert inbound.assert_setpoints_safe(conn.sent, d.output.max_rates) == len(conn.sent)


# ----------------------------------------------------------------------------------------------- (c) mock
@pytest.fixture(scope="module", params=["px4", "ardupilot"])
def mock(request: Any) -> Any:
    h = inbound.MockHarness(request.param)
    yield h
    h.close()


mock_chunks = st.lists(st.one_of(st.binary(max_size=300), frames(sysid=st.sampled_from([245, 1, 2])),
                                 unknown_frames(), mutated(frames()),
                                 st.lists(frames(), min_size=2, max_size=4).map(b"".join)), max_size=8)


@settings(max_examples=50, deadline=None, suppress_health_check=list(HealthCheck))
@given(mock_chunks)
def test_mock_handles_any_frames(mock: Any, cs: list[bytes]) -> None:
    mock.feed(cs)


@settings(max_examples=20, deadline=None, suppress_health_check=list(HealthCheck))
@given(st.lists(frames(sysid=st.just(245)), min_size=1, max_size=6))
def test_mock_counts_every_bad_frame(mock: Any, fs: list[bytes]) -> None:
    bad = []
    for f in fs:
        b = bytearray(f)
        b[-1 if not (f[0] == 0xFD and f[2] & 1) else -14] ^= 0x10
        bad.append(bytes(b))
    before = mock.veh.counters.bad_frames
    mock.feed(bad)
    assert mock.veh.counters.bad_frames - before == len(bad)


def test_an_old_grant_does_not_swallow_the_marker_of_the_newest() -> None:
    """Regression (found by the mock fuzzer): a grant older than the newest one still ahead was
    taken as that one's marker, so the mock ran to the newest grant without yielding to the event
    loop (a grant of hours froze it) and never sent its marker."""
    h = inbound.MockHarness("px4")
    try:
        codec = MavCodec(245, 190)
        h.feed([codec.encode(codec.mav.system_time_encode(0, 40))])
        assert h.veh.t_us == 40_000
        markers: list[int] = []
        h.veh.links[0]._tx = lambda data: markers.extend(
            m.time_boot_ms for m in MavCodec(255, 0).decode(data, True) if m.get_type() == "SYSTEM_TIME")
        # The newest grant far ahead, then a stale one: the mock answers the stale one at once ...
        h.veh.lockstep.on_grant_ms(3_600_000)
        h.veh.lockstep.on_grant_ms(10)
        assert h.veh.lockstep.marker_for != 3_600_000_000
        # ... and goes on in batches, yielding between them (each feed turns the loop a few times).
        h.feed([])
        assert h.veh.t_us < 1_000_000
    finally:
        h.close()


# ----------------------------------------------------------------------------------------------- (d) logs
def _shared(name: str) -> bytes:
    path = SHARED_LOGS / name
    if not path.exists():
        pytest.skip(f"{path} not present")
    return path.read_bytes()


def _splice(base: bytes, draw: Any) -> bytes:
    data = bytearray(base)
    for _ in range(draw.draw(st.integers(1, 6))):
        op = draw.draw(st.integers(0, 3))
        i = draw.draw(st.integers(0, max(0, len(data) - 1)))
        if op == 0:
            data[i:i + 8] = draw.draw(st.binary(min_size=1, max_size=8))
        elif op == 1:
            data = data[:i]
        elif op == 2:
            data[i:i] = draw.draw(st.binary(max_size=32))
        else:
            data[i:i + 4] = draw.draw(st.sampled_from([b"\xff\xff\xff\xff", b"\x00\x00\x00\x00", b"\xfd\xfe\xfd\xfe"]))
    return bytes(data)


LOGS = settings(max_examples=40, deadline=None, suppress_health_check=list(HealthCheck))


@LOGS
@given(st.data())
def test_tlog_mutated_from_a_real_log(draw: Any) -> None:
    base = _shared("arducopter-flight.tlog")
    start = draw.draw(st.integers(0, len(base) // 4096 - 4)) * 4096
    inbound.check_tlog(_splice(base[start:start + 8192], draw))


@LOGS
@given(st.lists(st.tuples(st.integers(0, 2**64 - 1), chunk_data), max_size=30), st.booleans())
def test_tlog_of_random_frames(items: list[tuple[int, bytes]], monotonic: bool) -> None:
    t0 = 1_700_000_000_000_000
    out = b""
    for k, (ts, data) in enumerate(items):
        out += (t0 + 4000 * k if monotonic else ts).to_bytes(8, "big") + data
    inbound.check_tlog(out or b"\x00")


@pytest.fixture(scope="module")
def recording(tmp_path_factory: Any) -> bytes:
    path = inbound.make_recording(tmp_path_factory.mktemp("rec") / "flight.mcap")
    from offboard.replay.mcap_replay import replay_recording

    report = replay_recording(path, None)
    assert report["states"] == 40 and report["problems"] == []  # a valid recording to start from
    return path.read_bytes()


@LOGS
@given(st.data())
def test_mcap_mutated_from_a_recording(recording: bytes, draw: Any) -> None:
    inbound.check_mcap(_splice(recording, draw))


@LOGS
@given(st.data())
def test_ulog_mutated_from_a_real_log(draw: Any) -> None:
    base = _shared("px4-cubeorange-small.ulg")[:32768]
    inbound.check_ulog(_splice(base, draw))


@pytest.fixture(scope="module")
def dataflash_logs(tmp_path_factory: Any) -> tuple[bytes, bytes]:
    from offboard.replay.synthetic_dataflash import write_synthetic_dataflash

    d = tmp_path_factory.mktemp("df")
    write_synthetic_dataflash(d / "s.bin", duration_s=3.0, gap=(1.0, 1.6))
    write_synthetic_dataflash(d / "s.log", duration_s=1.0, gap=(0.3, 0.5), text=True)
    return (d / "s.bin").read_bytes(), (d / "s.log").read_bytes()


class _Hang(Exception):
    pass


def _within(seconds: int, fn: Any, *args: Any) -> None:
    """Run *fn*; a reader that stops advancing (pymavlink's DFReader can loop forever) is a finding."""
    import signal

    def alarm(*_: Any) -> None:
        raise _Hang(f"no result after {seconds} s")

    old = signal.signal(signal.SIGALRM, alarm)
    signal.alarm(seconds)
    try:
        fn(*args)
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


@LOGS
@given(st.data())
def test_dataflash_mutated_from_a_synthetic_log(dataflash_logs: tuple[bytes, bytes], draw: Any) -> None:
    binary, text = dataflash_logs
    is_text = draw.draw(st.booleans())
    _within(60, inbound.check_dataflash, _splice(text if is_text else binary, draw), is_text)


@LOGS
@given(st.data())
def test_dataflash_mutated_from_the_real_log(draw: Any) -> None:
    path = ROOT.parent / "shared" / "sitl" / "ardupilot-hil-session.BIN"
    if not path.exists():
        pytest.skip(f"{path} not present")
    with open(path, "rb") as fh:
        base = fh.read(49152)  # the FMTs and the first tenth of a second of the flight
    _within(60, inbound.check_dataflash, _splice(base, draw))


# ----------------------------------------------------------------------------------------------- (e) yaml
yaml_values = st.recursive(
    st.one_of(st.none(), st.booleans(), st.integers(), st.floats(), st.text(max_size=12),
              st.sampled_from(["robust", "pid", "px4", "ardupilot", "paper-quad", "hover", "figure8"])),
    lambda children: st.one_of(st.lists(children, max_size=4),
                               st.dictionaries(st.sampled_from(["daemon", "controller", "vehicle", "rate_hz",
                                                                "segments", "kind", "mission", "time", "link",
                                                                "variant", "gains", "name", "x"]) | st.text(max_size=6),
                                               children, max_size=4)),
    max_leaves=20)
yaml_text = st.one_of(st.text(max_size=300), st.binary(max_size=200),
                      st.sampled_from(sorted(str(p) for p in (ROOT / "config").rglob("*.yaml"))).map(
                          lambda p: Path(p).read_bytes()))
set_exprs = st.lists(st.tuples(st.sampled_from(["daemon.rate_hz", "controller.variant", "vehicle", "x", "a.b.c",
                                                "", "mission", "time.speedup"]),
                               st.text(max_size=20)).map(lambda kv: f"{kv[0]}={kv[1]}"), max_size=3)


@settings(max_examples=60, deadline=None)
@given(st.one_of(yaml_values.map(lambda v: yaml.safe_dump(v).encode()), yaml_text), set_exprs)
def test_yaml_loaders_raise_only_config_error(text: bytes | str, sets: list[str]) -> None:
    inbound.check_yaml(text.encode("utf-8", "surrogatepass") if isinstance(text, str) else text, sets)


@pytest.mark.parametrize("text", [b"a: 2001-13-01\n", b"\xff\xfe a: 1\n", b"[" * 1200, b"[" * 100 + b"]" * 100,
                                  b"a: &a [*a]\n", b"a: &a {b: *a}\n", b"daemon: {rate_hz: " + b"9" * 400 + b"}\n"],
                         ids=["bad-date", "not-utf8", "deep", "nested", "alias-loop", "alias-loop-map", "huge-int"])
def test_yaml_regressions(tmp_path: Path, text: bytes) -> None:
    """Found by the fuzzer: each raised something other than ConfigError (ValueError from PyYAML's
    date constructor, UnicodeDecodeError, RecursionError, OverflowError from float(10**400))."""
    if len(text) < 1000:  # (the deep one only once below: PyYAML takes a while to overflow the stack)
        inbound.check_yaml(text, [f"x.y={text[:40].decode('latin-1')}"])
    path = tmp_path / "c.yaml"
    path.write_bytes(text)
    if b"rate_hz" not in text:
        with pytest.raises(ConfigError):
            read_yaml(path)


# ----------------------------------------------------------------------------------------------- (f) flight
@pytest.mark.parametrize("pinned", [False, True], ids=["any-address", "vehicle-address-pinned"])
async def test_a_flight_under_a_stream_of_malformed_frames_completes(pinned: bool) -> None:
    """A lockstep demo flight while a peer sprays both ends with garbage, bad CRCs, truncated and
    unknown frames, NaN telemetry (as the vehicle, sysid 1), valid frames from other systems, NaN
    setpoints and stale grants: the flight completes and every setpoint sent is safe. With the
    vehicle's address pinned (the default) nothing the peer sends the daemon is decoded — every
    datagram is counted, those claiming sysid 1 apart; without (``pin_vehicle_address: false``, or a
    spoofer at the vehicle's address) the daemon decodes it all and drops what is bad."""
    import random

    from offboard.demo import run_demo

    rng = random.Random(1)
    sent: list[Any] = []
    peer = MavCodec(1, 1)
    other = MavCodec(7, 1)
    gcs = MavCodec(245, 190)
    nan = math.nan
    injected = [0, 0]

    def to_daemon() -> bytes:
        k = rng.randrange(7)
        if k == 0:
            return rng.randbytes(rng.randrange(1, 300))
        if k == 1:
            f = bytearray(peer.encode(peer.mav.attitude_encode(1, 0, 0, 0, 0, 0, 0)))
            f[-1] ^= 0xFF
            return bytes(f)
        if k == 2:
            return peer.encode(peer.mav.local_position_ned_encode(1, nan, 0, -2, 0, 0, 0))[:rng.randrange(1, 20)]
        if k == 3:
            return inbound.frame(rng.randrange(20000, 40000), rng.randbytes(20), crc_extra=rng.randrange(256))
        if k == 4:
            return peer.encode(rng.choice([peer.mav.attitude_encode(10**6, nan, 0, 0, 0, 0, math.inf),
                                           peer.mav.local_position_ned_encode(10**6, 0, 0, -math.inf, 0, 0, 0),
                                           peer.mav.attitude_quaternion_encode(10**6, nan, 0, 0, 0, 0, 0, 0)]))
        if k == 5:  # another system's telemetry, any values: ignored (not the target)
            return other.encode(other.mav.local_position_ned_encode(rng.randrange(2**32), 1e30, -5, 3, 0, 0, 0))
        return peer.encode(peer.mav.attitude_encode(10**6, 0, nan, 0, 0, 0, 0)) * 3 + b"\xfd\x09"  # joined, cut

    def to_mock() -> bytes:
        k = rng.randrange(5)
        if k == 0:
            return rng.randbytes(rng.randrange(1, 300))
        if k == 1:
            return gcs.encode(gcs.mav.set_attitude_target_encode(0, 1, 1, 128, [1, 0, 0, 0], nan, 0, 0, 0.5))
        if k == 2:
            return gcs.encode(gcs.mav.command_long_encode(1, 1, 400, 0, nan, nan, 0, 0, 0, 0, 0))[:-3]
        if k == 3:
            return gcs.encode(gcs.mav.system_time_encode(0, 0))  # a stale grant: answered, not followed
        return inbound.frame(rng.randrange(20000, 40000), rng.randbytes(30), sysid=245)

    async def spray(daemon: Any, mock: Any, p_vehicle: int) -> None:
        conn = daemon.link.conn
        send = conn.send

        def recording_send(msg: Any) -> bytes:
            sent.append(msg)
            return send(msg)

        conn.send = recording_send
        p_daemon = conn.transport.local_address[1]
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            while True:
                sock.sendto(to_daemon(), ("127.0.0.1", p_daemon))
                sock.sendto(to_mock(), ("127.0.0.1", p_vehicle))
                injected[0] += 1
                await asyncio.sleep(0.002)
        finally:
            sock.close()

    run = await run_demo("px4", sets=["mission=hover-3m", f"offboard.daemon.pin_vehicle_address={str(pinned).lower()}"],
                         during=spray, link="udp")  # sprayed at both UDP ports
    m = run.metrics
    assert m["ok"], (m["reason"], m["events"][-10:])
    assert m["disarmed"] and m["landed"]
    assert injected[0] > 50
    stats = run.result.link_stats
    if pinned:
        assert stats.other_address_chunks > injected[0] // 2 and stats.other_address_vehicle_frames > 10
        assert stats.telemetry_non_finite == {} and stats.filtered_by_system.get(7, 0) > 0
    else:
        assert sum(stats.codec_bad.values()) > 10 and sum(stats.telemetry_non_finite.values()) > 0
        assert stats.other_address_chunks == 0
    assert stats.other_system > 0
    assert run.mock.counters.bad_frames > 10
    assert run.mock.counters.ignored_setpoints  # the NaN setpoints, ignored
    assert inbound.assert_setpoints_safe(sent, (run.settings.controller.limits.max_roll_rate_rad_s,
                                                run.settings.controller.limits.max_pitch_rate_rad_s,
                                                run.settings.controller.limits.max_yaw_rate_rad_s)) > 100
    rows = run.result.record.rows
    assert all(math.isfinite(v) for k in ("thrust_norm", "p_rad_s", "q_rad_s", "r_rad_s") for v in rows[k])
