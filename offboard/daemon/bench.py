"""Daemon loop benchmark in real time: rate, jitter, telemetry→setpoint latency and CPU use.

``python -m offboard.daemon.bench [--rates 100 250 500] [--out DIR]``. For each loop rate the mock
runs as a separate process (``sitl-mock --speedup 1``, so the daemon's CPU time is its own), the
daemon flies ``config/missions/hover-3m.yaml`` on the wall clock (not lockstep), with ATTITUDE and
LOCAL_POSITION_NED requested at the loop rate. Latency is from the receipt of the newest telemetry
used to the send of the setpoint it produced. Numbers describe this machine only.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import resource
import sys
import time
from pathlib import Path
from typing import Any

from offboard.daemon.config import load_daemon_settings
from offboard.daemon.daemon import OffboardDaemon
from offboard.daemon.mission import load_mission
from sitl_mock.testing import free_port


def _cpu_s() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


async def _one(rate_hz: float) -> dict[str, Any]:
    p_vehicle, p_daemon = free_port(), free_port()
    mock = await asyncio.create_subprocess_exec(
        str(Path(sys.executable).parent / "sitl-mock"), "--udp-listen", f"127.0.0.1:{p_vehicle}", "--udp-send",
        f"127.0.0.1:{p_daemon}", "--speedup", "1", stdout=asyncio.subprocess.DEVNULL,
        stderr=asyncio.subprocess.DEVNULL)
    try:
        settings = load_daemon_settings(sets=[f"daemon.rate_hz={rate_hz}"])
        daemon = OffboardDaemon(settings, load_mission("hover-3m"), f"udpin:127.0.0.1:{p_daemon}")
        cpu0, wall0 = _cpu_s(), time.monotonic()
        res = await daemon.run()
        cpu, wall = _cpu_s() - cpu0, time.monotonic() - wall0
    finally:
        mock.terminate()
        await asyncio.wait_for(mock.wait(), 10)
    lp = res.loop
    return {"rate_hz": rate_hz, "ok": res.ok, "reason": res.reason, "loop_rate_hz": lp["loop_rate_hz"],
            "jitter_ms": lp["jitter_ms"], "latency_p50_ms": lp["latency_p50_ms"],
            "latency_p99_ms": lp["latency_p99_ms"], "cpu_percent_of_one_core": 100.0 * cpu / wall,
            "wall_s": wall}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--rates", type=float, nargs="+", default=[100.0, 250.0, 500.0])
    ap.add_argument("--out", type=Path)
    args = ap.parse_args(argv)
    rows = [asyncio.run(_one(r)) for r in args.rates]
    print(f"{'rate':>6} {'achieved':>9} {'jitter':>8} {'lat p50':>8} {'lat p99':>8} {'CPU':>6}  result")
    for r in rows:
        print(f"{r['rate_hz']:6.0f} {r['loop_rate_hz']:8.1f}Hz {r['jitter_ms']:6.2f}ms {r['latency_p50_ms']:6.2f}ms "
              f"{r['latency_p99_ms']:6.2f}ms {r['cpu_percent_of_one_core']:5.1f}%  {r['reason']}")
    if args.out:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "daemon_bench.json").write_text(json.dumps(rows, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
