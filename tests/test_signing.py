"""MAVLink 2 signing (offboard/mavlink/signing.py) on the codec, the connection, the mock and the daemon."""

from __future__ import annotations

import asyncio
import math
import os
from pathlib import Path
from typing import Any

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from offboard.conf import ConfigError
from offboard.demo import run_demo
from offboard.mavlink.codec import MavCodec
from offboard.mavlink.connection import MavConnection
from offboard.mavlink.signing import (
    SigningConfig,
    SigningError,
    configure_signing,
    load_key,
    signing_timestamp,
)
from sitl_mock.cli import build_parser, config_from_args
from sitl_mock.testing import Gcs, free_port, mock_config
from sitl_mock.vehicle import MockVehicle

KEY = bytes(range(1, 33))
KEY_HEX = KEY.hex()
ENV = "OFFBOARD_TEST_SIGNING_KEY"


# --- key loading ---------------------------------------------------------------------------------

def test_key_from_file_raw_and_hex(tmp_path: Path) -> None:
    raw = tmp_path / "raw.key"
    raw.write_bytes(KEY)
    assert load_key(SigningConfig(key_file=str(raw))) == KEY
    hexfile = tmp_path / "hex.key"
    hexfile.write_text(KEY_HEX.upper() + "\n")
    assert load_key(SigningConfig(key_file=str(hexfile))) == KEY


