"""Lockstep speed of the mock: ``python -m offboard.bench.mock [--seconds 20] [--profile]``.

1 kHz physics, PX4 personality, 250 Hz telemetry (ATTITUDE and LOCAL_POSITION_NED raised to 250 Hz
on top of PX4's onboard defaults, as an offboard controller would), lockstep frames of 4 ms, the
estimator ideal (telemetry = truth, :func:`sitl_mock.testing.mock_config`'s default, as in the
protocol tests) unless said otherwise. Figures, simulated seconds per wall second:

(a) **mock alone in lockstep** — the figure the issue's "≥ 50× real time" target is about. The
    grants come from an in-process source on the same event loop and core that does nothing but
    answer each end-of-frame marker with a pre-encoded datagram (arm, OFFBOARD, then a hover
    setpoint + the next grant, like (b)'s controller). Everything the mock does per frame is timed:
    waking up for the datagram, decoding and handling it, physics, telemetry building and
    encoding, its event-loop round trips, and its sends (through the in-process link of ``offboard
    demo``, ``mem:NAME``, to an endpoint nobody reads). Only the other side's work — a controller
    decoding ~4 messages per frame — is left out, because that is not the mock's.
(a') the same with the shipped default estimator (``estimator.model: ekf``, the EKF-like error model
    of ``config/mock/px4.yaml``, what ``offboard demo`` and the daemon bench fly):
    ``alone_default_estimator_x_realtime``.
(b) **closed loop over UDP** with a trivial scripted controller
    (:class:`sitl_mock.testing.LockstepController`) on the same core: what a Python client sees.
    Also printed: the mock's own share of that run (its ``advance`` and input ``dispatch``).
(c) **free-running**, nobody granting or listening, at an unlimited speedup.
(d) the floor of (b)'s hand-shake: one loopback UDP round trip between two endpoints on one event
    loop that do nothing but answer, with bare asyncio protocols (``handshake_raw_us``) and through
    two :class:`~offboard.mavlink.connection.MavConnection` readers (``handshake_mavconnection_us``:
    the bounded queue and the reader task each datagram passes, as every link here does).

``--profile`` runs (a) under cProfile and prints the top functions.
"""

from __future__ import annotations

import argparse
import asyncio
import cProfile
import io
import pstats
import time
from typing import Any

from offboard.mavlink.codec import MavCodec
from offboard.mavlink.connection import MavConnection
from offboard.mavlink.memory import fresh_name
from sitl_mock.testing import GCS_COMPID, GCS_SYSID, Gcs, LockstepController, free_port, mock_config
from sitl_mock.vehicle import MockVehicle

