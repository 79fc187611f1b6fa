"""Side-by-side speed of two trees: ``python -m offboard.bench.compare --baseline TREE [--rounds 3]``.

The lockstep targets are ratios against another tree (the issue's 7699684), measured in one run on
one machine: each measurement runs in a fresh process of each tree (its own ``.venv/bin/python``
when it has one, else this interpreter with the tree on ``PYTHONPATH``), in interleaved rounds (the
order of the two trees alternates from round to round), and the figure is the median over the
rounds. Beside each figure by the wall clock is the same figure by the CPU clock (the measured part's
``time.process_time`` for the in-process figures, the whole process's ``RUSAGE_CHILDREN`` for the
commands), which a loaded machine inflates much less than the wall clock; ``load`` is the 1-minute
load average before and after the run.

Measurements (``--only`` takes a comma-separated list of their keys):

* ``mock_alone`` — ``mock_lockstep.alone_x_realtime``: :func:`offboard.bench.mock.mock_alone`, the
  mock alone in lockstep (each tree's in-process link), simulated s per wall s;
* ``mock_closed_loop_udp`` — ``mock_lockstep.closed_loop_udp_x_realtime``:
  :func:`offboard.bench.mock.closed_loop` (a trivial Python controller over loopback UDP);
* ``daemon_lockstep`` — ``daemon_lockstep_250hz.x_realtime``: the daemon flying ``hover-3m`` at
  250 Hz against the in-process mock (``offboard bench``'s section; here and in ``hover3m_process``
  with the daemon's wall-clock HEARTBEAT watchdog widened, so that a loaded machine does not end the
  lockstep flight);
* ``hover3m_process`` — ``offboard demo --personality ardupilot --set mission=hover-3m`` as a whole
  process: the flight's simulated seconds over the process's wall seconds (interpreter start and
  imports included), the figure to hold against the real ArduCopter SITL's at ``--speedup 100``;
* ``hil_run`` — ``offboard hil run config/scenarios/hil --controller robust --controller pid`` (24
  flights), wall s of the whole process;
* ``campaign`` — ``offboard hil campaign robustness-200 --runs N`` (N = 8, 4 with ``--quick``),
  flights per wall minute of the whole process.

Ratios are this tree over the baseline: for speeds (×, flights/min) higher is better, for wall
times (``hil_run``) lower is better. The figures describe this machine at this load only.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

_SNIPPET_MOCK = """
import asyncio, json, time
from offboard.bench.mock import {fn}
cpu = time.process_time()
r = asyncio.run({fn}({seconds}, 4, []))
print(json.dumps({{"value": r[0] / r[1], "cpu_value": r[0] / (time.process_time() - cpu)}}))
"""
# offboard bench's daemon_lockstep section (offboard/bench/cli.py), with the daemon's wall-clock HEARTBEAT
# watchdog widened: on a loaded machine 3 s of wall time can pass between two 1 Hz heartbeats of the
# lockstep flight, and the flight would end as "the vehicle stopped answering".
_SNIPPET_DAEMON = """
import asyncio, json, time
from offboard.bench.daemon import bench_mission
from offboard.demo import fly_mock
cpu = time.process_time()
daemon = {{"daemon": {{"rate_hz": 250.0, "heartbeat_lost_s": 600.0}}}}
run = asyncio.run(fly_mock("px4", bench_mission({hold}), name="bench", command="offboard bench",
                           offboard_overrides=[(daemon, "bench")]))
m = run.metrics
assert m["ok"], m["reason"]
print(json.dumps({{"value": m["sim_time_s"] / m["wall_time_s"],
                  "cpu_value": m["sim_time_s"] / (time.process_time() - cpu)}}))
