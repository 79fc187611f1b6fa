"""``offboard hil run SCENARIO_OR_DIR... [--target mock|URL] [--target-kind mock|sitl|vehicle]
[--controller NAME]... [--out DIR] [--jobs N] [--journal-dir DIR]``, ``offboard hil restore --target URL``,
``offboard hil judge FLIGHT.mcap SCENARIO [--target-kind K]
[--mission M] [--out DIR]`` and ``offboard hil campaign SPEC.yaml [--out DIR] [--jobs N]
[--scheduler tcp://HOST:PORT] [--runs N] [--seed S] [--rerun SEED]``.

``--target-kind`` picks the criteria (``targets`` in the scenario files): default ``mock`` for the
bundled mock, ``sitl`` for a URL (a real vehicle must be named: ``--target-kind vehicle``). Kinds other
than ``mock`` do not fly the scenarios that need the mock's injection (reported not applicable), also
when the flights are flown against the mock (``--target mock --target-kind sitl``: a rehearsal of a
SITL run, judged as one).

Exit codes (run): 0 every flight flown passed its criteria (not-applicable scenarios are not flown and
do not count); 1 a flight failed or errored, or the target did not answer; 2 bad input (a scenario
file, a controller name, a URL). Judge: 0 the recording passes (or the scenario is not applicable on
the kind), 1 it fails, 2 bad input (the recording, the scenario, the mission). Campaign: 0 the success
rate reached the spec's ``min_success_rate``; 1 it did not, or the scheduler did not answer; 2 bad
input (the spec, a flag).
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Any

from offboard.conf import ConfigError
from offboard.controller_files import VARIANTS


def status_text(r: dict[str, Any]) -> tuple[str, str]:
    """("PASS" | "FAIL" | "ERROR" | "N/A", " — what failed" or "") of one flight's result, for progress lines."""
    from offboard.hil.report import STATUS_TEXT

    status = STATUS_TEXT[r["status"]]
    if r["status"] == "failed":
        return status, " — " + "; ".join(c["message"] for c in r["failures"])
    if r["status"] == "error":
        return status, f" — {r.get('error')}"
    if r["status"] == "not_applicable":
        return status, f" — not applicable: {r.get('reason')}"
    return status, ""


JOURNAL_HELP = ("where a URL target's injection journal lives (the parameters changed and not yet put back); "
                "default $OFFBOARD_INJECT_JOURNAL_DIR, else ~/.cache/offboard/inject")
TARGET_KIND_HELP = ("criteria of this target kind (scenario files' targets): mock | sitl | vehicle; default mock "
                    "for the mock, sitl for a URL")

def add_parser(sub: Any) -> None:
    p = sub.add_parser("hil", help="hardware-in-the-loop harness: fly scenario suites, judge them by criteria")
    hsub = p.add_subparsers(dest="hil_command", required=True)
    r = hsub.add_parser("run", help="run scenarios (files or folders) × controllers; write results.json, "
                                    "junit.xml, report.md")
    r.add_argument("scenarios", nargs="+", metavar="SCENARIO_OR_DIR",
                   help="scenario files, folders of them, or names in config/scenarios/hil/")
    r.add_argument("--target", default="mock", metavar="mock|URL",
                   help="mock: the bundled mock in lockstep (default); a URL (udpin:…, tcp:…): real time")
    r.add_argument("--target-kind", choices=["mock", "sitl", "vehicle"], help=TARGET_KIND_HELP)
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
    r.add_argument("--journal-dir", metavar="DIR", help=JOURNAL_HELP)
    r.set_defaults(func=cmd_run)
    rs = hsub.add_parser("restore", help="put back the simulation parameters a run left changed on a URL target "
                                         "(its injection journal; hil run does it before flying too)")
    rs.add_argument("--target", required=True, metavar="URL", help="the target the run flew (udpin:…, tcp:…)")
    rs.add_argument("--journal-dir", metavar="DIR", help=JOURNAL_HELP)
    rs.add_argument("--connect-timeout", type=float, default=10.0, metavar="S",
                    help="give up when no autopilot answers within S seconds (default 10)")
    rs.set_defaults(func=cmd_restore)
    j = hsub.add_parser("judge", help="judge a recorded flight (flight.mcap of offboard run / hil run / demo) "
                                      "against a scenario's criteria, offline")
    j.add_argument("flight", metavar="FLIGHT.mcap", help="the daemon's recording of the flight")
    j.add_argument("scenario", metavar="SCENARIO", help="a scenario file or a name in config/scenarios/hil/")
    j.add_argument("--target-kind", choices=["mock", "sitl", "vehicle"],
                   help="criteria of this target kind; default: mock for a recording of the bundled mock, "
                        "sitl otherwise")
    j.add_argument("--mission", metavar="NAME|FILE",
                   help="the mission the recording flew, when it is not recorded in it (recordings made before "
                        "mission_json metadata) and differs from the scenario's")
    j.add_argument("--out", metavar="DIR", help="write result.json (and junit.xml, report.md) here")
    j.set_defaults(func=cmd_judge)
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


