"""Real-time timing of the mock with several clients: ``python -m offboard.bench.clients [--clients 4]``.

``sitl-mock --speedup 1`` runs as a subprocess; *clients* UDP peers (ground-station ids 245-…) each
heartbeat at 1 Hz to its port, the first asks for ATTITUDE at *rate_hz* (stream rates are per link,
as on PX4, so every peer gets it). After a 2 s warm-up, for *seconds* each peer records when each
ATTITUDE arrives (wall clock) and its ``time_boot_ms``. Reported per run: the worst peer's ATTITUDE
rate, the p50 / p99 / max of the arrival intervals over all peers, the simulated-over-wall ratio
(1.0: the mock keeps real time), and the count of samples some peer missed. Run with 1 client and
with *clients* to see what the extra peers cost. Numbers describe the machine they ran on.
"""

from __future__ import annotations

import argparse
import asyncio
import itertools
import json
import socket
import sys
import time
from pathlib import Path
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from offboard.metrics import nearest_rank
from sitl_mock.testing import free_port

MAV_CMD_SET_MESSAGE_INTERVAL = 511
ATTITUDE_ID = 30


class _Peer(asyncio.DatagramProtocol):
    def __init__(self, index: int) -> None:
        self.mav = mavlink.MAVLink(None, srcSystem=245 - index, srcComponent=190)
        self.mav.robust_parsing = True
        self.arrivals: list[tuple[float, int]] = []  # (wall s, time_boot_ms)
        self.recording = False
        self.transport: asyncio.DatagramTransport | None = None

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        self.transport = transport  # type: ignore[assignment]

    def datagram_received(self, data: bytes, addr: Any) -> None:
        if not self.recording:
            return
        now = time.monotonic()
        for m in self.mav.parse_buffer(data) or []:
            if m.get_msgId() == ATTITUDE_ID:
                self.arrivals.append((now, int(m.time_boot_ms)))

    def send(self, msg: Any, to: tuple[str, int]) -> None:
        assert self.transport is not None
        self.transport.sendto(msg.pack(self.mav), to)


async def measure(clients: int = 4, seconds: float = 10.0, rate_hz: float = 250.0) -> dict[str, Any]:
    """One run (module docstring); returns the figures."""
    p_vehicle = free_port()
    ports = [free_port() for _ in range(clients)]
    mock = await asyncio.create_subprocess_exec(
        str(Path(sys.executable).parent / "sitl-mock"), "--udp-listen", f"127.0.0.1:{p_vehicle}", "--udp-send",
        f"127.0.0.1:{ports[0]}", "--speedup", "1", stdout=asyncio.subprocess.DEVNULL,
        stderr=asyncio.subprocess.DEVNULL)
    loop = asyncio.get_running_loop()
    peers: list[_Peer] = []
    transports = []
    to = ("127.0.0.1", p_vehicle)
    try:
        for i, port in enumerate(ports):
            tr, pr = await loop.create_datagram_endpoint(lambda i=i: _Peer(i), local_addr=("127.0.0.1", port),
                                                         family=socket.AF_INET)
            transports.append(tr)
            peers.append(pr)

        async def heartbeats() -> None:
            while True:
                for p in peers:
                    p.send(p.mav.heartbeat_encode(6, 8, 0, 0, 4), to)
                await asyncio.sleep(1.0)

        hb = loop.create_task(heartbeats())
        try:
            for _ in range(20):  # the mock may still be starting: ask again, the last answer wins
                peers[0].send(peers[0].mav.command_long_encode(1, 1, MAV_CMD_SET_MESSAGE_INTERVAL, 0, ATTITUDE_ID,
                                                               1e6 / rate_hz, 0, 0, 0, 0, 0), to)
                await asyncio.sleep(0.1)
            for p in peers:
                p.recording = True
            t0 = time.monotonic()
            await asyncio.sleep(seconds)
            wall = time.monotonic() - t0
            for p in peers:
                p.recording = False
        finally:
            hb.cancel()
    finally:
        for tr in transports:
            tr.close()
        mock.terminate()
        await asyncio.wait_for(mock.wait(), 10)
    intervals: list[float] = []
    rates, missed, ratios = [], 0, []
    for p in peers:
        a = p.arrivals
        if len(a) < 2:
            return {"clients": clients, "error": f"a peer received {len(a)} ATTITUDE messages"}
        rates.append(len(a) / wall)
        intervals += [1e3 * (y[0] - x[0]) for x, y in itertools.pairwise(a)]
        stamps = sorted({b for _, b in a})
        step_ms = round(1e3 / rate_hz)
        missed += sum(max(0, round((y - x) / step_ms) - 1) for x, y in itertools.pairwise(stamps))
        ratios.append((a[-1][1] - a[0][1]) * 1e-3 / (a[-1][0] - a[0][0]))
    return {"clients": clients, "rate_hz_requested": rate_hz, "attitude_rate_worst_peer_hz": min(rates),
            "interval_p50_ms": nearest_rank(intervals, 0.5), "interval_p99_ms": nearest_rank(intervals, 0.99),
            "interval_max_ms": max(intervals), "sim_over_wall_min": min(ratios), "samples_missed_count": missed,
            "wall_s": wall}


def run(clients: int = 4, seconds: float = 10.0, rate_hz: float = 250.0) -> dict[str, float]:
    """1 client, then *clients*: ``one_client_*`` and ``n_clients_*`` keys (and ``n_clients_count``)."""
    one = asyncio.run(measure(1, seconds, rate_hz))
    many = asyncio.run(measure(clients, seconds, rate_hz))
    out: dict[str, Any] = {"n_clients_count": clients}
    for prefix, r in (("one_client", one), ("n_clients", many)):
        for k, v in r.items():
            if k not in ("clients", "rate_hz_requested", "wall_s"):
                out[f"{prefix}_{k}"] = v
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--clients", type=int, default=4)
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--rate-hz", type=float, default=250.0)
    args = ap.parse_args(argv)
    print(json.dumps(run(args.clients, args.seconds, args.rate_hz), indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
