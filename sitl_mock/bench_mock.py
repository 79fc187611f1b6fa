"""Lockstep speed of the mock: ``python -m sitl_mock.bench_mock [--seconds 20] [--profile]``.

1 kHz physics, PX4 personality, 250 Hz telemetry (ATTITUDE and LOCAL_POSITION_NED raised to 250 Hz
on top of PX4's onboard defaults, as an offboard controller would), lockstep frames of 4 ms granted
by a trivial scripted controller (:class:`sitl_mock.testing.LockstepController`: arm, OFFBOARD,
hover thrust) over real UDP sockets on the same event loop and core. Prints the real-time factor
(simulated seconds per wall second); ``--profile`` adds where the time goes (cProfile, top functions).
"""

from __future__ import annotations

import argparse
import asyncio
import cProfile
import io
import pstats
import time
from typing import Any

from sitl_mock.testing import Gcs, LockstepController, mock_config
from sitl_mock.vehicle import MockVehicle


def _script(gcs: Gcs) -> Any:
    def script(t_ms: int, frame: list[Any]) -> tuple[tuple[float, float, float], float]:
        if t_ms == 8:
            gcs.send(gcs.mav.command_long_encode(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))
        elif t_ms == 16:
            gcs.send(gcs.mav.command_long_encode(1, 1, 176, 0, 1, 6, 0, 0, 0, 0, 0))
        return (0.0, 0.0, 0.0), 0.5
    return script


async def bench(seconds: float, frame_ms: int, extra_sets: list[str]) -> tuple[float, float, MockVehicle, int]:
    sets = ["time.lockstep=true", "time.hold_until_first_grant=true", "time.lockstep_timeout_wall_s=5",
            "px4.streams.ATTITUDE=250",
            "px4.streams.LOCAL_POSITION_NED=250", *extra_sets]
    cfg, p_vehicle, p_client = mock_config("px4", sets)
    async with Gcs(f"udpin:127.0.0.1:{p_client}", ("127.0.0.1", p_vehicle)) as gcs, MockVehicle(cfg) as veh:
        mock_s = _instrument(veh)
        ctl = LockstepController(gcs, frame_ms, _script(gcs))
        t0 = time.perf_counter()
        await ctl.run(round(seconds * 1000))
        wall = time.perf_counter() - t0
        received = gcs.conn.codec.stats.frames_ok
    return veh.sim_time_s, wall, mock_s[0], received


def _instrument(veh: MockVehicle) -> list[float]:
    """Accumulate the wall time spent in the mock's own work: physics + telemetry + sends
    (``_advance``) and decoding + handling its input (its links' ``dispatch``)."""
    acc = [0.0]

    def timed(fn: Any) -> Any:
        def wrapper(*a: Any, **kw: Any) -> Any:
            t = time.perf_counter()
            try:
                return fn(*a, **kw)
            finally:
                acc[0] += time.perf_counter() - t
        return wrapper

    veh._advance = timed(veh._advance)  # type: ignore[method-assign]
    for link in veh.links:
        link.conn.dispatch = timed(link.conn.dispatch)  # type: ignore[method-assign]
    return acc


async def free_run(seconds: float, extra_sets: list[str]) -> float:
    """Free-running as fast as possible with the same streams and nobody listening: the mock alone."""
    sets = ["px4.streams.ATTITUDE=250", "px4.streams.LOCAL_POSITION_NED=250", *extra_sets]
    cfg, _, _ = mock_config("px4", sets, speedup=1e9)
    async with MockVehicle(cfg) as veh:
        t0 = time.perf_counter()
        await veh.clock.sleep_until(seconds)
        return veh.sim_time_s / (time.perf_counter() - t0)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0, help="simulated seconds to run")
    ap.add_argument("--frame-ms", type=int, default=4, help="lockstep frame (grant step), ms")
    ap.add_argument("--set", action="append", default=[], help="extra mock config overrides")
    ap.add_argument("--profile", action="store_true")
    args = ap.parse_args(argv)
    prof = cProfile.Profile() if args.profile else None
    if prof:
        prof.enable()
    sim, wall, mock_s, received = asyncio.run(bench(args.seconds, args.frame_ms, args.set))
    if prof:
        prof.disable()
    print(f"lockstep {args.frame_ms} ms frames, 1 kHz physics, 250 Hz ATTITUDE + LOCAL_POSITION_NED "
          f"(+ PX4 onboard defaults), {received / sim:.0f} messages per simulated second to the controller:")
    print(f"  closed loop over UDP, one core:  {sim / wall:6.1f}x real time ({sim:.1f} s in {wall:.2f} s)")
    print(f"  the mock's own work in that run: {sim / mock_s:6.1f}x real time ({100 * mock_s / wall:.0f} % of the "
          "wall time; the rest is the controller, the event loop and the sockets)")
    if not prof:
        print(f"  free-running, nobody listening:  {asyncio.run(free_run(args.seconds, args.set)):6.1f}x real time")
    if prof:
        out = io.StringIO()
        pstats.Stats(prof, stream=out).sort_stats("tottime").print_stats(18)
        print(out.getvalue())


if __name__ == "__main__":
    main()