def target_kind(target: str, kind: str | None) -> str:
    """The target kind: *kind* if given, else mock for the bundled mock and sitl for a URL (the harness cannot
    tell a simulator from a vehicle behind a URL; a real vehicle is named, ``--target-kind vehicle``)."""
    return kind or ("mock" if target == "mock" else "sitl")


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
    from offboard.hil.report import counts, write_junit, write_report, write_results
    from offboard.hil.runner import Job, TargetUnreachable, flight_folder_name, run_jobs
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
    kind = target_kind(args.target, args.target_kind)
    paths = find_scenarios(args.scenarios)
    scenarios = [load_scenario(p) for p in paths]  # every file is checked before the first flight
    out = Path(args.out) if args.out else Path("runs") / f"hil-{time.strftime('%Y%m%d-%H%M%S')}"
    out.mkdir(parents=True, exist_ok=True)
    controllers: list[str | None] = list(args.controllers) if args.controllers else [None]
    jobs = []
    for sc in scenarios:
        for c in controllers:
            # The mock flies its personality; behind a URL the autopilot is known once it answers (the folder
            # is renamed to it then: offboard.hil.runner.run_job).
            label = (args.personality or sc.personality) if args.target == "mock" else kind
            folder = out / "flights" / flight_folder_name(sc.stem, c, label)
            jobs.append(Job(str(sc.path), c, args.personality, str(folder), figures=not args.no_plots,
                            target=args.target, target_kind=kind, connect_timeout_s=args.connect_timeout,
                            timeout_s=args.timeout, max_sim_time_s=args.max_sim_time, record=not args.no_record,
                            inject_journal_dir=args.journal_dir))
    n_jobs = 1 if args.target != "mock" else args.jobs  # one real vehicle flies one flight at a time
    print(f"hil: {len(jobs)} flight(s): {len(scenarios)} scenario(s) × {len(controllers)} controller(s), "
          f"target {args.target} (kind {kind}), {n_jobs} job(s) → {out}/", file=sys.stderr, flush=True)

    def progress(done: int, total: int, r: dict[str, Any]) -> None:
        status, detail = status_text(r)
        where = r.get("autopilot") or r.get("personality") or r.get("target_kind")
        print(f"[{done}/{total}] {r.get('scenario')} × {r.get('controller')} ({where}): {status} "
              f"in {r.get('wall_time_s', 0.0):.1f} s{detail}", file=sys.stderr, flush=True)

    wall0 = time.monotonic()
    started = time.strftime("%Y-%m-%dT%H:%M:%S%z")
    try:
        results = run_jobs(jobs, n_jobs, progress)
    except TargetUnreachable as exc:
        print(f"offboard: error: target does not answer: {exc}", file=sys.stderr)
        return 1
    meta = {"command": "offboard hil run " + " ".join(sys.argv[3:]) if sys.argv[1:3] == ["hil", "run"] else "",
            "target": args.target, "target_kind": kind, "started": started, "wall_time_s": time.monotonic() - wall0,
            "controllers": [c or "default" for c in controllers], "scenarios": [str(p) for p in paths]}
    interrupted = any(r.get("interrupted") for r in results)
    meta["interrupted"] = interrupted
    write_results(results, out, meta)
    write_junit(results, out)
    write_report(results, out, meta, figures=not args.no_plots)
    n = counts(results)
    na = f", {n['not_applicable']} not applicable" if n["not_applicable"] else ""
    print(f"hil: {n['passed']}/{n['flown']} passed{na}; wrote {out}/results.json, junit.xml, report.md",
          file=sys.stderr)
    if interrupted:
        print(f"hil: interrupted: the vehicle was handed over; {len(jobs) - len(results)} flight(s) not flown",
              file=sys.stderr)
        return 130
    return 0 if n["passed"] == n["flown"] else 1