"""
_SLOW_MACHINE = "offboard.daemon.heartbeat_lost_s=600"


@dataclass(frozen=True)
class Measurement:
    key: str
    #: The ``bench.json`` key (or a name) the figure stands for, and its unit.
    figure: str
    unit: str
    higher_is_better: bool
    #: The process to run in *tree* (argv), given (tree, quick, scratch dir); and how to read its figure
    #: and the same figure on the CPU clock from (stdout, wall s, CPU s of the process, scratch dir).
    argv: Callable[[Path, bool, Path], list[str]]
    read: Callable[[str, float, float, Path], tuple[float, float]]


def _python(tree: Path) -> str:
    venv = tree / ".venv" / "bin" / "python"
    return str(venv) if venv.exists() else sys.executable


def _json_value(out: str, wall: float, cpu: float, scratch: Path) -> tuple[float, float]:
    """The snippet's figure, by wall and by CPU time of the measured part (imports excluded)."""
    d = json.loads(out.strip().splitlines()[-1])
    return float(d["value"]), float(d["cpu_value"])


def _hover_x(out: str, wall: float, cpu: float, scratch: Path) -> tuple[float, float]:
    m = json.loads((scratch / "demo" / "metrics.json").read_text())
    if not m.get("ok"):
        raise RuntimeError(f"the hover-3m demo failed: {m.get('reason')}")
    return float(m["sim_time_s"]) / wall, float(m["sim_time_s"]) / cpu


def _wall(out: str, wall: float, cpu: float, scratch: Path) -> tuple[float, float]:
    return wall, cpu


def _campaign_rate(runs: int) -> Callable[[str, float, float, Path], tuple[float, float]]:
    def read(out: str, wall: float, cpu: float, scratch: Path) -> tuple[float, float]:
        return runs / (wall / 60.0), runs / (cpu / 60.0)
    return read


def measurements(seconds: float, campaign_runs: int) -> list[Measurement]:
    def py(code: str) -> Callable[[Path, bool, Path], list[str]]:
        return lambda tree, quick, scratch: [_python(tree), "-c", code]

    def cli(*args: str) -> Callable[[Path, bool, Path], list[str]]:
        return lambda tree, quick, scratch: [_python(tree), "-m", "offboard.cli", *args]

    return [
        Measurement("mock_alone", "mock_lockstep.alone_x_realtime", "x", True,
                    py(_SNIPPET_MOCK.format(fn="mock_alone", seconds=seconds)), _json_value),
        Measurement("mock_closed_loop_udp", "mock_lockstep.closed_loop_udp_x_realtime", "x", True,
                    py(_SNIPPET_MOCK.format(fn="closed_loop", seconds=seconds)), _json_value),
        Measurement("daemon_lockstep", "daemon_lockstep_250hz.x_realtime", "x", True,
                    lambda tree, quick, scratch: [_python(tree), "-c",
                                                  _SNIPPET_DAEMON.format(hold="1.0" if quick else "None")],
                    _json_value),
        Measurement("hover3m_process", "offboard demo (ardupilot, hover-3m), whole process", "x", True,
                    lambda tree, quick, scratch: [_python(tree), "-m", "offboard.cli", "demo", "--personality",
                                                  "ardupilot", "--set", "mission=hover-3m", "--set",
                                                  _SLOW_MACHINE, "--no-plots",
                                                  "--out", str(scratch / "demo")], _hover_x),
        Measurement("hil_run", "offboard hil run config/scenarios/hil --controller robust --controller pid",
                    "s", False,
                    lambda tree, quick, scratch: [_python(tree), "-m", "offboard.cli", "hil", "run",
                                                  str(tree / "config" / "scenarios" / "hil"), "--controller",
                                                  "robust", "--controller", "pid", "--out", str(scratch / "hil")],
                    _wall),
        Measurement("campaign", f"offboard hil campaign robustness-200 --runs {campaign_runs}", "flights/min",
                    True, cli("hil", "campaign", "robustness-200", "--runs", str(campaign_runs), "--out",
                              "{scratch}/campaign"), _campaign_rate(campaign_runs)),
    ]


