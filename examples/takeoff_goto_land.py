"""Take off, fly two straight legs, land — the Python API's first example (docs/api.md).

    python examples/takeoff_goto_land.py                          # the bundled mock (PX4), in-process
    python examples/takeoff_goto_land.py mock:ardupilot
    python examples/takeoff_goto_land.py udpin://0.0.0.0:14540    # PX4 SITL (make px4_sitl sihsim_quadx)
    python examples/takeoff_goto_land.py tcp:127.0.0.1:5760       # ArduPilot SITL (sim_vehicle.py --no-mavproxy)

Exit code 0 once landed and disarmed. Every guarantee of ``offboard run`` holds underneath: Ctrl-C (or any
error) hands the vehicle over to Hold and confirms it before the program exits.
"""

from __future__ import annotations

import argparse
import asyncio
import sys

import offboard
from offboard.daemon.outcome import DaemonResult


async def fly(url: str) -> DaemonResult:
    async with offboard.connect(url) as vehicle:
        await vehicle.takeoff(altitude_m=2.5)
        print(f"hovering at {vehicle.state.altitude_m:.2f} m" if vehicle.state else "hovering")
        await vehicle.goto(north_m=5, east_m=0, down_m=-3, yaw_deg=90, speed_m_s=2)
        leg = await vehicle.goto(north_m=0, east_m=0, down_m=-3, yaw="velocity", speed_m_s=2)
        print(f"back over the start, {leg.error_m * 1e3:.0f} mm from it, at {leg.t_end_s:.1f} s")
        return await vehicle.land()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("url", nargs="?", default="mock:px4", help="the vehicle (default: the bundled mock, PX4)")
    res = asyncio.run(fly(ap.parse_args(argv).url))
    print(f"{'ok' if res.ok else 'FAILED'}: {res.reason}; modes {' → '.join(res.modes)}")
    return 0 if res.ok else 1


if __name__ == "__main__":
    sys.exit(main())