def cmd_restore(args: argparse.Namespace) -> int:
    """``offboard hil restore --target URL``: 0 nothing left changed (or all put back), 1 something could not be
    put back or the target did not answer, 2 bad input."""
    import asyncio

    from offboard.daemon.link import NoVehicle
    from offboard.hil.inject import InjectError, Journal, journal_path_for, restore_target
    from offboard.mavlink.url import parse_url

    parse_url(args.target)
    journal = Journal(journal_path_for(args.target, Path(args.journal_dir) if args.journal_dir else None), args.target)
    try:
        failed = asyncio.run(restore_target(args.target, journal, args.connect_timeout, print))
    except (NoVehicle, OSError, ConnectionError, InjectError) as exc:
        print(f"offboard: error: {args.target}: {exc}", file=sys.stderr)
        return 1
    if failed:
        print(f"offboard: error: not put back: {', '.join(failed)} (still in {journal.path})", file=sys.stderr)
        return 1
    return 0


def cmd_judge(args: argparse.Namespace) -> int:
    from offboard.hil.judge import judge_recording
    from offboard.hil.report import write_junit, write_report, write_results
    from offboard.recording.reader import LogError

    try:
        res = judge_recording(args.flight, args.scenario, kind=args.target_kind, mission=args.mission)
    except LogError as exc:
        print(f"offboard: error: {exc}", file=sys.stderr)
        return 2
    for problem in res.get("recording_problems", []):
        print(f"offboard: warning: {problem}", file=sys.stderr)
    status, detail = status_text(res)
    m = res.get("metrics") or {}
    print(f"{res['scenario']} × {res.get('controller')} ({res.get('autopilot')}, judged as {res['target_kind']}) "
          f"from {args.flight}: {status}{detail}")
    for c in res.get("checks", []):
        print(f"  {'✔' if c['passed'] else '✘'} {c['message']}  (why: {c['why']})")
    for note in res.get("notes", []):
        print(f"  note: {note}")
    by_why: dict[str, list[str]] = {}
    for key, why in (m.get("unavailable") or {}).items():
        by_why.setdefault(why, []).append(key)
    for why, keys in by_why.items():
        print(f"  unavailable: {', '.join(keys)} — {why}")
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        res["flight_dir"] = str(out)
        meta = {"command": "offboard hil judge " + " ".join(sys.argv[3:]) if sys.argv[1:3] == ["hil", "judge"]
                else "", "target": res.get("target"), "target_kind": res["target_kind"], "started": "",
                "wall_time_s": 0.0, "controllers": [res.get("controller")], "scenarios": [res["file"]]}
        write_results([res], out, meta)
        write_junit([res], out, suite="offboard-hil-judge")
        write_report([res], out, meta, figures=False)
        print(f"wrote {out}/results.json, junit.xml, report.md")
    return 1 if res["status"] in ("failed", "error") else 0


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
    from offboard.hil.runner import safe_name

    out = Path(args.out) if args.out else Path("runs") / f"campaign-{safe_name(spec.name)}-{stamp}"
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