def _run(m: Measurement, tree: Path, quick: bool) -> tuple[float, float]:
    """(figure by wall time, the figure by CPU time) of one run of *m* in *tree*."""
    with tempfile.TemporaryDirectory(prefix="bench-compare-") as d:
        scratch = Path(d)
        argv = [a.replace("{scratch}", d) for a in m.argv(tree, quick, scratch)]
        env = dict(os.environ)
        env["PYTHONPATH"] = str(tree)
        env.pop("PYTHONHASHSEED", None)
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        proc = subprocess.run(argv, cwd=tree, env=env, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        # offboard hil run exits 1 when a flight fails its criteria: the time is still the time.
        if proc.returncode not in (0, 1) or (proc.returncode and m.key != "hil_run"):
            raise RuntimeError(f"{m.key} in {tree}: exit {proc.returncode}\n{proc.stderr[-2000:]}")
        cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
        return m.read(proc.stdout, wall, cpu, scratch)


def compare(tree: Path, baseline: Path, rounds: int = 3, quick: bool = False, only: list[str] | None = None,
            log: Callable[[str], None] = print) -> dict[str, Any]:
    """Run every measurement in both trees, *rounds* interleaved rounds; the medians and ratios."""
    ms = [m for m in measurements(4.0 if quick else 20.0, 4 if quick else 8) if not only or m.key in only]
    trees = {"tree": tree.resolve(), "baseline": baseline.resolve()}
    samples: dict[str, dict[str, list[tuple[float, float]]]] = {m.key: {"tree": [], "baseline": []} for m in ms}
    load0 = os.getloadavg()[0]
    for r in range(rounds):
        for m in ms:
            order = ("baseline", "tree") if r % 2 == 0 else ("tree", "baseline")
            for side in order:
                value, cpu = _run(m, trees[side], quick)
                samples[m.key][side].append((value, cpu))
                log(f"[round {r + 1}/{rounds}] {m.key:22s} {side:8s} {value:10.3f} {m.unit} (by CPU time {cpu:.3f})")
    rows = []
    for m in ms:
        med = {side: statistics.median(v for v, _ in samples[m.key][side]) for side in trees}
        cpu = {side: statistics.median(c for _, c in samples[m.key][side]) for side in trees}
        rows.append({"key": m.key, "figure": m.figure, "unit": m.unit, "higher_is_better": m.higher_is_better,
                     "tree": med["tree"], "baseline": med["baseline"], "ratio": med["tree"] / med["baseline"],
                     "cpu_tree": cpu["tree"], "cpu_baseline": cpu["baseline"],
                     "cpu_ratio": cpu["tree"] / cpu["baseline"],
                     "samples": samples[m.key]})
    return {"trees": {k: str(v) for k, v in trees.items()}, "rounds": rounds, "quick": quick,
            "load_avg_1min": [load0, os.getloadavg()[0]], "rows": rows}


def format_rows(doc: dict[str, Any]) -> str:
    lines = [f"tree {doc['trees']['tree']} vs baseline {doc['trees']['baseline']}: {doc['rounds']} interleaved "
             f"rounds, medians; load average {doc['load_avg_1min'][0]:.2f} -> {doc['load_avg_1min'][1]:.2f}",
             f"{'measurement':22s} {'baseline':>12s} {'tree':>12s} {'ratio':>7s}  (by CPU time: baseline / tree, "
             "ratio)"]
    for r in doc["rows"]:
        better = "higher is better" if r["higher_is_better"] else "lower is better"
        lines.append(f"{r['key']:22s} {r['baseline']:12.3f} {r['tree']:12.3f} {r['ratio']:6.2f}x  "
                     f"({r['cpu_baseline']:.3f} / {r['cpu_tree']:.3f}, {r['cpu_ratio']:.2f}x) {r['unit']}, {better}: "
                     f"{r['figure']}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", type=Path, required=True, help="the other tree (a checkout with its .venv)")
    ap.add_argument("--tree", type=Path, default=Path(__file__).resolve().parents[2], help="this tree (default)")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--quick", action="store_true", help="short runs (a smoke test, not figures)")
    ap.add_argument("--only", help="comma-separated measurement keys")
    ap.add_argument("--out", type=Path, help="write the result as JSON here")
    args = ap.parse_args(argv)
    only = [k.strip() for k in args.only.split(",")] if args.only else None
    known = {m.key for m in measurements(1.0, 1)}
    if only and set(only) - known:
        ap.error(f"unknown measurement(s) {sorted(set(only) - known)}; known: {sorted(known)}")
    doc = compare(args.tree, args.baseline, args.rounds, args.quick, only)
    print(format_rows(doc))
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(doc, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
