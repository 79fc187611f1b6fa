"""Replay throughput benchmark (not a test): ``python -m offboard.bench.replay [--seconds S] [--repeat N]``.

A synthetic 250 Hz flight (ticks, ATTITUDE + LOCAL_POSITION_NED each tick, HEARTBEAT 1 Hz, a
second system) is recorded by the daemon procedure of :mod:`offboard.replay.synthetic`, then
replayed exactly (a) without output (compare only) and (b) with OUT.mcap + replay.json, as
``offboard replay`` does; and a 250 Hz synthetic tlog is replayed open-loop. Prints the median
wall time and the speed as a multiple of real time (the flight's duration / wall time).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

from offboard.daemon.config import load_daemon_settings
from offboard.replay import run_replay
from offboard.replay.mcap_replay import replay_recording
from offboard.replay.synthetic import record_synthetic_flight, write_synthetic_tlog


def _median(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def run(seconds: float = 20.0, repeat: int = 5, rate_hz: float = 250.0) -> dict[str, float]:
    settings = load_daemon_settings()
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        rec = tmp / "flight.mcap"
        ticks = int(seconds * rate_hz)
        record_synthetic_flight(rec, settings, ticks=ticks, rate_hz=rate_hz, stream=False)
        check = replay_recording(rec)
        assert check["max_abs_setpoint_diff"] == 0.0, check
        duration = (ticks - 1) / rate_hz
        t_cmp = _median(lambda: replay_recording(rec), repeat)
        t_out = _median(lambda: run_replay(rec, out=tmp / "out" / "replay.mcap"), repeat)
        tlog = tmp / "flight.tlog"
        write_synthetic_tlog(tlog, duration_s=seconds, att_hz=rate_hz, pos_hz=rate_hz, gap=(-1.0, -1.0),
                             mode_change_s=seconds + 1)
        t_tlog = _median(lambda: run_replay(tlog, out=tmp / "tout" / "replay.mcap"), repeat)
    return {"rate_hz": rate_hz, "flight_s": duration,
            "mcap_exact_compare_only_s": t_cmp, "mcap_exact_compare_only_x_realtime": duration / t_cmp,
            "mcap_exact_with_out_s": t_out, "mcap_exact_with_out_x_realtime": duration / t_out,
            "tlog_openloop_with_out_s": t_tlog, "tlog_openloop_with_out_x_realtime": seconds / t_tlog}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--rate-hz", type=float, default=250.0)
    args = ap.parse_args(argv)
    print(json.dumps(run(args.seconds, args.repeat, args.rate_hz), indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
