#!/usr/bin/env python3
"""Coverage-guided fuzzing (atheris / libFuzzer) of every inbound path; the checks are in
``fuzz/inbound.py`` (shared with ``tests/test_fuzz.py``).

    pip install -e '.[fuzz]'
    python fuzz/fuzz_inbound.py --target codec -max_total_time=600
    python fuzz/fuzz_inbound.py --target mock -atheris_runs=20000

Targets: ``codec`` (MAVLink decode, unsigned and signed → the daemon's message handler, state
assembler, law step and setpoint guard; every setpoint sent is checked), ``mock`` (the mock
vehicle's link), ``tlog``, ``mcap``, ``ulog``, ``dataflash`` (``offboard info`` and the replays), ``yaml`` (every
configuration loader). Any other argument goes to libFuzzer. Without a corpus folder on the command
line, ``runs/fuzz-corpus/<target>/`` is used (created, and seeded with valid inputs, if missing).
"""

from __future__ import annotations

import argparse
import struct
import sys
from pathlib import Path

import atheris

ROOT = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT), str(ROOT / "fuzz")]

with atheris.instrument_imports(include=["offboard", "sitl_mock", "inbound", "mcap", "pyulog", "yaml",
                                         "pymavlink.DFReader"]):
    import inbound

    import offboard.conf
    import offboard.daemon.daemon
    import offboard.hil.scenario
    import offboard.info
    import offboard.mavlink.signing
    import offboard.replay.dataflash
    import offboard.replay.mcap_replay
    import offboard.replay.tlog
    import offboard.replay.ulog
    import offboard.scenario  # noqa: F401 (imported here to be instrumented)
    import sitl_mock.testing
    import sitl_mock.vehicle  # noqa: F401 (imported here to be instrumented)
    from offboard.mavlink.codec import mavlink

TARGETS = ("codec", "mock", "tlog", "mcap", "ulog", "dataflash", "yaml")
SHARED_LOGS = ROOT.parent / "shared" / "logs"
MAX_LEN = {"codec": 4096, "mock": 4096, "tlog": 65536, "mcap": 262144, "ulog": 65536, "dataflash": 65536,
           "yaml": 8192}


# ------------------------------------------------------------------------------------ structured input
def _value(fdp: atheris.FuzzedDataProvider):
    def value(ch: str, n: int):
        if ch == "s":
            return fdp.ConsumeBytes(fdp.ConsumeIntInRange(0, n))
        if ch in "fd":
            pick = fdp.ConsumeIntInRange(0, 3)
            if pick == 0:
                return fdp.PickValueInList(list(inbound.SPECIAL_FLOATS))
            if pick == 1:
                return fdp.ConsumeFloatInRange(-10.0, 10.0)
            return fdp.ConsumeFloat()
        lo, hi = inbound.INT_RANGES.get(ch, (0, 255))
        if fdp.ConsumeBool():
            return fdp.PickValueInList([lo, hi, 0, 1, -1])
        return fdp.ConsumeIntInRange(lo, hi)

    return value


def stream(fdp: atheris.FuzzedDataProvider, max_parts: int = 24) -> list[tuple[bytes, bool]]:
    """Chunks (data, datagram) built from the input: raw bytes, valid frames of known ids with
    any field values (v1/v2, signed or not), unknown ids with a valid CRC, truncations and joins."""
    chunks: list[tuple[bytes, bool]] = []
    known = sorted(mavlink.mavlink_map)
    while fdp.remaining_bytes() and len(chunks) < max_parts:
        op = fdp.ConsumeIntInRange(0, 9)
        datagram = fdp.ConsumeBool()
        if op == 0:
            data = fdp.ConsumeBytes(fdp.ConsumeIntInRange(0, 300))
        elif op <= 6:
            msg_id = (fdp.PickValueInList(list(inbound.INTERESTING_IDS)) if op <= 4
                      else fdp.PickValueInList(known))
            body = inbound.payload(msg_id, _value(fdp))
            key = inbound.KEY if op == 4 else (None if not fdp.ConsumeBool() else fdp.ConsumeBytes(32))
            data = inbound.frame(msg_id, body, seq=fdp.ConsumeIntInRange(0, 255),
                                 sysid=fdp.PickValueInList([1, 1, 1, 0, 2, 255]),
                                 compid=fdp.PickValueInList([1, 1, 0, 190, 191]), v1=op == 5 and msg_id < 256,
                                 key=key if key is None or len(key) == 32 else None,
                                 timestamp=fdp.ConsumeIntInRange(0, 2**48 - 1), trim=fdp.ConsumeBool())
        elif op == 7:
            msg_id = fdp.ConsumeIntInRange(0, 2**24 - 1)
            data = inbound.frame(msg_id, fdp.ConsumeBytes(fdp.ConsumeIntInRange(0, 255)),
                                 crc_extra=fdp.ConsumeIntInRange(0, 255), v1=fdp.ConsumeBool() and msg_id < 256)
        elif op == 8 and chunks:
            last, dg = chunks.pop()
            cut = fdp.ConsumeIntInRange(0, len(last))
            chunks.append((last[:cut], dg))
            data = last[cut:]
        elif op == 9 and len(chunks) >= 2:
            a, _ = chunks.pop()
            b, _ = chunks.pop()
            data = b + a
        else:
            continue
        chunks.append((data, datagram))
    return chunks


