"""A junk-frame UDP flooder for the daemon benchmark: ``python -m offboard.bench.flood --target HOST:PORT``.

Sends ``--rate-fps`` datagrams per second (one MAVLink-sized frame each) to *target*, paced on the
wall clock (every ~0.5 ms it sends what is due since the start, so the rate holds on average and
bursts stay a few frames long), until ``--seconds`` have passed or it gets SIGTERM/SIGINT. Then it
prints one JSON object on stdout: what it actually sent (per kind), for how long, the achieved rate,
its pacing backlog, and the kernel's receive-drop counter of the target's socket (read from
``/proc/net/udp`` while the socket exists; Linux only, else null).

The junk (a pool built once from ``--seed``, then cycled) is a mix of

* ``other_sysid``: valid MAVLink 2 frames (HEARTBEAT, ATTITUDE, LOCAL_POSITION_NED, SYS_STATUS,
  GLOBAL_POSITION_INT) from system ids other than the vehicle's (``--vehicle-sysid``), as another
  vehicle or GCS on the network would send;
* ``unknown_id``: well-formed MAVLink 2 frames (right length, magic, header) of message ids the
  dialect does not know, from other system ids;
* ``garbage``: random bytes (10-280 of them).
"""

from __future__ import annotations

import argparse
import json
import random
import resource
import signal
import socket
import sys
import time
from pathlib import Path
from typing import Any

from offboard.mavlink.codec import MavCodec, mavlink

KINDS = ("other_sysid", "unknown_id", "garbage")
DEFAULT_MIX = {"other_sysid": 0.5, "unknown_id": 0.25, "garbage": 0.25}


def _other_sysid(rng: random.Random, vehicle_sysid: int) -> int:
    while True:
        s = rng.randint(2, 254)
        if s != vehicle_sysid:
            return s


def _valid_frame(rng: random.Random, sysid: int) -> bytes:
    codec = MavCodec(sysid, rng.randint(1, 200))
    codec.mav.seq = rng.randint(0, 255)
    mav, u = codec.mav, rng.uniform
    which = rng.randrange(5)
    if which == 0:
        msg = mav.heartbeat_encode(2, 12, 0, 0, 4, 3)
    elif which == 1:
        msg = mav.attitude_encode(rng.randint(0, 2**31), u(-1, 1), u(-1, 1), u(-3, 3), u(-1, 1), u(-1, 1), u(-1, 1))
    elif which == 2:
        msg = mav.local_position_ned_encode(rng.randint(0, 2**31), u(-50, 50), u(-50, 50), u(-20, 0),
                                            u(-5, 5), u(-5, 5), u(-2, 2))
    elif which == 3:
        msg = mav.sys_status_encode(0, 0, 0, 500, 12000, -1, 90, 0, 0, 0, 0, 0, 0)
    else:
        msg = mav.global_position_int_encode(rng.randint(0, 2**31), 473977420, 85455940, 500000, 10000,
                                             10, -10, 0, 9000)
    return codec.encode(msg)


def _unknown_id_frame(rng: random.Random, sysid: int) -> bytes:
    while True:
        msg_id = rng.randint(1000, 2**24 - 1)
        if msg_id not in mavlink.mavlink_map:
            break
    n = rng.randint(1, 255)
    header = bytes((0xFD, n, 0, 0, rng.randint(0, 255), sysid, rng.randint(1, 200))) + msg_id.to_bytes(3, "little")
    return header + rng.randbytes(n) + rng.randbytes(2)  # the CRC cannot be checked without CRC_EXTRA


def junk_pool(n: int, seed: int = 1, vehicle_sysid: int = 1,
              mix: dict[str, float] | None = None) -> list[tuple[str, bytes]]:
    """*n* (kind, datagram) pairs, the kinds drawn with the weights of *mix*."""
    rng = random.Random(seed)
    weights = mix or DEFAULT_MIX
    kinds = rng.choices(list(weights), weights=list(weights.values()), k=n)
    out = []
    for kind in kinds:
        if kind == "other_sysid":
            data = _valid_frame(rng, _other_sysid(rng, vehicle_sysid))
        elif kind == "unknown_id":
            data = _unknown_id_frame(rng, _other_sysid(rng, vehicle_sysid))
        elif kind == "garbage":
            data = rng.randbytes(rng.randint(10, 280))
        else:
            raise ValueError(f"unknown junk kind {kind!r} (known: {', '.join(KINDS)})")
        out.append((kind, data))
    return out


