"""``offboard hil run SCENARIO_OR_DIR... [--target mock|URL] [--controller NAME]... [--out DIR] [--jobs N]``.

Exit codes: 0 every flight passed its criteria; 1 a flight failed or errored, or the target did not
answer; 2 bad input (a scenario file, a controller name, a URL).
"""

from __future__ import annotations

import argparse
import re
import sys
import time
from pathlib import Path
from typing import Any

from offboard.conf import ConfigError
from offboard.scenario import VARIANTS


def add_parser(sub: Any) -> None:
    p = sub.add_parser("hil", help="hardware-in-the-loop harness: fly scenario suites, judge them by criteria")
    hsub = p.add_subparsers(dest="hil_command", required=True)
    r = hsub.add_parser("run", help="run scenarios (files or folders) × controllers; write results.json, "
                                    "junit.xml, report.md")
    r.add_argument("scenarios", nargs="+", metavar="SCENARIO_OR_DIR",
                   help="scenario files, folders of them, or names in config/scenarios/hil/")
    r.add_argument("--target", default="mock", metavar="mock|URL",
                   help="mock: the bundled mock in lockstep (default); a URL (udpin:…, tcp:…): real time")
    r.add_argument("--controller", dest="controllers", action="append", metavar="NAME", choices=list(VARIANTS),
                   help="controller variant (config/controllers/NAME.yaml), repeatable; default: the scenario's")
    r.add_argument("--personality", choices=["px4", "ardupilot"], help="mock personality (default: the scenario's)")
    r.add_argument("--out", metavar="DIR", help="output folder (default runs/hil-<time>)")
    r.add_argument("--jobs", type=int, default=1, metavar="N", help="flights in parallel (process pool)")
    r.add_argument("--no-plots", action="store_true", help="skip the per-flight figures")
    r.add_argument("--connect-timeout", type=float, default=10.0, metavar="S",
                   help="URL target: give up when no autopilot answers within S seconds (default 10)")
    r.add_argument("--timeout", type=float, default=300.0, metavar="S",
                   help="wall-clock limit of one flight; a flight still running then is an error (default 300)")
    r.add_argument("--max-sim-time", type=float, default=300.0, metavar="S",
                   help="mock: ask the daemon to stop (hand over to hold) at this simulated time; the flight then "
                        "fails its criteria instead of running forever (default 300)")
    r.set_defaults(func=cmd_run)


def _safe(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "-", text).strip("-") or "x"


def cmd_run(args: argparse.Namespace) -> int:
    from offboard.hil.report import write_junit, write_report, write_results
    from offboard.hil.runner import Job, TargetUnreachable, run_jobs
    from offboard.hil.scenario import find_scenarios, load_scenario

    if args.jobs < 1:
        raise ConfigError(f"--jobs {args.jobs}: must be >= 1")
    if args.timeout <= 0 or args.max_sim_time <= 0:
        raise ConfigError("--timeout and --max-sim-time must be > 0")
    if args.target != "mock":
        from offboard.mavlink.url import parse_url

        parse_url(args.target)  # a bad URL is exit code 2 before anything flies
        if args.connect_timeout <= 0:
            raise ConfigError(f"--connect-timeout {args.connect_timeout}: must be > 0")
    paths = find_scenarios(args.scenarios)
    scenarios = [load_scenario(p) for p in paths]  # every file is checked before the first flight
    out = Path(args.out) if args.out else Path("runs") / f"hil-{time.strftime('%Y%m%d-%H%M%S')}"
    out.mkdir(parents=True, exist_ok=True)
    controllers: list[str | None] = list(args.controllers) if args.controllers else [None]
    jobs = []
    for sc in scenarios:
        for c in controllers:
            pers = args.personality or sc.personality
            folder = out / "flights" / _safe(f"{sc.stem}--{c or 'default'}--{pers}")
            jobs.append(Job(str(sc.path), c, args.personality, str(folder), figures=not args.no_plots,
                            target=args.target, connect_timeout_s=args.connect_timeout, timeout_s=args.timeout,
                            max_sim_time_s=args.max_sim_time))
    n_jobs = 1 if args.target != "mock" else args.jobs  # one real vehicle flies one flight at a time
    print(f"hil: {len(jobs)} flight(s): {len(scenarios)} scenario(s) × {len(controllers)} controller(s), "
          f"target {args.target}, {n_jobs} job(s) → {out}/", file=sys.stderr, flush=True)

    def progress(done: int, total: int, r: dict[str, Any]) -> None:
        status = {"passed": "PASS", "failed": "FAIL", "error": "ERROR"}[r["status"]]
        detail = ""
        if r["status"] == "failed":
            detail = " — " + "; ".join(c["message"] for c in r["failures"])
        elif r["status"] == "error":
            detail = f" — {r.get('error')}"
        print(f"[{done}/{total}] {r.get('scenario')} × {r.get('controller')} ({r.get('personality')}): {status} "
              f"in {r.get('wall_time_s', 0.0):.1f} s{detail}", file=sys.stderr, flush=True)

    wall0 = time.monotonic()
    started = time.strftime("%Y-%m-%dT%H:%M:%S%z")
    try:
        results = run_jobs(jobs, n_jobs, progress)
    except TargetUnreachable as exc:
        print(f"offboard: error: target does not answer: {exc}", file=sys.stderr)
        return 1
    meta = {"command": "offboard hil run " + " ".join(sys.argv[3:]) if sys.argv[1:3] == ["hil", "run"] else "",
            "target": args.target, "started": started, "wall_time_s": time.monotonic() - wall0,
            "controllers": [c or "default" for c in controllers], "scenarios": [str(p) for p in paths]}
    write_results(results, out, meta)
    write_junit(results, out)
    write_report(results, out, meta, figures=not args.no_plots)
    n_pass = sum(r["status"] == "passed" for r in results)
    print(f"hil: {n_pass}/{len(results)} passed; wrote {out}/results.json, junit.xml, report.md", file=sys.stderr)
    return 0 if n_pass == len(results) else 1
