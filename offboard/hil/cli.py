"""``offboard hil run SCENARIO_OR_DIR... [--target mock|URL] [--controller NAME]... [--out DIR] [--jobs N]``
and ``offboard hil campaign SPEC.yaml [--out DIR] [--jobs N] [--scheduler tcp://HOST:PORT] [--runs N]
[--seed S] [--rerun SEED]``.

Exit codes (run): 0 every flight passed its criteria; 1 a flight failed or errored, or the target did not
answer; 2 bad input (a scenario file, a controller name, a URL). Campaign: 0 the success rate reached the
spec's ``min_success_rate``; 1 it did not, or the scheduler did not answer; 2 bad input (the spec, a flag).
"""

from __future__ import annotations

import argparse
import re
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Any

from offboard.conf import ConfigError
from offboard.scenario import VARIANTS


def status_text(r: dict[str, Any]) -> tuple[str, str]:
    """("PASS" | "FAIL" | "ERROR", " — what failed" or "") of one flight's result, for progress lines."""
    status = {"passed": "PASS", "failed": "FAIL", "error": "ERROR"}[r["status"]]
    if r["status"] == "failed":
        return status, " — " + "; ".join(c["message"] for c in r["failures"])
    if r["status"] == "error":
        return status, f" — {r.get('error')}"
    return status, ""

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
    r.add_argument("--no-record", action="store_true", help="skip the per-flight MCAP recording (flight.mcap)")
    r.set_defaults(func=cmd_run)
    c = hsub.add_parser("campaign", help="Monte-Carlo campaign: one scenario flown N times with sampled mass, "
                                         "inertia, hover throttle, wind, link faults; write campaign.json, .md")
    c.add_argument("spec", metavar="SPEC.yaml", help="campaign spec (a file, or a name in config/scenarios/campaigns/)")
    c.add_argument("--out", metavar="DIR", help="output folder (default runs/campaign-<name>-<time>)")
    c.add_argument("--jobs", type=int, default=1, metavar="N", help="local flights in parallel (process pool)")
    c.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                   help="run the flights on this dask.distributed scheduler (pip install '.[cluster]')")
    c.add_argument("--runs", type=int, metavar="N", help="number of runs (default: the spec's)")
    c.add_argument("--seed", type=int, metavar="S", help="master seed (default: the spec's)")
    c.add_argument("--rerun", type=int, action="append", metavar="SEED",
                   help="fly only the run with this run seed (from campaign.json), with series and figures; "
                        "repeatable")
    c.add_argument("--rerun-index", type=int, action="append", metavar="I",
                   help="fly only run I of the campaign (its seed from the master seed); repeatable")
    c.add_argument("--record", action="store_true", help="record every flight to its folder's flight.mcap")
    c.add_argument("--series", action="store_true", help="write every flight's series.npz (on with --rerun)")
    c.set_defaults(func=cmd_campaign)


def _safe(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "-", text).strip("-") or "x"


class Terminated(KeyboardInterrupt):
    """SIGTERM during a run or a campaign: unwound like Ctrl-C (the pool's workers are stopped)."""


def _on_sigterm(signum: int, frame: Any) -> None:
    raise Terminated()


def _terminate_like_ctrl_c() -> None:
    """SIGTERM raises :class:`Terminated` in the main thread, so a run or a campaign stops its flights
    (:func:`offboard.hil.runner.run_jobs` terminates the pool's workers) instead of leaving them orphaned."""
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, _on_sigterm)


def cmd_run(args: argparse.Namespace) -> int:
    _terminate_like_ctrl_c()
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
                            max_sim_time_s=args.max_sim_time, record=not args.no_record))
    n_jobs = 1 if args.target != "mock" else args.jobs  # one real vehicle flies one flight at a time
    print(f"hil: {len(jobs)} flight(s): {len(scenarios)} scenario(s) × {len(controllers)} controller(s), "
          f"target {args.target}, {n_jobs} job(s) → {out}/", file=sys.stderr, flush=True)

    def progress(done: int, total: int, r: dict[str, Any]) -> None:
        status, detail = status_text(r)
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


