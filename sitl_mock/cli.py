"""``sitl-mock``: run the MAVLink mock vehicle until Ctrl-C / SIGTERM.

    sitl-mock                                   # PX4: listen 127.0.0.1:14580, send to 127.0.0.1:14540
    sitl-mock --personality ardupilot           # ArduCopter: TCP server 127.0.0.1:5760
    sitl-mock --lockstep --set px4.params.COM_OBL_RC_ACT=5
    sitl-mock --scenario my-mock.yaml --set wind_ned_m_s=[2,0,0] --speedup 5
    sitl-mock --record mock.mcap --set record.truth_rate_hz=100
    sitl-mock fidelity [--recordings DIR]       # the mock vs real SITL recordings (default ../shared/sitl)

Prints one line per mode, arming, failsafe or lockstep change (simulated time first). Exit status 0
on Ctrl-C / SIGTERM, 2 on a configuration error (or a recording file that cannot be created), 1 if
the simulation failed. ``sitl-mock fidelity`` prints the table of :mod:`sitl_mock.fidelity` and exits 0
if every row passes, 1 if one fails, 2 without recordings. ``--record FILE.mcap`` writes the links,
the events and the ground truth on the simulated clock (:mod:`sitl_mock.recording`); Ctrl-C / SIGTERM
stop the vehicle and then finalize the file (summary and indexes); even a hard kill leaves it
readable up to about the last second (the open chunk is closed at least once per wall second, also
while the mock is idle).
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import signal
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from offboard.conf import ConfigError, to_plain
from offboard.mavlink.signing import add_signing_args, load_key, signing_overrides
from offboard.mavlink.url import UrlError
from offboard.recording.writer import Recorder
from sitl_mock.config import PERSONALITIES, MockConfig, load_mock_config
from sitl_mock.vehicle import MockEvent, MockVehicle

#: Mock events printed on stdout ("sim": a simulation parameter set, sitl_mock/sim_params.py).
PRINTED_KINDS = frozenset({"mode", "arming", "failsafe", "lockstep", "sim"})


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="sitl-mock", description="A pure-Python MAVLink quadrotor (PX4 / ArduPilot).")
    ap.add_argument("--personality", choices=PERSONALITIES, help="autopilot to imitate (default: px4)")
    ap.add_argument("--vehicle", help="vehicle name (config/vehicles/NAME.yaml) or file (default: the "
                    "personality's SITL airframe, px4-sih-quadx / ardupilot-sitl-quad)")
    ap.add_argument("--scenario", help="mock scenario YAML overriding config/mock/*.yaml")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="override a configuration key, e.g. px4.params.COM_OF_LOSS_T=2 (repeatable)")
    ap.add_argument("--udp-listen", metavar="HOST:PORT", help="UDP port to listen on (replies go to senders)")
    ap.add_argument("--udp-send", metavar="HOST:PORT", help="fixed UDP destination")
    ap.add_argument("--tcp", metavar="HOST:PORT", help="serve MAVLink on TCP")
    timing = ap.add_mutually_exclusive_group()
    timing.add_argument("--speedup", type=float, help="simulated seconds per wall second (1e9: as fast as possible)")
    timing.add_argument("--lockstep", action="store_true", help="advance only as SYSTEM_TIME grants arrive")
    ap.add_argument("--record", metavar="FILE.mcap",
                    help="record links, events and ground truth to MCAP on the simulated clock")
    add_signing_args(ap)
    return ap


def config_from_args(args: argparse.Namespace) -> MockConfig:
    link: dict[str, Any] = {}
    for key in ("udp_listen", "udp_send", "tcp"):
        value = getattr(args, key)
        if value is not None:
            link[key] = value
    overrides: list[tuple[dict[str, Any], str]] = []
    if link:
        overrides.append(({"link": link}, "command line"))
    if args.speedup is not None:
        overrides.append(({"time": {"speedup": args.speedup, "lockstep": False}}, "--speedup"))
    if args.lockstep:
        overrides.append(({"time": {"lockstep": True}}, "--lockstep"))
    signing = signing_overrides(args)
    if signing:
        overrides.append(({"signing": signing}, "command line"))
    cfg = load_mock_config(args.personality, args.vehicle, args.scenario, args.set, overrides)
    if cfg.signing.enabled:
        load_key(cfg.signing)  # a bad key is a configuration error (exit 2) before anything starts
    return cfg


def print_event(ev: MockEvent) -> None:
    if ev.kind in PRINTED_KINDS:
        print(f"{ev.t_s:10.3f}  {ev.kind:9s} {ev.detail}", flush=True)


#: Wall seconds between flushes of an idle recording (a busy one closes its chunks by itself).
RECORD_FLUSH_S = 1.0


async def _flush_periodically(rec: Recorder) -> None:
    while True:
        await asyncio.sleep(RECORD_FLUSH_S)
        rec.flush()


async def run(cfg: MockConfig, record: str | Path | None = None) -> int:
    """Run the vehicle until SIGINT / SIGTERM; with *record*, into that MCAP file (closed on exit)."""
    if record is None:
        return await _run(cfg, None)
    try:
        rec = Recorder(record, config=to_plain(cfg), flush_interval_s=RECORD_FLUSH_S,
                       metadata={"source": "sitl-mock", "personality": cfg.personality, "vehicle": cfg.plant.name,
                                 "time_base": "simulated seconds since boot"})
    except OSError as exc:
        print(f"sitl-mock: cannot record to {record}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    with rec:
        flusher = asyncio.ensure_future(_flush_periodically(rec))
        try:
            code = await _run(cfg, rec)
        finally:
            flusher.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await flusher
    counts = sum(rec.counts.values())
    print(f"sitl-mock: recorded {counts} messages to {rec.path}", flush=True)
    return code


async def _run(cfg: MockConfig, rec: Recorder | None) -> int:
    loop = asyncio.get_running_loop()
    stop = asyncio.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        with contextlib.suppress(NotImplementedError, RuntimeError):
            loop.add_signal_handler(sig, stop.set)
    veh = MockVehicle(cfg, on_event=print_event, recorder=rec)
    try:
        await veh.start()
    except (ConnectionError, UrlError) as exc:
        print(f"sitl-mock: {exc}", file=sys.stderr)
        return 2
    link = cfg.link
    where = ", ".join(f"{k} {v}" for k, v in (("udp listen", link.udp_listen), ("udp send", link.udp_send),
                                               ("tcp", link.tcp)) if v)
    timing = "lockstep" if cfg.time.lockstep else f"speedup {cfg.time.speedup:g}"
    recording = f"; recording to {rec.path}" if rec is not None else ""
    print(f"sitl-mock: {cfg.personality} {cfg.plant.name} sysid {link.system_id}; {where}; {timing}{recording}",
          flush=True)
    sim = asyncio.ensure_future(veh.run_forever())
    stopper = asyncio.ensure_future(stop.wait())
    try:
        await asyncio.wait({sim, stopper}, return_when=asyncio.FIRST_COMPLETED)
    finally:
        stopper.cancel()
        sim.cancel()
        await veh.stop()
    if veh.failed is not None:
        print(f"sitl-mock: simulation failed: {veh.failed!r}", file=sys.stderr)
        return 1
    print(f"sitl-mock: stopped at t = {veh.sim_time_s:.3f} s", flush=True)
    return 0


#: Where the real SITL recordings are when the project sits beside the shared folder (a worktree, CI).
DEFAULT_RECORDINGS = Path(__file__).resolve().parents[1] / ".." / "shared" / "sitl"


def fidelity_main(argv: Sequence[str]) -> int:
    """``sitl-mock fidelity``: the mock against the real SITL recordings, as a table."""
    from sitl_mock.fidelity import evaluate, report

    ap = argparse.ArgumentParser(prog="sitl-mock fidelity",
                                 description="Compare the mock with recordings of real PX4 / ArduPilot SITL flights "
                                             "(open loop; `offboard fidelity` adds the closed-loop rows).")
    ap.add_argument("--recordings", type=Path, default=DEFAULT_RECORDINGS, metavar="DIR",
                    help="folder with px4-sih-*.mcap (+ .ulg) and ardupilot-*.mcap (default: ../shared/sitl)")
    args = ap.parse_args(list(argv))
    if not args.recordings.is_dir():
        print(f"sitl-mock fidelity: no recordings folder {args.recordings}", file=sys.stderr)
        return 2
    notes: list[str] = []
    try:
        table = evaluate(args.recordings, notes)
    except FileNotFoundError as exc:
        print(f"sitl-mock fidelity: {exc}", file=sys.stderr)
        return 2
    notes.append("closed-loop rows (the daemon's law flying the mock against the recordings): offboard fidelity")
    return report(table, notes, "sitl-mock fidelity")


def main(argv: Sequence[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["fidelity"]:
        return fidelity_main(argv[1:])
    args = build_parser().parse_args(argv)
    try:
        cfg = config_from_args(args)
    except ConfigError as exc:
        print(f"sitl-mock: {exc}", file=sys.stderr)
        return 2
    try:
        return asyncio.run(run(cfg, args.record))
    except KeyboardInterrupt:  # a second Ctrl-C during shutdown
        return 0


if __name__ == "__main__":
    raise SystemExit(main())
