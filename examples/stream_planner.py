"""A planner in another process: streams a path to `offboard run --reference` over raw pymavlink.

    offboard run --connect udpin:0.0.0.0:14540 --reference udpin:127.0.0.1:14600   # the daemon (PX4 SITL)
    python examples/stream_planner.py --reference udpout:127.0.0.1:14600            # this planner

It waits until the daemon relays the vehicle's state on the reference link and the take-off is done,
then streams SET_POSITION_TARGET_LOCAL_NED (position, velocity, acceleration, yaw; MAV_FRAME_LOCAL_NED)
at 50 Hz along a circle planned with ``offboard.Trajectory`` — timed on the vehicle's own clock (the
relayed LOCAL_POSITION_NED's time_boot_ms), so it flies the same at any simulation speed — holds the
end for a while, then sends MAV_CMD_NAV_LAND: the daemon lands the vehicle and exits. Any MAVLink
program in any language can do the same; nothing here but the path's maths comes from this project.
"""

from __future__ import annotations

import argparse
import math
import sys
import time

from pymavlink import mavutil

from offboard import Trajectory
from offboard.control.types import Reference

POS_VEL_ACC_YAW = 0b0000_1000_0000_0000  # ignore yaw_rate only (POSITION_TARGET_TYPEMASK)


def enu_to_ned(v: tuple[float, float, float]) -> tuple[float, float, float]:
    return v[1], v[0], -v[2]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reference", default="udpout:127.0.0.1:14600", help="the daemon's --reference link")
    ap.add_argument("--radius-m", type=float, default=2.0)
    ap.add_argument("--speed-m-s", type=float, default=1.5)
    ap.add_argument("--turns", type=float, default=1.0)
    ap.add_argument("--rate-hz", type=float, default=50.0)
    ap.add_argument("--hold-s", type=float, default=2.0, help="keep streaming the end point this long")
    ap.add_argument("--quiet-s", type=float, default=0.0,
                    help="then send nothing this long before landing (the daemon holds the last target)")
    ap.add_argument("--timeout-s", type=float, default=120.0, help="give up waiting for the take-off")
    args = ap.parse_args(argv)

    link = mavutil.mavlink_connection(args.reference, source_system=245, source_component=190, dialect="common")
    deadline = time.monotonic() + args.timeout_s
    z0 = None
    pos = None
    while time.monotonic() < deadline:  # say hello until the daemon relays the vehicle, then wait for the climb
        link.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        msg = link.recv_match(type="LOCAL_POSITION_NED", blocking=True, timeout=0.5)
        if msg is None:
            continue
        z0 = msg.z if z0 is None else max(z0, msg.z)  # the ground (NED z is down)
        pos = msg
        if z0 - msg.z > 1.2 and abs(msg.vz) < 0.3:  # up and no longer climbing fast: the take-off is done
            break
    else:
        print("planner: no take-off seen on the reference link", file=sys.stderr)
        return 1
    assert pos is not None
    here = Reference(pos_enu_m=(pos.y, pos.x, -pos.z), yaw_rad=0.0)
    center_enu = (pos.y, pos.x + args.radius_m, -pos.z)  # the circle passes through where the vehicle is
    path = Trajectory.circle(center_enu_m=center_enu, radius_m=args.radius_m, speed_m_s=args.speed_m_s,
                             direction="counter-clockwise", turns=args.turns, start=here, yaw="velocity")
    path = path.with_lead_in(here)  # a turn on the spot to the circle's first heading
    print(f"planner: streaming a {args.radius_m:g} m circle at {args.speed_m_s:g} m/s, {path.duration_s:.1f} s",
          file=sys.stderr)
    t0_ms = pos.time_boot_ms
    now_ms = t0_ms
    period = 1.0 / args.rate_hz
    end_s = path.duration_s + args.hold_s
    while (now_ms - t0_ms) / 1e3 < end_s:
        ref = path.sample((now_ms - t0_ms) / 1e3)
        p, v, a = enu_to_ned(ref.pos_enu_m), enu_to_ned(ref.vel_enu_m_s), enu_to_ned(ref.acc_enu_m_s2)
        yaw_ned = math.atan2(math.cos(ref.yaw_rad), math.sin(ref.yaw_rad))  # heading from north, clockwise
        link.mav.set_position_target_local_ned_send(now_ms, 0, 0, mavutil.mavlink.MAV_FRAME_LOCAL_NED,
                                                    POS_VEL_ACC_YAW, *p, *v, *a, yaw_ned, 0.0)
        time.sleep(period)
        msg = link.recv_match(type="LOCAL_POSITION_NED", blocking=False)
        while msg is not None:  # the newest vehicle time
            now_ms = msg.time_boot_ms
            msg = link.recv_match(type="LOCAL_POSITION_NED", blocking=False)
    quiet_until_ms = now_ms + args.quiet_s * 1e3
    while now_ms < quiet_until_ms:
        msg = link.recv_match(type="LOCAL_POSITION_NED", blocking=True, timeout=1.0)
        if msg is not None:
            now_ms = msg.time_boot_ms
    link.mav.command_long_send(0, 0, mavutil.mavlink.MAV_CMD_NAV_LAND, 0, 0, 0, 0, math.nan, math.nan, math.nan,
                               math.nan)
    ack = link.recv_match(type="COMMAND_ACK", blocking=True, timeout=3.0)
    print(f"planner: land {'accepted' if ack is not None and ack.result == 0 else 'not acknowledged'}",
          file=sys.stderr)
    return 0 if ack is not None and ack.result == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
