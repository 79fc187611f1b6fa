"""The MAVLink dialect (offboard/mavlink/dialect.py) and the real SITL recordings in ../shared/sitl.

The four work-in-progress messages are built from ``wip_messages.xml`` the way pymavlink's own
generator builds its classes; that is checked here against every message pymavlink generated from
its shipped ``common.xml`` (the same parser, the same rules), and against the frames a real PX4
sent (their CRC only matches with the right CRC_EXTRA and field order).
"""

from __future__ import annotations

import base64
import collections
import random
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import ardupilotmega, common
from pymavlink.generator import mavparse

from offboard.mavlink.codec import MavCodec, _layout
from offboard.mavlink.dialect import ADDED, _build, mavlink
from offboard.recording import McapRecording
from offboard.replay.mcap_replay import replay_recording

SITL = Path(__file__).resolve().parents[2] / "shared" / "sitl"
PX4_WIP = {8: "LINK_NODE_STATUS", 380: "TIME_ESTIMATE_TO_TARGET", 410: "EVENT", 411: "CURRENT_EVENT_SEQUENCE"}


def _recordings(prefix: str = "") -> list[Path]:
    found = sorted(SITL.glob(f"{prefix}*.mcap")) if SITL.is_dir() else []
    if not found:
        pytest.skip(f"no {prefix}*.mcap in {SITL} (../shared/sitl is optional)")
    return found


def test_the_builder_reproduces_pymavlinks_generated_classes() -> None:
    """Every message of pymavlink's common.xml, built by dialect._build, has the wire layout and
    CRC_EXTRA of the class pymavlink generated for it."""
    xml = mavparse.MAVXML(str(Path(common.__file__).with_name("common.xml")), mavparse.PROTOCOL_2_0)
    assert len(xml.message) > 200
    for m in xml.message:
        ours, theirs = _build(m), mavlink.mavlink_map[m.id]
        for attr in ("msgname", "fieldnames", "ordered_fieldnames", "fieldtypes", "orders", "lengths",
                     "array_lengths", "crc_extra"):
            assert getattr(ours, attr) == getattr(theirs, attr), (m.name, attr)
        assert ours.unpacker.format == theirs.unpacker.format, m.name


def test_the_wip_messages_are_added_and_round_trip() -> None:
    assert {i: c.msgname for i, c in ADDED.items()} == PX4_WIP
    tx, rx = MavCodec(1, 1), MavCodec(255, 190)
    ev = ADDED[410](0, 0, 27825120, 17232, 5, 136, list(range(40)))
    (got,) = rx.decode(tx.encode(ev), True)
    assert got.get_type() == "EVENT" and got.arguments == list(range(40)) and got.id == 27825120
    assert MavCodec(1, 1).encode(ev) == bytes(ev.pack(MavCodec(1, 1).mav))  # the codec's packing = pack()
    assert rx.stats.frames_ok == 1 and rx.stats.frames_unknown == 0


@pytest.mark.parametrize("name, args", [
    ("heartbeat", (18, 8, 0, 0, 4)),
    ("set_attitude_target", (12345, 1, 1, 7, [1.0, 0.0, 0.0, 0.0], 0.1, -0.2, 0.3, 0.55)),
    ("command_long", (1, 1, 511, 0, 30.0, 10000.0, 0.0, 0.0, 0.0, 0.0, 0.0)),
    ("system_time", (0, 15000)),
    ("param_set", (1, 1, b"GUID_OPTIONS", 8.0, 6)),
    ("param_request_read", (1, 1, b"GUID_OPTIONS", -1)),
])
def test_what_we_send_is_the_same_bytes_in_ardupilotmega_and_common(name: str, args: tuple) -> None:
    ours = MavCodec(1, 191)
    frame = ours.encode(getattr(ours.mav, f"{name}_encode")(*args))
    for dialect in (ardupilotmega, common):
        mav = dialect.MAVLink(None, srcSystem=1, srcComponent=191)
        assert bytes(getattr(mav, f"{name}_encode")(*args).pack(mav)) == frame, dialect.__name__


def test_still_unknown_ids_are_counted_apart_from_bad_frames() -> None:
    from tests.test_fuzz import inbound  # the fuzz harness's frame builder

    rx = MavCodec(255, 190)
    free = next(i for i in range(50000, 1 << 24) if i not in mavlink.mavlink_map)
    unknown = inbound.frame(free, b"\x01\x02\x03", crc_extra=7)
    good = MavCodec(1, 1).encode(MavCodec(1, 1).mav.system_time_encode(0, 5))
    bad = bytearray(good)
    bad[-1] ^= 0x40
    assert [m.get_type() for m in rx.decode(unknown + good + bytes(bad), True)] == ["SYSTEM_TIME"]
    assert rx.stats.unknown_ids == {free: 1} and rx.stats.frames_unknown == 1
    assert rx.stats.bad_reasons == {"bad CRC": 1} and rx.stats.frames_bad == 1
    # The same through pymavlink's byte parser (a stream: the path TCP links take).
    stream = MavCodec(255, 190)
    out = stream.decode(b"\x00" + unknown + good + bytes(bad), False)
    assert [m.get_type() for m in out] == ["SYSTEM_TIME"] and stream.stats.unknown_ids == {free: 1}
    assert stream.stats.bad_reasons["bad CRC"] == 1