def cmd_campaign(args: argparse.Namespace) -> int:
    _terminate_like_ctrl_c()
    from offboard.hil import campaign as cp

    if args.jobs < 1:
        raise ConfigError(f"--jobs {args.jobs}: must be >= 1")
    if args.runs is not None and args.runs < 1:
        raise ConfigError(f"--runs {args.runs}: must be >= 1")
    if args.seed is not None and args.seed < 0:
        raise ConfigError(f"--seed {args.seed}: must be >= 0")
    if args.scheduler:
        cp.check_scheduler_address(args.scheduler)
    spec_path = cp.resolve_spec(args.spec)
    spec = cp.load_campaign(spec_path)
    if args.runs is not None or args.seed is not None:
        import dataclasses

        spec = dataclasses.replace(spec, runs=args.runs or spec.runs,
                                   seed=spec.seed if args.seed is None else args.seed)
    for i in args.rerun_index or []:
        if not 0 <= i < spec.runs:
            raise ConfigError(f"--rerun-index {i}: the campaign has runs 0..{spec.runs - 1}")
    for s in args.rerun or []:
        if not 0 <= s < 2**32:
            raise ConfigError(f"--rerun {s}: a run seed is a 32-bit unsigned integer (see campaign.json)")
    rerun = bool(args.rerun or args.rerun_index)
    stamp = time.strftime("%Y%m%d-%H%M%S")
    out = Path(args.out) if args.out else Path("runs") / f"campaign-{_safe(spec.name)}-{stamp}"
    out.mkdir(parents=True, exist_ok=True)
    runs = cp.make_runs(spec, out, indices=args.rerun_index, seeds=args.rerun, record=args.record,
                        series=args.series or rerun, figures=rerun)
    executor = f"dask {args.scheduler}" if args.scheduler else f"{args.jobs} local process(es)"
    print(f"hil campaign {spec.name}: {len(runs)} run(s) of {spec.scenario.stem} × {spec.controller or 'default'} "
          f"({spec.personality}), master seed {spec.seed}, on {executor} → {out}/", file=sys.stderr, flush=True)
    wall0 = time.monotonic()
    n_pass = 0
    by_dir = {r.job.out_dir: r for r in runs}

    def progress(done: int, total: int, res: dict[str, Any]) -> None:
        nonlocal n_pass
        n_pass += res["status"] == "passed"
        run = by_dir[res["flight_dir"]]
        status, detail = status_text(res)
        elapsed = time.monotonic() - wall0
        eta = elapsed / done * (total - done)
        print(f"[{done}/{total}] run {run.index if run.index is not None else '-'} seed {run.seed}: {status} in "
              f"{res.get('wall_time_s', 0.0):.1f} s; {n_pass}/{done} passed, {elapsed:.0f} s, ETA {eta:.0f} s"
              f"{detail}", file=sys.stderr, flush=True)

    started = time.strftime("%Y-%m-%dT%H:%M:%S%z")
    jobs = [r.job for r in runs]
    try:
        if args.scheduler:
            results = cp.run_dask(jobs, args.scheduler, progress)
        else:
            results = cp.run_local(jobs, args.jobs, progress)
    except cp.SchedulerUnreachable as exc:
        print(f"offboard: error: the Dask scheduler does not answer: {exc}", file=sys.stderr)
        return 1
    entries = [cp.summarize_run(r, res, spec.scenario.criteria) for r, res in zip(runs, results)]
    command = "offboard hil campaign " + " ".join(sys.argv[3:]) if sys.argv[1:3] == ["hil", "campaign"] else ""
    meta = {"command": command, "started": started, "wall_time_s": time.monotonic() - wall0,
            "executor": executor, "jobs": args.jobs if not args.scheduler else None, "scheduler": args.scheduler,
            "rerun": rerun}
    summary = cp.campaign_summary(spec, args.spec, entries, meta)
    jpath, mpath = cp.write_campaign(summary, out)
    print(f"hil campaign: {summary['passed']}/{summary['runs_flown']} passed (success rate "
          f"{summary['success_rate'] * 100:.1f} %, required {spec.min_success_rate * 100:.1f} %) in "
          f"{meta['wall_time_s']:.0f} s; wrote {jpath}, {mpath}", file=sys.stderr)
    for w in summary["worst_cases"][:3]:
        if w["status"] != "passed":
            print(f"  re-run: {w['rerun']}", file=sys.stderr)
    return 0 if summary["ok"] else 1