# ----------------------------------------------------------------------------------------------- targets
_CODECS: list[object] = []


def one_codec(data: bytes) -> None:
    fdp = atheris.FuzzedDataProvider(data)
    chunks = stream(fdp)
    msgs = inbound.check_codec(chunks)
    inbound.check_daemon(msgs)


_MOCK: list[inbound.MockHarness] = []


def one_mock(data: bytes) -> None:
    if not _MOCK:
        _MOCK.append(inbound.MockHarness("px4"))
        _MOCK.append(inbound.MockHarness("ardupilot"))
    fdp = atheris.FuzzedDataProvider(data)
    chunks = [c for c, _ in stream(fdp)]
    _MOCK[len(data) % 2].feed(chunks)


def _tlog_bytes(fdp: atheris.FuzzedDataProvider) -> bytes:
    if fdp.ConsumeBool():
        return fdp.ConsumeBytes(fdp.remaining_bytes())
    out = b""
    t = 1_700_000_000_000_000
    for data, _ in stream(fdp, 48):
        t += 4000
        out += struct.pack(">Q", t) + data
    return out


def one_tlog(data: bytes) -> None:
    inbound.check_tlog(_tlog_bytes(atheris.FuzzedDataProvider(data)))


def one_dataflash(data: bytes) -> None:
    # The first byte picks binary or text; the rest is the file (seeds: a synthetic log of each).
    inbound.check_dataflash(data[1:], text=bool(data[:1]) and data[0] & 1 == 1)


def one_raw(check):
    def run(data: bytes) -> None:
        check(data)

    return run


def seeds(target: str) -> list[bytes]:
    """Valid inputs to start from."""
    out: list[bytes] = []
    if target in ("tlog",):
        log = SHARED_LOGS / "arducopter-flight.tlog"
        if log.exists():
            raw = log.read_bytes()
            out += [b"\x01" + raw[i:i + 4096] for i in range(0, min(len(raw), 64 * 4096), 16 * 4096)]
    if target == "ulog":
        log = SHARED_LOGS / "px4-cubeorange-small.ulg"
        if log.exists():
            out.append(log.read_bytes()[:32768])
    if target == "mcap":
        out.append(make_mcap())
    if target == "dataflash":
        out += make_dataflash()
    if target == "yaml":
        cfg = ROOT / "config"
        out += [p.read_bytes() for p in sorted(cfg.rglob("*.yaml"))]
    if target in ("codec", "mock"):
        import random

        rng = random.Random(7)
        out += [bytes(rng.randrange(256) for _ in range(n)) for n in (64, 256, 1024, 4096)]
    return out or [b"\x00" * 64]


def make_mcap() -> bytes:
    """A small valid recording of the daemon (uncompressed, see ``inbound.make_recording``)."""
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        return inbound.make_recording(Path(d) / "flight.mcap").read_bytes()


def make_dataflash() -> list[bytes]:
    """A short synthetic DataFlash log, binary and text (the first byte picks, see ``one_dataflash``),
    and the start of the real ArduCopter SITL log when ../shared/sitl is present."""
    import tempfile

    from offboard.replay.synthetic_dataflash import write_synthetic_dataflash

    out = []
    with tempfile.TemporaryDirectory() as d:
        for text in (False, True):
            p = Path(d) / ("s.log" if text else "s.bin")
            write_synthetic_dataflash(p, text=text, duration_s=1.0, gap=(0.3, 0.5))
            out.append(bytes([int(text)]) + p.read_bytes())
    real = ROOT.parent / "shared" / "sitl" / "ardupilot-hil-session.BIN"
    if real.exists():
        with open(real, "rb") as fh:
            out.append(b"\x00" + fh.read(MAX_LEN["dataflash"] - 1))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--target", choices=TARGETS, required=True)
    args, rest = ap.parse_known_args()
    fns = {"codec": one_codec, "mock": one_mock, "tlog": one_tlog, "mcap": one_raw(inbound.check_mcap),
           "ulog": one_raw(inbound.check_ulog), "dataflash": one_dataflash, "yaml": one_raw(inbound.check_yaml)}
    if not any(not a.startswith("-") for a in rest):
        corpus = ROOT / "runs" / "fuzz-corpus" / args.target
        if not corpus.exists():
            corpus.mkdir(parents=True)
            for i, s in enumerate(seeds(args.target)):
                (corpus / f"seed-{i}").write_bytes(s)
        rest.append(str(corpus))
    if not any(a.startswith("-artifact_prefix") for a in rest):
        (ROOT / "runs").mkdir(exist_ok=True)
        rest.insert(0, f"-artifact_prefix={ROOT / 'runs'}/fuzz-{args.target}-")
    if not any(a.startswith("-max_len") for a in rest):
        rest.insert(0, f"-max_len={MAX_LEN[args.target]}")
    atheris.Setup([sys.argv[0], *rest], fns[args.target])
    atheris.Fuzz()


if __name__ == "__main__":
    main()
