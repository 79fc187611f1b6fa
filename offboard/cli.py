"""The ``offboard`` command line. Exit codes: 0 success, 2 bad input (config, file), 1 failure."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from offboard import __version__
from offboard.conf import ConfigError


def _add_config_args(p: argparse.ArgumentParser, what: str) -> None:
    p.add_argument("--scenario", metavar="FILE", help=f"{what} file (default: config/scenarios/paper.yaml)")
    p.add_argument("--set", dest="sets", metavar="K=V", action="append", default=[],
                   help="override a dotted key, VALUE parsed as YAML (repeatable), "
                        "e.g. --set plant.mass_kg=2.5 --set controller.variant=paper")


def _cmd_paper(args: argparse.Namespace) -> int:
    from offboard.paper_run import run_paper, summary_table

    out = Path(args.out) if args.out else Path("runs") / f"paper-{time.strftime('%Y%m%d-%H%M%S')}"
    variants = [v.strip() for v in args.compare.split(",")] if args.compare else None
    results = run_paper(args.scenario, args.sets, out, variants, figures=not args.no_plots)
    print(summary_table(results))
    print(f"\nwrote {out}/")
    return 0


def _cmd_bench(args: argparse.Namespace) -> int:
    from offboard.bench import run_bench

    run_bench(Path(args.out) if args.out else None, quick=args.quick)
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="offboard", description=__doc__)
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("paper", help="run a scenario on the paper's plant (default: the paper's Section 4)")
    _add_config_args(p, "scenario")
    p.add_argument("--out", metavar="DIR", help="output folder (default: runs/paper-<time>)")
    p.add_argument("--compare", metavar="V1,V2,...",
                   help="run several controller variants (robust, paper, sbc, pid) and tabulate them")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    p.set_defaults(func=_cmd_paper)

    p = sub.add_parser("bench", help="measure controller and simulation speed, write bench.json")
    p.add_argument("--out", metavar="DIR", help="folder for bench.json (default: print only)")
    p.add_argument("--quick", action="store_true", help="fewer repetitions (for tests)")
    p.set_defaults(func=_cmd_bench)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except ConfigError as exc:
        print(f"offboard: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("offboard: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
