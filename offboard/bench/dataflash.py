"""DataFlash replay throughput (not a test): ``python -m offboard.bench.dataflash [--repeat N]``.

``offboard replay`` (:func:`offboard.replay.run_replay`, with OUT.mcap + replay.json) of ArduPilot's
own DataFlash log of the real ArduCopter SITL session, ``../shared/sitl/ardupilot-hil-session.BIN``
(170 s, four offboard flights, 12.8 MB); a synthetic 60 s log
(:mod:`offboard.replay.synthetic_dataflash`) when that file is absent. Reports the log's duration
over the median wall time and over the median CPU time (the process's, ``time.process_time``: what
the replay costs on an idle core when other processes share the machine).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from offboard.replay import run_replay
from offboard.replay.synthetic_dataflash import write_synthetic_dataflash

REAL_LOG = Path(__file__).resolve().parents[3] / "shared" / "sitl" / "ardupilot-hil-session.BIN"


def run(repeat: int = 3) -> dict[str, Any]:
    with tempfile.TemporaryDirectory() as d:
        log = REAL_LOG
        if not log.exists():
            log = Path(d) / "synthetic.bin"
            write_synthetic_dataflash(log, duration_s=60.0, gap=(-1.0, -1.0))
        runs = []
        for k in range(repeat):
            t0, c0 = time.perf_counter(), time.process_time()
            r = run_replay(log, out=Path(d) / f"r{k}" / "replay.mcap")
            runs.append((time.perf_counter() - t0, time.process_time() - c0))
    wall, cpu = statistics.median(w for w, _ in runs), statistics.median(c for _, c in runs)
    return {"x_realtime": r["duration_s"] / wall, "cpu_x_realtime": r["duration_s"] / cpu,
            "source": f"{log.name}: {r['duration_s']:.1f} s of log, {r['states']} states; median of {repeat}: "
                      f"wall {wall:.2f} s, CPU {cpu:.2f} s"}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    print(json.dumps(run(args.repeat), indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