# -- the real SITL recordings (../shared/sitl, when present) ---------------------------------------------

def _decode_all(path: Path) -> tuple[MavCodec, collections.Counter[str]]:
    codec = MavCodec(255, 190)
    types: collections.Counter[str] = collections.Counter()
    for m in McapRecording(path).messages(["/mavlink/in"]):
        for msg in codec.decode(base64.b64decode(m.data["data"]), bool(m.data["datagram"])):
            types[msg.get_type()] += 1
    return codec, types


def test_real_px4_traffic_decodes_without_unknown_or_bad_frames() -> None:
    for path in _recordings("px4-"):
        codec, types = _decode_all(path)
        st = codec.stats
        assert st.frames_unknown == 0 and st.frames_bad == 0, (path.name, st.unknown_ids, st.bad_reasons)
        for name in (*PX4_WIP.values(), "CURRENT_MODE"):
            assert types[name] > 0, (path.name, name)


def test_real_ardupilot_traffic_decodes_only_its_console_text_as_bad() -> None:
    """ArduPilot SITL writes a few lines of console text on SERIAL0 before MAVLink starts
    ("Init Gyro**"): those bytes are the only thing not decoded."""
    for path in _recordings("ardupilot-"):
        codec, types = _decode_all(path)
        st = codec.stats
        assert st.frames_unknown == 0, (path.name, st.unknown_ids)
        assert set(st.bad_reasons) <= {"bad prefix"} and st.frames_bad <= 8, (path.name, st.bad_reasons)
        assert types["ATTITUDE"] > 1000 and types["LOCAL_POSITION_NED"] > 1000


@pytest.mark.parametrize("prefix", ["px4-sih-hover-2p5-30-robust", "ardupilot-takeoff-hover-robust"])
def test_real_recordings_still_replay_bit_for_bit(prefix: str) -> None:
    (path,) = _recordings(prefix)
    report = replay_recording(path)
    assert report["compared_setpoints"] > 1000
    assert report["max_abs_setpoint_diff"] == 0.0, report


def test_every_message_type_encodes_and_decodes_as_pymavlink_does() -> None:
    """The codec's own packing and unpacking (per-layout generated for messages with arrays and
    strings) against pymavlink's pack() and decode(), for every message of the dialect with random
    field values: the same bytes, and message objects with the same attributes, in the same order."""
    rng = random.Random(0)
    ours, peer = MavCodec(1, 1), MavCodec(2, 2)
    with_arrays = 0
    for cls in mavlink.mavlink_map.values():
        lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths, strict=True))
        args: list[object] = []
        for name, t in zip(cls.fieldnames, cls.fieldtypes, strict=True):
            n = lengths[name]

            def one(t: str = t) -> float | int:
                if t in ("float", "double"):
                    return rng.uniform(-1e3, 1e3)
                bits = int("".join(c for c in t if c.isdigit()) or 8)
                return rng.randrange(0, 2**bits) if t.startswith("u") else rng.randrange(-2**(bits - 1), 2**(bits - 1))
            if t == "char":
                args.append(bytes(rng.randrange(32, 127) for _ in range(rng.randrange(0, n + 1) if n else 1)))
            else:
                args.append([one() for _ in range(n)] if n else one())
        msg = cls(*args)
        ref_mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
        ref_mav.seq = ours.mav.seq
        ref = bytes(msg.pack(ref_mav))
        assert ours.encode(msg) == ref, cls.msgname
        (got,) = peer.decode(ref, True)
        want = mavlink.MAVLink(None).decode(bytearray(ref))
        assert {k: v for k, v in vars(got).items() if k != "_header"} == \
            {k: v for k, v in vars(want).items() if k != "_header"}, cls.msgname
        assert list(vars(got)) == list(vars(want)), cls.msgname  # the same attributes in the same order
        assert [type(v) for v in vars(got).values()] == [type(v) for v in vars(want).values()], cls.msgname
        assert vars(got._header) == vars(want._header), cls.msgname
        with_arrays += bool(_layout(cls).arrays)
    assert with_arrays > 50  # the generated flattening was exercised