def test_key_from_env(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(ENV, KEY_HEX)
    assert load_key(SigningConfig(key_env=ENV)) == KEY


@pytest.mark.parametrize("content", [KEY_HEX[:-2].encode(), (KEY_HEX[:-1] + "z").encode(), KEY + b"\xff",
                                     b"\xfe" * 31])
def test_bad_key_file_is_a_clear_error_without_the_key(tmp_path: Path, content: bytes) -> None:
    f = tmp_path / "bad.key"
    f.write_bytes(content)
    with pytest.raises(SigningError) as exc:
        load_key(SigningConfig(key_file=str(f)))
    text = str(exc.value)
    assert str(f) in text
    assert content.decode("latin-1") not in text and KEY_HEX[:16] not in text
    assert isinstance(exc.value, ConfigError)


@pytest.mark.parametrize("value", ["", KEY_HEX[:40], KEY_HEX[:-1] + "g", KEY_HEX + "00"])
def test_bad_or_missing_env_key(monkeypatch: pytest.MonkeyPatch, value: str) -> None:
    monkeypatch.setenv(ENV, value)
    with pytest.raises(SigningError) as exc:
        load_key(SigningConfig(key_env=ENV))
    assert ENV in str(exc.value)
    assert not value or value not in str(exc.value)
    monkeypatch.delenv(ENV)
    with pytest.raises(SigningError, match="not set"):
        load_key(SigningConfig(key_env=ENV))


def test_missing_file_and_config_rules(tmp_path: Path) -> None:
    with pytest.raises(SigningError, match="cannot read"):
        load_key(SigningConfig(key_file=str(tmp_path / "nope.key")))
    with pytest.raises(ValueError, match="not both"):
        SigningConfig(key_file="a", key_env="B")
    with pytest.raises(ValueError, match="needs a key"):
        SigningConfig(require=True)


def test_mock_cli_bad_key_exit_2_and_key_not_printed(monkeypatch: pytest.MonkeyPatch,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    from sitl_mock.cli import main

    secretish = "ab" * 31  # 62 hex chars: wrong length
    monkeypatch.setenv(ENV, secretish)
    assert main(["--signing-key-env", ENV, "--require-signing"]) == 2
    err = capsys.readouterr().err
    assert ENV in err and secretish not in err


def test_mock_cli_flags_reach_the_config(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(ENV, KEY_HEX)
    cfg = config_from_args(build_parser().parse_args(["--signing-key-env", ENV, "--require-signing"]))
    assert cfg.signing == SigningConfig(key_env=ENV, require=True)
    assert KEY_HEX not in repr(cfg)


def test_offboard_run_flags() -> None:
    from offboard.cli import build_parser as offboard_parser

    args = offboard_parser().parse_args(["run", "--signing-key-file", "k.key", "--require-signing"])
    assert args.signing_key_file == "k.key" and args.require_signing
    with pytest.raises(SystemExit):
        offboard_parser().parse_args(["run", "--signing-key-file", "k", "--signing-key-env", "E"])


# --- codec ---------------------------------------------------------------------------------------

def test_codec_counts_unsigned_and_bad_signature() -> None:
    a, b, spoof = MavCodec(1, 1), MavCodec(2, 1), MavCodec(3, 1)
    configure_signing(a, KEY)
    configure_signing(b, KEY, require=True)
    ts0 = a.mav.signing.timestamp
    assert abs(ts0 - signing_timestamp()) < 100_000 * 60
    good = a.encode(a.mav.heartbeat_encode(6, 8, 0, 0, 0, 3))
    assert a.mav.signing.timestamp > ts0  # increments per frame
    assert [m.get_type() for m in b.decode(good, True)] == ["HEARTBEAT"]
    assert b.decode(good, True) == []  # a replay
    assert b.decode(spoof.encode(spoof.mav.command_long_encode(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)), True) == []
    assert b.decode(spoof.encode(spoof.mav.heartbeat_encode(6, 8, 0, 0, 0, 3)), True) == []  # HEARTBEAT too
    radio = spoof.encode(spoof.mav.radio_status_encode(1, 2, 3, 4, 5, 6, 7))
    assert [m.get_type() for m in b.decode(radio, True)] == ["RADIO_STATUS"]  # the spec's exception
    wrong = MavCodec(4, 1)
    configure_signing(wrong, bytes(32))
    assert b.decode(wrong.encode(wrong.mav.heartbeat_encode(6, 8, 0, 0, 0, 3)), True) == []
    assert b.stats.bad_reasons["unsigned"] == 2
    assert b.stats.bad_reasons["bad signature"] == 2


def test_without_require_unsigned_pass_but_bad_signatures_do_not() -> None:
    b, spoof, wrong = MavCodec(2, 1), MavCodec(3, 1), MavCodec(4, 1)
    configure_signing(b, KEY)
    configure_signing(wrong, bytes(32))
    assert len(b.decode(spoof.encode(spoof.mav.heartbeat_encode(6, 8, 0, 0, 0, 3)), True)) == 1
    assert b.decode(wrong.encode(wrong.mav.heartbeat_encode(6, 8, 0, 0, 0, 3)), True) == []
    assert b.stats.bad_reasons == {"bad signature": 1}


def test_forged_future_timestamp_does_not_block_the_genuine_stream() -> None:
    a, b, forger = MavCodec(1, 1), MavCodec(2, 1), MavCodec(1, 1)  # the forger claims a's ids
    configure_signing(a, KEY, link_id=5)
    configure_signing(b, KEY, require=True)
    configure_signing(forger, bytes(32), link_id=5)
    assert len(b.decode(a.encode(a.mav.heartbeat_encode(6, 8, 0, 0, 0, 3)), True)) == 1
    forger.mav.signing.timestamp = a.mav.signing.timestamp + 100_000 * 3600  # an hour ahead
    assert b.decode(forger.encode(forger.mav.heartbeat_encode(6, 8, 0, 0, 0, 3)), True) == []
    assert len(b.decode(a.encode(a.mav.heartbeat_encode(6, 8, 0, 0, 0, 3)), True)) == 1
    assert b.stats.bad_reasons == {"bad signature": 1}


# --- connections -----------------------------------------------------------------------------------

async def test_signed_round_trip_over_udp() -> None:
    pa, pb = free_port(), free_port()
    async with MavConnection(f"udpin:127.0.0.1:{pa}", 1, 1, remotes=[("127.0.0.1", pb)]) as a, \
            MavConnection(f"udpin:127.0.0.1:{pb}", 2, 1, remotes=[("127.0.0.1", pa)]) as b:
        configure_signing(a.codec, KEY, link_id=1, require=True)
        configure_signing(b.codec, KEY, link_id=2, require=True)
        with b.subscribe({"ATTITUDE"}) as sub:
            for i in range(5):
                a.send(a.mav.attitude_encode(i, 0.1, 0.2, 0.3, 0, 0, 0))
            msgs = [await sub.get(2.0) for _ in range(5)]
        assert [m.time_boot_ms for m in msgs] == list(range(5))
        assert all(m.get_signed() and m.get_link_id() == 1 for m in msgs)
        with a.subscribe({"HEARTBEAT"}) as sub:
            b.send(b.mav.heartbeat_encode(6, 8, 0, 0, 0, 3))
            hb = await sub.get(2.0)
        assert hb.get_signed() and hb.get_link_id() == 2
        assert not a.codec.stats.bad_reasons and not b.codec.stats.bad_reasons


# --- the mock with signing required -----------------------------------------------------------------

async def test_mock_requires_signing_spoofer_changes_nothing(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(ENV, KEY_HEX)
    cfg, p_vehicle, p_client = mock_config("px4", sets=[f"signing.key_env={ENV}", "signing.require=true"])
    p_spoof = free_port()
    async with MockVehicle(cfg) as veh, \
            Gcs(f"udpin:127.0.0.1:{p_client}", ("127.0.0.1", p_vehicle)) as gcs, \
            Gcs(f"udpin:127.0.0.1:{p_spoof}", ("127.0.0.1", p_vehicle), sysid=254, compid=190) as spoofer:
        configure_signing(gcs.conn.codec, KEY, link_id=3)
        # The spoofer (no key) tries to arm and to command attitude: nothing answers, nothing changes.
        with pytest.raises(TimeoutError):
            await spoofer.arm()
        for _ in range(5):
            spoofer.attitude_rates((1.0, 0.0, 0.0), 0.9)
            spoofer.send(spoofer.mav.set_attitude_target_encode(0, 1, 1, 0b00000111, [1, 0, 0, 0], 0, 0, 0, 0.9))
        await asyncio.sleep(0.3)
        assert not veh.armed
        c = veh.counters
        assert c.bad_frame_reasons.get("unsigned", 0) >= 11
        assert not c.commands_by_result and not c.ignored_setpoints
        # The signed peer with the key arms it.
        assert await gcs.arm() == mavlink.MAV_RESULT_ACCEPTED
        assert veh.armed
        hb = await gcs.recv("HEARTBEAT")
        assert hb.get_signed()
        # A spoofed forced disarm afterwards is dropped too (no ACK, counted). (The vehicle may still
        # disarm on its own: PX4's pre-takeoff auto-disarm runs on the free-running sim clock.)
        acks = dict(veh.counters.commands_by_result)
        unsigned = veh.counters.bad_frame_reasons["unsigned"]
        with pytest.raises(TimeoutError):
            await spoofer.disarm(force=True)
        assert veh.counters.commands_by_result == acks
        assert veh.counters.bad_frame_reasons["unsigned"] == unsigned + 1
        assert math.isfinite(veh.truth.pos_ned_m[2])


# --- end to end --------------------------------------------------------------------------------------

async def test_demo_flight_with_signing_required_on_both_sides(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(ENV, KEY_HEX)
    seen: dict[str, object] = {}

    async def during(daemon: Any, mock: MockVehicle, port: int) -> None:
        await daemon.link_open.wait()  # set once the daemon's link (and its signing) is up
        seen["daemon"] = daemon.link.conn.codec
        seen["mock"] = [link.conn.codec for link in mock.links]

    run = await run_demo("px4", during=during, sets=[f"mock.signing.key_env={ENV}", "mock.signing.require=true",
                                      f"offboard.daemon.signing.key_env={ENV}", "offboard.daemon.signing.require=true",
                                      "offboard.daemon.signing.link_id=7"])
    codec = seen["daemon"]
    assert isinstance(codec, MavCodec) and codec.signing_required
    assert codec.mav.signing.sign_outgoing and codec.mav.signing.link_id == 7
    assert codec.mav.signing.goodsig_count > 100
    mock_codecs = seen["mock"]
    assert isinstance(mock_codecs, list) and all(c.signing_required for c in mock_codecs)
    assert sum(c.mav.signing.goodsig_count for c in mock_codecs) > 100
    m = run.metrics
    assert m["ok"], m["reason"]
    assert m["landed"] and m["disarmed"]
    assert KEY_HEX not in repr(m) and os.environ[ENV] == KEY_HEX


def test_offboard_run_bad_key_exit_2_and_key_not_printed(monkeypatch: pytest.MonkeyPatch,
                                                         capsys: pytest.CaptureFixture[str]) -> None:
    from offboard.cli import main

    secretish = "cd" * 33  # 66 hex chars: wrong length
    monkeypatch.setenv(ENV, secretish)
    assert main(["run", "--signing-key-env", ENV, "--require-signing", "--no-record"]) == 2
    err = capsys.readouterr().err
    assert ENV in err and secretish not in err
