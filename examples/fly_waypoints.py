"""Take off, fly a smooth minimum-snap path through waypoints and a circle, printing telemetry, then land.

    python examples/fly_waypoints.py                              # the bundled mock (PX4), in-process
    python examples/fly_waypoints.py udpin://0.0.0.0:14540        # PX4 SITL

The paths are planned with ``offboard.Trajectory`` from the point the vehicle holds (``vehicle.reference``),
within its limits; ``vehicle.telemetry()`` streams its estimated state (NED, m; yaw from north) meanwhile.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import sys

import offboard
from offboard import Trajectory
from offboard.api import Vehicle
from offboard.daemon.outcome import DaemonResult

#: A loop of six points 3-4 m up (PX4 local NED, m), back over the start.
POINTS_NED_M = [(3.0, 1.0, -3.0), (5.0, 4.0, -3.5), (3.0, 7.0, -4.0), (-1.0, 6.0, -3.5), (-2.0, 2.0, -3.0),
                (0.0, 0.0, -3.0)]


async def report(vehicle: Vehicle, every_s: float = 2.0) -> None:
    """A line of telemetry every *every_s* of vehicle time."""
    next_s = 0.0
    async for s in vehicle.telemetry():
        if s.time_s >= next_s:
            n, e, d = s.position_ned_m
            print(f"  {s.time_s:6.1f} s  {s.phase:<8} N {n:6.2f}  E {e:6.2f}  alt {-d:5.2f} m  yaw {s.yaw_deg:7.1f}°")
            next_s = s.time_s + every_s


async def fly(url: str) -> DaemonResult:
    async with offboard.connect(url) as vehicle:
        printer = asyncio.get_running_loop().create_task(report(vehicle))
        try:
            await vehicle.takeoff(altitude_m=3.0)
            loop = Trajectory.waypoints(vehicle.reference, points_ned_m=POINTS_NED_M, speed_m_s=2.5, acc_m_s2=2.0,
                                        limits=vehicle.limits)
            print(f"waypoints: {loop.duration_s:.1f} s at up to {loop.peaks.speed_xy_m_s:.2f} m/s")
            await vehicle.follow(loop)
            circle = Trajectory.circle(radius_m=3.0, speed_m_s=2.0, center_ned_m=(0.0, 3.0, -3.0), turns=1.0,
                                       direction="counter-clockwise", yaw="velocity", limits=vehicle.limits)
            await vehicle.follow(circle)  # entered with a lead-in: it starts facing along its tangent
            return await vehicle.land()
        finally:
            printer.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await printer


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("url", nargs="?", default="mock:px4", help="the vehicle (default: the bundled mock, PX4)")
    res = asyncio.run(fly(ap.parse_args(argv).url))
    print(f"{'ok' if res.ok else 'FAILED'}: {res.reason}")
    return 0 if res.ok else 1


if __name__ == "__main__":
    sys.exit(main())
