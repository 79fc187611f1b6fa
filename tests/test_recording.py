"""MCAP recorder and reader: schemas, every message valid, exact round trip, crash safety, damage."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import jsonschema
import pytest
from mcap.reader import make_reader
from mcap_checks import validate_recording

from offboard import __version__
from offboard.conf import to_plain
from offboard.control import make_controller
from offboard.control.types import Reference, VehicleState
from offboard.daemon.config import load_daemon_settings
from offboard.recording import McapRecording, Recorder
from offboard.recording import schemas as S

FOXGLOVE_TYPES = {"number", "integer", "boolean", "string", "object", "array"}


@pytest.fixture(scope="module")
def settings():
    return load_daemon_settings()


def _sample_outputs(settings):
    ctrl = make_controller(settings.controller, output="rates")
    st = VehicleState((1.0, 2.0, 3.0), (0.1, -0.2, 0.05), (0.02, -0.01, 1.2), (0.0, 0.01, -0.02))
    ref = Reference((1.5, 2.0, 3.5), 1.0, vel_enu_m_s=(0.1, 0.0, 0.0))
    outs = [ctrl.step(10.0 + 0.01 * k, st, ref) for k in range(3)]
    return st, ref, outs


def write_everything(path: Path, settings) -> dict[str, int]:
    """One recording with every channel kind, non-finite values included; returns counts by topic."""
    st, ref, outs = _sample_outputs(settings)
    with Recorder(path, metadata={"vehicle": "quad-x", "autopilot": "px4"}, config=to_plain(settings)) as rec:
        rec.inbound_frame(100.0, b"\xfd\x09\x00\x00\x00\x01\x01\x00\x00\x00", datagram=True)
        rec.inbound_frame(100.001, b"", datagram=False)
        rec.outbound_frame(100.002, b"\xfe\x00")
        rec.tick(10.0, -math.inf, "preroll")
        rec.tick(10.01, 10.0, "flying", reset=True, step=True, target_system=1)
        for k, out in enumerate(outs):
            rec.state(10.0 + 0.01 * k, st)
            rec.control(10.0 + 0.01 * k, out, ref)
            rec.setpoint(10.0 + 0.01 * k, 0.5, (0.1, -0.2, 0.3), 10_000 + 10 * k)
        rec.state(10.05, VehicleState((math.nan, 0.0, 1.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)))
        rec.setpoint(10.06, math.nan, (math.inf, 0.0, -math.inf), 10_060)
        rec.setpoint(10.07, 0.4, (0.0, 0.0, 0.0), 10_070, topic="/recorded/setpoint")
        rec.reference(10.08, ref)  # the autopilot's own position control: a step's reference, a target sent
        rec.position_target(10.08, 10_080, 1, 2048, (2.0, 1.5, -3.5), (0.0, 0.1, 0.0), (0.0, 0.0, 0.0),
                            math.pi / 2 - 1.0, math.nan)
        rec.event(10.1, "mode", "OFFBOARD (armed)")
        rec.series(10.2, "/paper/series", {"x_m": 1.0, "thrust_sat": True, "d_x": math.nan})
        rec.series(10.3, "/paper/series", {"x_m": 2.0, "thrust_sat": False, "d_x": 0.5})
        counts = dict(rec.counts)
    return counts


def test_schemas_are_valid_and_foxglove_compatible():
    def walk(schema, where):
        assert schema.get("type") in FOXGLOVE_TYPES, where  # one type, never ["number", "null"]
        if schema["type"] == "object":
            assert isinstance(schema["properties"], dict), where
            for name, sub in schema["properties"].items():
                walk(sub, f"{where}.{name}")
    for topic, schema in {**S.CHANNELS_BY_TOPIC, "series": S.series_schema("/a/b", ("x",))}.items():
        jsonschema.Draft202012Validator.check_schema(schema)
        walk(schema, topic)
    assert S.POSE_IN_FRAME["title"] == "foxglove.PoseInFrame"
    assert S.FRAME_TRANSFORM["title"] == "foxglove.FrameTransform"


def test_every_message_validates_against_its_channel_schema(tmp_path, settings):
    path = tmp_path / "all.mcap"
    counts = write_everything(path, settings)
    seen, rec = validate_recording(path)
    assert seen == counts
    # 4 states, 3 of them finite: the pose and the transform only for those.
    assert seen["/vehicle/state"] == 4 and seen["/vehicle/pose"] == 3 and seen["/tf"] == 3
    assert set(seen) == {"/mavlink/in", "/mavlink/out", "/daemon/tick", "/vehicle/state", "/vehicle/pose", "/tf",
                         "/control/signals", "/setpoint", "/recorded/setpoint", "/events", "/paper/series",
                         "/control/reference", "/position_target"}
    assert rec.problems == [] and not rec.truncated


def test_values_round_trip_exactly_and_non_finite_is_omitted(tmp_path, settings):
    path = tmp_path / "rt.mcap"
    write_everything(path, settings)
    rec = McapRecording(path)
    msgs = list(rec.messages())
    by = {}
    for m in msgs:
        by.setdefault(m.topic, []).append(m.data)
    _, _, outs = _sample_outputs(settings)
    sig = by["/control/signals"][2]
    assert sig["thrust_n"] == outs[2].thrust_n  # exact, not approximately
    assert tuple(sig["d_hat"][c] for c in S.CHANNELS) == outs[2].signals.d_hat
    assert sig["reference"]["vel_enu_m_s"] == {"x": 0.1, "y": 0.0, "z": 0.0}
    assert "u_attitude" not in sig  # rate-output mode has none
    bad_state = by["/vehicle/state"][3]
    assert bad_state["pos_enu_m"] == {"y": 0.0, "z": 1.0}
    bad_sp = by["/setpoint"][3]
    assert "thrust_norm" not in bad_sp and bad_sp["body_rates_frd_rad_s"] == {"q": 0.0}
    assert by["/daemon/tick"][0] == {"t_s": 10.0, "phase": "preroll", "reset": False}
    assert by["/control/reference"][0]["reference"] == sig["reference"]
    target = by["/position_target"][0]
    assert (target["coordinate_frame"], target["type_mask"], target["time_boot_ms"]) == (1, 2048, 10_080)
    assert target["pos_ned_m"] == {"x": 2.0, "y": 1.5, "z": -3.5} and "yaw_rate_ned_rad_s" not in target
    assert by["/paper/series"][0] == {"t_s": 10.2, "x_m": 1.0, "thrust_sat": 1.0}
    assert by["/mavlink/in"][1]["len"] == 0
    pose = by["/vehicle/pose"][0]
    q = pose["pose"]["orientation"]
    assert math.isclose(q["w"] ** 2 + q["x"] ** 2 + q["y"] ** 2 + q["z"] ** 2, 1.0)
    assert pose["timestamp"] == {"sec": 10, "nsec": 0} and pose["frame_id"] == "world"
    # File order is call order: sequence numbers 1..N.
    assert [m.sequence for m in msgs] == list(range(1, len(msgs) + 1))
    assert rec.metadata["offboard"]["version"] == __version__
    assert rec.metadata["offboard"]["vehicle"] == "quad-x"
    assert rec.config() == json.loads(json.dumps(to_plain(settings)))


def test_the_mcap_library_reads_the_summary_and_indexes(tmp_path, settings):
    path = tmp_path / "lib.mcap"
    counts = write_everything(path, settings)
    with open(path, "rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        assert summary.statistics.message_count == sum(counts.values())
        assert summary.chunk_indexes and all(ci.message_index_offsets for ci in summary.chunk_indexes)
        assert {s.name for s in summary.schemas.values()} >= {"foxglove.PoseInFrame", "offboard.ControlSignals"}
        assert all(s.encoding == "jsonschema" for s in summary.schemas.values())
        assert all(c.message_encoding == "json" for c in summary.channels.values())
        names = [a.name for a in reader.iter_attachments()]
        assert names == ["config.json"]
        n = sum(1 for _ in reader.iter_messages(topics=["/setpoint"]))
        assert n == counts["/setpoint"]


def test_close_is_idempotent_and_the_context_manager_closes_on_error(tmp_path):
    path = tmp_path / "err.mcap"
    with pytest.raises(RuntimeError), Recorder(path, metadata={}, config={"a": 1}) as rec:
        rec.event(1.0, "x", "y")
        raise RuntimeError("boom")
    assert rec.closed
    rec.close()
    rec.event(2.0, "late", "ignored")
    assert rec.dropped_after_close == 1
    r = McapRecording(path)
    assert [m.data["kind"] for m in r.messages()] == ["x"]
    assert not r.truncated and r.problems == []


def test_series_keys_must_not_change(tmp_path):
    with Recorder(tmp_path / "s.mcap") as rec:
        rec.series(0.0, "/s", {"a": 1.0})
        with pytest.raises(ValueError, match="differ"):
            rec.series(0.1, "/s", {"b": 1.0})
        with pytest.raises(ValueError, match="taken"):
            rec.series(0.1, "/setpoint", {"b": 1.0})


CHILD = textwrap.dedent("""
    import sys, time
    from offboard.recording import Recorder
    rec = Recorder(sys.argv[1], metadata={}, config={"k": 1}, chunk_size=1 << 30, flush_interval_s=0.2)
    n = 0
    last = rec._chunk_t0
    while True:
        n += 1
        rec.event(n * 0.001, "n", str(n))
        if rec._chunk_t0 != last:          # a chunk was closed and flushed to the OS
            last = rec._chunk_t0
            print(n, flush=True)
        time.sleep(0.0005)