def socket_drops(port: int, host: str = "127.0.0.1") -> int | None:
    """The kernel's receive-drop counter of the UDP socket bound to *host*:*port* (Linux), else None."""
    want = f"{socket.htonl(int.from_bytes(socket.inet_aton(host), 'big')):08X}:{port:04X}"
    any_addr = f"00000000:{port:04X}"
    try:
        with open("/proc/net/udp") as f:
            next(f)
            for line in f:
                fields = line.split()
                if fields[1] in (want, any_addr):
                    return int(fields[-1])
    except (OSError, ValueError, IndexError, StopIteration):
        return None
    return None


def peak_rss_mib(pid: int | str = "self") -> float | None:
    """Peak resident set size of process *pid* since its ``exec`` (``VmHWM`` of ``/proc/PID/status``,
    Linux), MiB; None where unavailable. Unlike ``ru_maxrss`` it does not include the copy of the
    parent a child starts as before its ``exec``."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    except (OSError, ValueError, IndexError):
        return None
    return None


def flood(host: str, port: int, rate_fps: float, seconds: float, pool: list[tuple[str, bytes]],
          stop: list[bool] | None = None, tick_s: float = 0.0005) -> dict[str, Any]:
    """Send *pool* round-robin at *rate_fps* for *seconds* (or until ``stop[0]``); what was sent."""
    stop = stop if stop is not None else [False]
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.setblocking(False)
    sent = dict.fromkeys(KINDS, 0)
    errors = 0
    max_backlog = 0
    drops_first: int | None = None
    drops_last: int | None = None
    next_probe = 0.0
    i, n_pool, total = 0, len(pool), 0
    t0 = time.perf_counter()
    now = t0
    try:
        while not stop[0] and now - t0 < seconds:
            due = int((now - t0) * rate_fps) - total
            max_backlog = max(max_backlog, due)
            for _ in range(due):
                kind, data = pool[i]
                i = (i + 1) % n_pool
                try:
                    sock.sendto(data, (host, port))
                    sent[kind] += 1
                except OSError:  # the kernel's send buffer full, nobody there: count, keep pacing
                    errors += 1
                total += 1
            if now >= next_probe:
                d = socket_drops(port, host)
                if d is not None:
                    drops_first = d if drops_first is None else drops_first
                    drops_last = d
                next_probe = now + 0.25
            time.sleep(tick_s)
            now = time.perf_counter()
    finally:
        sock.close()
    elapsed = time.perf_counter() - t0
    frames = sum(sent.values())
    ru = resource.getrusage(resource.RUSAGE_SELF)
    return {"cpu_s": ru.ru_utime + ru.ru_stime, "peak_rss_mib": peak_rss_mib(), "target": f"{host}:{port}",
            "rate_fps_target": rate_fps,
            "elapsed_s": elapsed,
            "sent_frames": frames, "sent_by_kind": sent, "send_errors": errors,
            "achieved_fps": frames / elapsed if elapsed > 0 else 0.0, "max_backlog_frames": max_backlog,
            "target_socket_drops": (drops_last - drops_first) if drops_first is not None
            and drops_last is not None else None}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--target", required=True, metavar="HOST:PORT")
    ap.add_argument("--rate-fps", type=float, default=10_000.0, help="datagrams (frames) per second")
    ap.add_argument("--seconds", type=float, default=3600.0, help="stop after this long (or on SIGTERM)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--vehicle-sysid", type=int, default=1, help="the system id the junk never uses")
    ap.add_argument("--pool", type=int, default=4096, help="distinct datagrams, cycled")
    args = ap.parse_args(argv)
    host, _, port = args.target.rpartition(":")
    stop = [False]

    def on_signal(*_: object) -> None:
        stop[0] = True

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    pool = junk_pool(args.pool, args.seed, args.vehicle_sysid)
    print(json.dumps(flood(host, int(port), args.rate_fps, args.seconds, pool, stop)), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