_STREAMS = ["px4.streams.ATTITUDE=250", "px4.streams.LOCAL_POSITION_NED=250"]
_LOCKSTEP = ["time.lockstep=true", "time.hold_until_first_grant=true", "time.lockstep_timeout_wall_s=5"]
_ARM = (1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
_OFFBOARD = (1, 1, 176, 0, 1, 6, 0, 0, 0, 0, 0)


def _script(gcs: Gcs) -> Any:
    def script(t_ms: int, frame: list[Any]) -> tuple[tuple[float, float, float], float]:
        if t_ms == 8:
            gcs.send(gcs.mav.command_long_encode(*_ARM))
        elif t_ms == 16:
            gcs.send(gcs.mav.command_long_encode(*_OFFBOARD))
        return (0.0, 0.0, 0.0), 0.5
    return script


async def closed_loop(seconds: float, frame_ms: int, extra_sets: list[str]) -> tuple[float, float, float, int]:
    """(b): (simulated s, wall s, the mock's own wall s, messages the controller received)."""
    cfg, p_vehicle, p_client = mock_config("px4", [*_LOCKSTEP, *_STREAMS, *extra_sets])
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
    (``advance``) and decoding + handling its input (its links' ``dispatch``)."""
    acc = [0.0]

    def timed(fn: Any) -> Any:
        def wrapper(*a: Any, **kw: Any) -> Any:
            t = time.perf_counter()
            try:
                return fn(*a, **kw)
            finally:
                acc[0] += time.perf_counter() - t
        return wrapper

    veh.advance = timed(veh.advance)  # type: ignore[method-assign]
    for link in veh.links:
        link.conn.dispatch = timed(link.conn.dispatch)  # type: ignore[method-assign]
    return acc


def _grant_datagrams(frames: int, frame_ms: int) -> list[bytes]:
    """What (b)'s controller sends after frame k (k = 0 first): the scripted commands, then a hover
    setpoint and the next grant in one datagram — encoded up front, so timing (a) counts none of it."""
    gcs = MavCodec(GCS_SYSID, GCS_COMPID)
    mav = gcs.mav
    out = [gcs.encode(mav.system_time_encode(0, frame_ms))]
    for k in range(1, frames + 1):
        t_ms = k * frame_ms
        data = b""
        if t_ms == 8:
            data += gcs.encode(mav.command_long_encode(*_ARM))
        elif t_ms == 16:
            data += gcs.encode(mav.command_long_encode(*_OFFBOARD))
        data += gcs.encode(mav.set_attitude_target_encode(0, 1, 1, 128, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, 0.5))
        out.append(data + gcs.encode(mav.system_time_encode(0, t_ms + frame_ms)))
    return out


async def mock_alone(seconds: float, frame_ms: int, extra_sets: list[str]) -> tuple[float, float, MockVehicle]:
    """(a): (simulated s, wall s, the vehicle). The mock's link is the in-process one of ``offboard
    demo`` (``mem:NAME``, :mod:`offboard.mavlink.memory`), its datagrams queued at an endpoint nobody
    reads (dropped once its queue is full, as a client's socket buffer would); each end-of-frame
    marker is answered, on the next event-loop iteration (as a datagram arriving then would be), by
    queueing the next pre-encoded datagram on the mock's transport, exactly where a received
    datagram lands."""
    frames = round(seconds * 1000) // frame_ms
    grants = iter(_grant_datagrams(frames, frame_ms))
    name = fresh_name("bench")
    cfg, _, _ = mock_config("px4", [*_LOCKSTEP, *_STREAMS, *extra_sets], udp=False, memory=name)
    done = asyncio.Event()
    loop = asyncio.get_running_loop()
    async with MavConnection(f"mem:{name}", GCS_SYSID, GCS_COMPID) as sink:
        sink.transport.set_reader(None)  # never read
        async with MockVehicle(cfg) as veh:
            link = veh.links[0]
            transport: Any = link.conn.transport
            peer = ("127.0.0.1", 9)  # never sent to: peers are recorded only by a real receive
            queue_marker = link.queue_marker

            def grant() -> None:
                data = next(grants, None)
                if data is None:
                    done.set()
                else:
                    transport._push(data, True, peer)

            def marker_then_grant(*args: Any) -> None:
                queue_marker(*args)
                loop.call_soon(grant)

            link.queue_marker = marker_then_grant  # type: ignore[method-assign,assignment]
            t0 = time.perf_counter()
            grant()
            await done.wait()
            wall = time.perf_counter() - t0
    modes = [e.detail for e in veh.events_of("mode")]
    assert veh.events_of("arming") and "OFFBOARD" in modes, "the scripted grants did not arm and switch to OFFBOARD"
    return veh.sim_time_s, wall, veh


async def free_run(seconds: float, extra_sets: list[str]) -> float:
    """(c): free-running as fast as possible with the same streams and nobody listening."""
    cfg, _, _ = mock_config("px4", [*_STREAMS, *extra_sets], speedup=1e9)
    async with MockVehicle(cfg) as veh:
        t0 = time.perf_counter()
        await veh.clock.sleep_until(seconds)
        return veh.sim_time_s / (time.perf_counter() - t0)


async def _round_trip_raw(n: int) -> float:
    """(d), bare asyncio: seconds per round trip of a 60-byte datagram."""
    loop = asyncio.get_running_loop()
    done: asyncio.Future[None] = loop.create_future()
    count = [0]

    class Echo(asyncio.DatagramProtocol):
        def connection_made(self, transport: Any) -> None:
            self.transport = transport

        def datagram_received(self, data: bytes, addr: Any) -> None:
            count[0] += 1
            if count[0] >= n:
                if not done.done():
                    done.set_result(None)
                return
            self.transport.sendto(data, addr)

    p_a, p_b = free_port(), free_port()
    ta, _ = await loop.create_datagram_endpoint(Echo, local_addr=("127.0.0.1", p_a))
    tb, _ = await loop.create_datagram_endpoint(Echo, local_addr=("127.0.0.1", p_b))
    try:
        t0 = time.perf_counter()
        ta.sendto(b"x" * 60, ("127.0.0.1", p_b))
        await done
        return (time.perf_counter() - t0) / n
    finally:
        ta.close()
        tb.close()


async def _round_trip_mavconnection(n: int) -> float:
    """(d), through two MavConnection readers: seconds per round trip of one SYSTEM_TIME frame."""
    p_a, p_b = free_port(), free_port()
    a = MavConnection(f"udpin:127.0.0.1:{p_a}", 1, 1, remotes=[("127.0.0.1", p_b)])
    b = MavConnection(f"udpin:127.0.0.1:{p_b}", 2, 2, remotes=[("127.0.0.1", p_a)])
    done: asyncio.Future[None] = asyncio.get_running_loop().create_future()
    count = [0]
    frame = a.codec.encode(a.mav.system_time_encode(0, 1))

    def on_a(chunk: Any) -> None:
        count[0] += 1
        if count[0] >= n:
            if not done.done():
                done.set_result(None)
        else:
            a.transport.send(frame)

    a.rx_interceptor = on_a
    b.rx_interceptor = lambda chunk: b.transport.send(frame)
    async with a, b:
        t0 = time.perf_counter()
        a.transport.send(frame)
        await done
        return (time.perf_counter() - t0) / n


def run(seconds: float = 20.0, frame_ms: int = 4, extra_sets: list[str] | None = None) -> dict[str, float]:
    """(a), (b) and (c) above, each for *seconds* simulated: real-time factors and what goes with them."""
    sets = list(extra_sets or [])
    sim_a, wall_a, _ = asyncio.run(mock_alone(seconds, frame_ms, sets))
    sim_e, wall_e, _ = asyncio.run(mock_alone(seconds, frame_ms, [*sets, "estimator.model=ekf"]))
    sim_b, wall_b, mock_b, received = asyncio.run(closed_loop(seconds, frame_ms, sets))
    return {"frame_ms": float(frame_ms), "sim_s": sim_a,
            "alone_x_realtime": sim_a / wall_a, "alone_us_per_frame": 1e6 * wall_a / (sim_a * 1000 / frame_ms),
            "alone_default_estimator_x_realtime": sim_e / wall_e,
            "closed_loop_udp_x_realtime": sim_b / wall_b, "closed_loop_mock_own_x_realtime": sim_b / mock_b,
            "closed_loop_mock_share_percent": 100 * mock_b / wall_b,
            "closed_loop_messages_per_sim_s": received / sim_b,
            "free_run_x_realtime": asyncio.run(free_run(seconds, sets)),
            "handshake_raw_us": 1e6 * asyncio.run(_round_trip_raw(10_000)),
            "handshake_mavconnection_us": 1e6 * asyncio.run(_round_trip_mavconnection(5_000))}


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0, help="simulated seconds to run")
    ap.add_argument("--frame-ms", type=int, default=4, help="lockstep frame (grant step), ms")
    ap.add_argument("--set", action="append", default=[], help="extra mock config overrides")
    ap.add_argument("--profile", action="store_true", help="profile (a) and print the top functions")
    args = ap.parse_args(argv)
    head = (f"lockstep {args.frame_ms} ms frames, 1 kHz physics, 250 Hz ATTITUDE + LOCAL_POSITION_NED "
            "(+ PX4 onboard defaults), one core:")
    if args.profile:
        prof = cProfile.Profile()
        prof.enable()
        sim, wall, _ = asyncio.run(mock_alone(args.seconds, args.frame_ms, args.set))
        prof.disable()
        print(head)
        print(f"  (a) mock alone in lockstep:        {sim / wall:6.1f}x real time ({sim:.1f} s in {wall:.2f} s)")
        out = io.StringIO()
        pstats.Stats(prof, stream=out).sort_stats("tottime").print_stats(25)
        print(out.getvalue())
        return
    r = run(args.seconds, args.frame_ms, args.set)
    print(head)
    print(f"  (a) mock alone in lockstep:        {r['alone_x_realtime']:6.1f}x real time ({r['sim_s']:.1f} s, "
          f"{r['alone_us_per_frame']:.0f} us per frame) <- the issue 13 target: >= 100x")
    print(f"  (a') the same, default estimator:  {r['alone_default_estimator_x_realtime']:6.1f}x real time")
    print(f"  (b) closed loop over UDP:          {r['closed_loop_udp_x_realtime']:6.1f}x real time "
          f"({r['closed_loop_messages_per_sim_s']:.0f} messages per simulated second to a trivial Python controller)")
    print(f"      the mock's own work in (b):    {r['closed_loop_mock_own_x_realtime']:6.1f}x real time "
          f"({r['closed_loop_mock_share_percent']:.0f} % of the wall time; the rest is the controller, the event "
          "loop and the sockets)")
    print(f"  (c) free-running, nobody listening: {r['free_run_x_realtime']:5.1f}x real time")
    print(f"  (d) one loopback UDP round trip, nothing else: {r['handshake_raw_us']:.1f} us with bare asyncio "
          f"protocols, {r['handshake_mavconnection_us']:.1f} us through two MavConnection readers")


if __name__ == "__main__":
    main()
