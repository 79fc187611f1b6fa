"""Take off and fly a trajectory from a CSV file (t_s,north_m,east_m,down_m …, docs/trajectories.md), then land.

    python examples/follow_csv.py                                 # the bundled mock, the example ellipse
    python examples/follow_csv.py udpin://0.0.0.0:14540 --csv my_path.csv

The file is read and checked against the vehicle's limits and geofence before anything flies (an error names
the line and column); where it does not start at the point held, a lead-in flies there first. Heading: along
the velocity (``--yaw file`` for the file's yaw_rad column, ``hold`` to keep the take-off's).
"""

from __future__ import annotations

import argparse
import asyncio
import sys
from pathlib import Path

import offboard
from offboard import Trajectory
from offboard.conf import CONFIG_DIR
from offboard.daemon.outcome import DaemonResult

ELLIPSE = CONFIG_DIR / "missions" / "paths" / "ellipse.csv"


async def fly(url: str, csv: Path, yaw: str) -> DaemonResult:
    async with offboard.connect(url) as vehicle:
        await vehicle.takeoff(altitude_m=3.0)
        path = Trajectory.from_csv(csv, start=vehicle.reference, yaw=yaw, limits=vehicle.limits)  # type: ignore[arg-type]
        print(f"{csv.name}: {path.duration_s:.1f} s (its lead-in included), peak {path.peaks.speed_xy_m_s:.2f} m/s")
        leg = await vehicle.follow(path)
        print(f"flown from {leg.t_start_s:.1f} s to {leg.t_end_s:.1f} s; {leg.error_m * 1e3:.0f} mm from its end")
        return await vehicle.land()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("url", nargs="?", default="mock:px4", help="the vehicle (default: the bundled mock, PX4)")
    ap.add_argument("--csv", type=Path, default=ELLIPSE, help="the trajectory file (default: the example ellipse)")
    ap.add_argument("--yaw", choices=("velocity", "file", "hold"), default="velocity")
    args = ap.parse_args(argv)
    res = asyncio.run(fly(args.url, args.csv, args.yaw))
    print(f"{'ok' if res.ok else 'FAILED'}: {res.reason}")
    return 0 if res.ok else 1


if __name__ == "__main__":
    sys.exit(main())