""")


def test_sigkill_loses_at_most_the_open_chunk(tmp_path):
    path = tmp_path / "killed.mcap"
    proc = subprocess.Popen([sys.executable, "-c", CHILD, str(path)], stdout=subprocess.PIPE, text=True,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"})
    flushed = []
    try:
        deadline = time.monotonic() + 30
        while len(flushed) < 3 and time.monotonic() < deadline:
            line = proc.stdout.readline()
            if not line:
                break
            flushed.append(int(line))
        time.sleep(0.05)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
    assert len(flushed) == 3, "the writer never flushed by time"
    rec = McapRecording(path)
    ns = [int(m.data["text"]) for m in rec.messages()]
    assert rec.truncated and any("without a footer" in p or "truncated" in p for p in rec.problems)
    # Everything up to the last reported flush is there, in order, without holes.
    assert len(ns) >= flushed[-1]
    assert ns == list(range(1, len(ns) + 1))
    assert rec.config() == {"k": 1}


def test_reader_tolerates_truncated_and_corrupted_files(tmp_path, settings):
    path = tmp_path / "full.mcap"
    with Recorder(path, config=to_plain(settings), chunk_size=2000) as rec:  # many small chunks
        for k in range(300):
            rec.event(k * 0.01, "k", str(k))
    data = path.read_bytes()
    full = [m.data["text"] for m in McapRecording(path).messages()]
    assert len(full) == 300
    previous = 0
    for frac in (0.02, 0.1, 0.3, 0.5, 0.77, 0.95, 0.999):
        cut = tmp_path / f"cut{frac}.mcap"
        cut.write_bytes(data[:int(len(data) * frac)])
        rec = McapRecording(cut)
        got = [m.data["text"] for m in rec.messages()]
        assert rec.truncated and rec.problems
        assert got == full[:len(got)]  # a prefix: nothing invented, nothing reordered
        assert len(got) >= previous
        previous = len(got)
    assert previous > 250
    # A damaged chunk in the middle is skipped and reported; the chunks after it are still read.
    with open(path, "rb") as fh:
        chunks = make_reader(fh).get_summary().chunk_indexes
    assert len(chunks) > 5
    mid = chunks[len(chunks) // 2]
    bad = bytearray(data)
    at = mid.chunk_start_offset + mid.chunk_length - 40  # inside the chunk's (compressed) records
    bad[at:at + 16] = bytes(16)
    p = tmp_path / "bad.mcap"
    p.write_bytes(bytes(bad))
    rec = McapRecording(p)
    got = [m.data["text"] for m in rec.messages()]
    assert any("chunk at byte" in x for x in rec.problems), rec.problems
    assert not rec.truncated
    assert 200 < len(got) < 300 and got[-1] == "299"
    assert got == [x for x in full if x in set(got)]


def test_a_channel_defined_in_a_damaged_chunk_is_read_from_the_summary(tmp_path):
    """A closed file whose chunk defining a channel is damaged: the channel comes from the summary
    and its messages in the later chunks are still read (a file without a footer cannot do this)."""
    path = tmp_path / "late.mcap"
    with Recorder(path, chunk_size=2000) as rec:
        for k in range(100):
            rec.event(k * 0.01, "k", str(k))
        rec.series(1.0, "/late/series", {"x_m": 0.0})  # first defined in a later chunk
        for k in range(1, 200):
            rec.series(1.0 + k * 0.01, "/late/series", {"x_m": float(k)})
    data = path.read_bytes()
    with open(path, "rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        late_id = next(c.id for c in summary.channels.values() if c.topic == "/late/series")
        defining = next(ci for ci in summary.chunk_indexes if late_id in ci.message_index_offsets)
    assert defining is not summary.chunk_indexes[-1]
    bad = bytearray(data)
    at = defining.chunk_start_offset + defining.chunk_length - 40
    bad[at:at + 16] = bytes(16)
    p = tmp_path / "bad.mcap"
    p.write_bytes(bytes(bad))
    rec = McapRecording(p)
    got = [m.data["x_m"] for m in rec.messages(["/late/series"])]
    assert any("chunk at byte" in x for x in rec.problems)
    assert not any("unknown channel" in x for x in rec.problems)
    assert 100 < len(got) < 200 and got[-1] == 199.0 and got == sorted(got)


@pytest.mark.parametrize("content, message", [(b"", "empty file"), (b"hello world, not mcap", "bad magic")])
def test_reader_rejects_non_mcap(tmp_path, content, message):
    from offboard.recording import LogError

    p = tmp_path / "x.mcap"
    p.write_bytes(content)
    with pytest.raises(LogError, match=message):
        McapRecording(p)


def test_offboard_info_on_a_recording(tmp_path, settings, capsys):
    from offboard.cli import main

    path = tmp_path / "info.mcap"
    counts = write_everything(path, settings)
    assert main(["info", str(path)]) == 0
    text = capsys.readouterr().out
    assert "/control/signals" in text and "offboard.ControlSignals" in text
    assert "mode: OFFBOARD (armed)" in text and "controller.variant=robust" in text
    assert main(["info", "--json", str(path)]) == 0
    d = json.loads(capsys.readouterr().out)
    assert {k: v["messages"] for k, v in d["channels"].items()} == counts
    assert d["event_count"] == 1 and d["metadata"]["version"] == __version__
    assert d["duration_s"] == pytest.approx(100.002 - 10.0)  # log times are the t_s arguments
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(path.read_bytes()[:-200])
    assert main(["info", str(cut)]) == 2
    assert "truncated" in capsys.readouterr().err


def test_fast_writer_writes_the_same_bytes_as_the_mcap_library():
    import io
    import random

    from mcap.writer import CompressionType, Writer

    from offboard.recording.writer import FastWriter

    def write(cls):
        out = io.BytesIO()
        w = cls(out, chunk_size=3000, compression=CompressionType.NONE)
        w.start(profile="", library="test")
        sid = w.register_schema("s", "jsonschema", b"{}")
        chans = [w.register_channel(f"/c{i}", "json", sid) for i in range(3)]
        rng = random.Random(5)
        for k in range(500):
            t = 1000 + k * 10 - rng.randint(0, 30)  # log times not monotonic
            w.add_message(rng.choice(chans), t, b"x" * rng.randint(0, 120), t + 1, k)
        w.finish()
        return w, out.getvalue()

    fast, a = write(FastWriter)
    assert fast._fast  # the fast path was used with this mcap version
    _, b = write(Writer)
    assert a == b
