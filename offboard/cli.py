"""The ``offboard`` command line. Exit codes: 0 success, 2 bad input (config, file), 1 failure."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from offboard import __version__
from offboard.conf import ConfigError
from offboard.mavlink.url import UrlError


def _add_config_args(p: argparse.ArgumentParser, what: str) -> None:
    p.add_argument("--scenario", metavar="FILE", help=f"{what} file (default: config/scenarios/paper.yaml)")
    p.add_argument("--set", dest="sets", metavar="K=V", action="append", default=[],
                   help="override a dotted key, VALUE parsed as YAML (repeatable), "
                        "e.g. --set plant.mass_kg=2.5 --set controller.variant=paper")


def _cmd_paper(args: argparse.Namespace) -> int:
    from offboard.paper_run import run_paper, summary_table

    out = Path(args.out) if args.out else Path("runs") / f"paper-{time.strftime('%Y%m%d-%H%M%S')}"
    variants = [v.strip() for v in args.compare.split(",")] if args.compare else None
    results = run_paper(args.scenario, args.sets, out, variants, figures=not args.no_plots,
                        record=args.record)
    print(summary_table(results))
    print(f"\nwrote {out}/")
    return 0


def _cmd_run(args: argparse.Namespace) -> int:
    import asyncio

    from offboard.daemon.config import load_daemon_settings
    from offboard.daemon.mission import check_mission, load_mission, mission_file
    from offboard.daemon.runner import run_daemon
    from offboard.mavlink.signing import load_key, signing_overrides
    from offboard.mavlink.url import parse_url

    parse_url(args.connect)  # a bad URL is a clear error before anything starts
    sets = list(args.sets)
    if args.controller:
        sets.append(f"controller.variant={args.controller}")
    if args.autopilot:
        sets.append(f"daemon.autopilot={args.autopilot}")
    if args.sysid is not None:
        sets.append(f"daemon.sysid={args.sysid}")
    signing = signing_overrides(args)
    overrides = [({"daemon": {"signing": signing}}, "command line")] if signing else []
    settings = load_daemon_settings(args.config, sets, overrides)
    if settings.daemon.signing.enabled:
        load_key(settings.daemon.signing)  # a bad key is a clear error (exit 2) before anything starts
    mission = None
    if args.reference is not None:
        if args.mission is not None:
            print("offboard run: give --mission or --reference, not both", file=sys.stderr)
            return 2
        parse_url(args.reference)
    else:
        name = args.mission or "paper-hover"
        mission = load_mission(name)
        check_mission(mission, settings, str(mission_file(name)))  # nothing flies on a bad path
    default_record = Path("runs") / f"flight-{time.strftime('%Y%m%d-%H%M%S')}.mcap"
    record = None if args.no_record else Path(args.record or default_record)
    return asyncio.run(run_daemon(settings, mission, args.connect, record=record, reference=args.reference))


def _cmd_demo(args: argparse.Namespace) -> int:
    from offboard.demo import main_demo

    out = Path(args.out) if args.out else Path("runs") / f"demo-{time.strftime('%Y%m%d-%H%M%S')}"
    sets = [*args.sets, *([f"offboard.controller.variant={args.controller}"] if args.controller else [])]
    return main_demo(args.personality, args.scenario, sets, out, figures=not args.no_plots)


def _cmd_fidelity(args: argparse.Namespace) -> int:
    from offboard.fidelity import SEEDS, closed_loop_rows
    from sitl_mock.cli import DEFAULT_RECORDINGS
    from sitl_mock.fidelity import evaluate, report

    recordings = args.recordings or DEFAULT_RECORDINGS
    if not recordings.is_dir():
        print(f"offboard fidelity: no recordings folder {recordings}", file=sys.stderr)
        return 2
    notes: list[str] = []
    try:
        table = evaluate(recordings, notes)
        closed_loop_rows(recordings, table, notes, seeds=tuple(args.seeds or SEEDS))
    except (FileNotFoundError, ValueError) as exc:
        print(f"offboard fidelity: {exc}", file=sys.stderr)
        return 2
    return report(table, notes, "offboard fidelity")


def _cmd_bench(args: argparse.Namespace) -> int:
    from offboard.bench.cli import DEFAULT_OUT, run_bench

    if args.baseline:
        from offboard.bench.compare import compare, format_rows

        doc = compare(Path(__file__).resolve().parents[1], Path(args.baseline), rounds=args.rounds, quick=args.quick)
        print(format_rows(doc))
        if args.out:
            Path(args.out).mkdir(parents=True, exist_ok=True)
            (Path(args.out) / "compare.json").write_text(json.dumps(doc, indent=2) + "\n")
        return 0
    run_bench(Path(args.out) if args.out else DEFAULT_OUT, quick=args.quick, realtime=not args.no_realtime,
              rate_hz=args.rate_hz, flood_fps=args.flood_fps)
    return 0


def _bad_input(exc: Exception) -> int:
    print(f"offboard: error: {exc}", file=sys.stderr)
    return 2


def _problems(report: dict[str, object], strict: bool = False) -> int:
    """Warn on stderr about damaged / unusable input; exit code 2 if there was any.

    ``report["warnings"]`` (a log that ends inside a frame or message) are printed too but count
    as problems only with *strict* (``--strict``).
    """
    problems = list(report.get("problems") or [])  # type: ignore[call-overload]
    warnings = list(report.get("warnings") or [])  # type: ignore[call-overload]
    for p in warnings + problems:
        print(f"offboard: warning: {p}", file=sys.stderr)
    if strict:
        problems += warnings
    if problems:
        print("offboard: the input is damaged or incomplete; whatever could be read was used (exit code 2)",
              file=sys.stderr)
    return 2 if problems else 0


def _cmd_info(args: argparse.Namespace) -> int:
    from offboard.info import format_info, info_json, log_info
    from offboard.recording.reader import LogError

    try:
        d = log_info(args.log)
    except LogError as exc:
        return _bad_input(exc)
    print(info_json(d) if args.json else format_info(d))
    return _problems(d, args.strict)


def _cmd_replay(args: argparse.Namespace) -> int:
    from offboard.recording.reader import LogError
    from offboard.replay import format_summary, run_replay

    try:
        report = run_replay(args.log, config=args.config, sets=args.sets, out=args.out, gap_s=args.gap_s,
                            rate_hz=args.rate_hz, sysid=args.sysid)
    except LogError as exc:
        return _bad_input(exc)
    print(format_summary(report))
    return _problems(report, args.strict)


def _cmd_plot(args: argparse.Namespace) -> int:
    import tempfile

    from offboard.plots import plots_available, write_figures
    from offboard.recording.reader import LogError
    from offboard.recording.series import recording_series
    from offboard.replay import detect_format, run_replay

    report: dict[str, object] = {}
    with tempfile.TemporaryDirectory(prefix="offboard-plot-") as tmp:
        try:
            source = Path(args.log)
            if detect_format(args.log) != "mcap":
                # A log of the vehicle's (tlog, ULog, DataFlash): replayed open-loop with the default
                # configuration first, then the figures of that replay.
                source = Path(tmp) / "replay.mcap"
                report = run_replay(args.log, out=source)
                print(f"replayed {args.log} open-loop ({report['format']}, {report['states']} states) for the figures")
            series, rec = recording_series(source)
        except LogError as exc:
            return _bad_input(exc)
    damage = {"problems": [*rec.problems, *(report.get("problems") or [])],  # type: ignore[misc]
              "warnings": list(report.get("warnings") or [])}  # type: ignore[call-overload]
    if not series:
        damage["problems"].append("no /vehicle/state or /control/signals messages: nothing to plot")
        return _problems(damage)
    if not plots_available():
        print("offboard: error: matplotlib is not installed (pip install -e '.[plot]')", file=sys.stderr)
        return 1
    written = write_figures(series, args.out, title=f"({Path(args.log).name})")
    for p in written:
        print(p)
    return _problems(damage)


def build_parser() -> argparse.ArgumentParser:
    from offboard.controller_files import VARIANTS
    from offboard.mavlink.signing import add_signing_args

    parser = argparse.ArgumentParser(prog="offboard", description=__doc__)
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("paper", help="run a scenario on the paper's plant (default: the paper's Section 4)")
    _add_config_args(p, "scenario")
    p.add_argument("--out", metavar="DIR", help="output folder (default: runs/paper-<time>)")
    p.add_argument("--compare", metavar="V1,V2,...",
                   help="run several controller variants (robust, paper, sbc, pid) and tabulate them")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    p.add_argument("--record", action="store_true",
                   help="also write paper.mcap (every step: state, law signals, true disturbance; ~28 MB for 30 s)")
    p.set_defaults(func=_cmd_paper)

    p = sub.add_parser("run", help="fly a mission with the NDO-SBC law (or --controller) on a SITL or a vehicle")
    p.add_argument("--connect", metavar="URL", default="udpin:0.0.0.0:14540",
                   help="udpin:HOST:PORT | udpout:HOST:PORT | tcp:HOST:PORT | serial:DEV:BAUD "
                        "(default udpin:0.0.0.0:14540, where PX4 SITL sends)")
    p.add_argument("--autopilot", choices=["auto", "px4", "ardupilot"], help="default: from the HEARTBEAT")
    p.add_argument("--controller", choices=list(VARIANTS), metavar="NAME",
                   help="controller variant (config/controllers/NAME.yaml; as --set controller.variant=NAME): "
                        f"{', '.join(VARIANTS)} — autopilot: the autopilot's own position control flies the mission "
                        "(docs/daemon.md)")
    p.add_argument("--sysid", type=int, help="target system id (default: the first autopilot heard)")
    p.add_argument("--mission", metavar="FILE", help="config/missions name or file (default: paper-hover)")
    p.add_argument("--reference", metavar="URL",
                   help="fly a live reference stream instead of a mission: SET_POSITION_TARGET_LOCAL_NED from "
                        "another program on this link, e.g. udpin:0.0.0.0:14600 (docs/reference-stream.md)")
    p.add_argument("--config", metavar="FILE", help="daemon config file on top of config/daemon/defaults.yaml")
    p.add_argument("--set", dest="sets", metavar="K=V", action="append", default=[],
                   help="override a dotted key, e.g. --set daemon.rate_hz=250")
    p.add_argument("--record", metavar="FILE.mcap", help="flight recording (default: runs/flight-<time>.mcap)")
    p.add_argument("--no-record", action="store_true", help="do not record the flight")
    add_signing_args(p)
    p.set_defaults(func=_cmd_run)

    p = sub.add_parser("demo", help="fly the paper's hover scenario against the embedded mock vehicle (lockstep)")
    p.add_argument("--personality", choices=["px4", "ardupilot"], default="px4")
    p.add_argument("--controller", choices=list(VARIANTS), metavar="NAME",
                   help=f"controller variant ({', '.join(VARIANTS)}; as --set offboard.controller.variant=NAME)")
    p.add_argument("--scenario", metavar="FILE", help="demo scenario (default: config/scenarios/demo.yaml)")
    p.add_argument("--set", dest="sets", metavar="K=V", action="append", default=[],
                   help="override a key of the demo scenario, e.g. --set offboard.daemon.rate_hz=250 "
                        "or --set mock.faults.outbound.loss_pct=20")
    p.add_argument("--out", metavar="DIR", help="output folder (default: runs/demo-<time>)")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    p.set_defaults(func=_cmd_demo)

    p = sub.add_parser("fidelity", help="the mock against real SITL recordings: sitl-mock fidelity's open-loop rows "
                                        "plus the closed loop (the recorded law and mission flown against the mock)")
    p.add_argument("--recordings", type=Path, metavar="DIR",
                   help="folder with px4-sih-*.mcap (+ .ulg), ardupilot-*.mcap (+ .BIN) (default: ../shared/sitl)")
    p.add_argument("--seeds", type=int, nargs="+", metavar="N",
                   help="estimator seeds of the mock's closed-loop flights (default: offboard.fidelity.SEEDS, 1 2)")
    p.set_defaults(func=_cmd_fidelity)

    p = sub.add_parser("bench", help="measure the law, the mock, the daemon (real time, under a junk flood) and "
                                      "replay; write bench.json")
    p.add_argument("--out", metavar="DIR", help="folder for bench.json (default: runs/bench)")
    p.add_argument("--quick", action="store_true", help="shorter measurements (seconds, not minutes; for tests)")
    p.add_argument("--no-realtime", action="store_true",
                   help="skip the daemon's real-time runs against sitl-mock (with and without the flood)")
    p.add_argument("--rate-hz", type=float, default=250.0, help="daemon loop rate (default 250)")
    p.add_argument("--flood-fps", type=float, default=10_000.0,
                   help="junk datagrams per second in the flood run (default 10000)")
    p.add_argument("--baseline", metavar="TREE",
                   help="instead: the lockstep paths side by side with another checkout (its .venv), interleaved "
                        "rounds, medians, ratios (offboard/bench/compare.py; DIR/compare.json with --out)")
    p.add_argument("--rounds", type=int, default=3, help="with --baseline: interleaved rounds (default 3)")
    p.set_defaults(func=_cmd_bench)

    p = sub.add_parser("info", help="channels, counts, duration, configuration, events of a .mcap/.tlog/.ulg/.bin/.log")
    p.add_argument("log", metavar="LOG")
    p.add_argument("--json", action="store_true", help="print everything as JSON")
    p.add_argument("--strict", action="store_true",
                   help="a log that ends inside a frame/message (truncated) is exit code 2 too, not only a warning")
    p.set_defaults(func=_cmd_info)

    p = sub.add_parser("replay", help="replay a recording exactly (.mcap) or run the law open-loop on a .tlog, .ulg "
                                      "or ArduPilot DataFlash .bin/.log")
    p.add_argument("log", metavar="LOG")
    p.add_argument("--config", metavar="FILE", help="daemon config file (for .mcap: on top of the recorded one)")
    p.add_argument("--set", dest="sets", metavar="K=V", action="append", default=[],
                   help="override a dotted key, VALUE parsed as YAML (repeatable), e.g. --set controller.gains.x.c=2")
    p.add_argument("--out", metavar="OUT.mcap", help="output recording (default runs/replay-<log>-<time>/replay.mcap); "
                   "replay.json goes beside it")
    p.add_argument("--gap-s", type=float, default=0.5, help="tlog/ulg/bin: a gap longer than this resets the law")
    p.add_argument("--rate-hz", type=float, default=100.0, help="ulg: rate of the common time base")
    p.add_argument("--sysid", type=int, help="tlog: the vehicle's system id (default: first autopilot heard)")
    p.add_argument("--strict", action="store_true",
                   help="a log that ends inside a frame/message (truncated) is exit code 2 too, not only a warning")
    p.set_defaults(func=_cmd_replay)

    from offboard.hil.cli import add_parser as add_hil_parser

    add_hil_parser(sub)

    p = sub.add_parser("plot", help="PNG figures from a recorded or replayed .mcap (a .tlog/.ulg/.bin/.log is "
                                    "replayed open-loop first)")
    p.add_argument("log", metavar="LOG")
    p.add_argument("--out", metavar="DIR", required=True, help="folder for the figures")
    p.set_defaults(func=_cmd_plot)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except (ConfigError, UrlError) as exc:
        print(f"offboard: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:
        from offboard.hil.cli import Terminated

        if isinstance(exc, Terminated):
            print("offboard: terminated (SIGTERM)", file=sys.stderr)
            return 143
        print("offboard: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
