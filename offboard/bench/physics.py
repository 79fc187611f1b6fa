"""Time one physics step of :class:`sitl_mock.multirotor.Multirotor`: ``python -m offboard.bench.physics``.

Runs a hovering vehicle through a gentle rate manoeuvre (mixer fast path) and an aggressive one
(saturating, PX4 desaturation path), with and without wind and a disturbance set, and prints µs per
step and the real-time factor at the default 1 kHz step.
"""

from __future__ import annotations

import argparse
import math
import time

from sitl_mock.disturbances import Cosine, DisturbanceSet, Noise
from sitl_mock.multirotor import Multirotor, load_vehicle


def time_steps(m: Multirotor, steps: int, aggressive: bool, wind: bool) -> float:
    """Mean wall time of one :meth:`Multirotor.step`, s."""
    m.reset(m.hover_state((0.0, 0.0, -50.0)))
    # Precompute the setpoints so the loop times the physics, not the test signal.
    amp = 6.0 if aggressive else 0.2
    sps = [(amp * math.sin(0.01 * k), 0.5 * amp * math.cos(0.013 * k), 0.3) for k in range(1000)]
    thr = [0.95 if aggressive and (k // 50) % 2 else 0.5 for k in range(1000)]
    w = (2.0, -1.0, 0.0) if wind else None
    step = m.step
    t0 = time.perf_counter()
    for k in range(steps):
        j = k % 1000
        step(thr[j], sps[j], w)
        if aggressive and j == 999:
            m.reset(m.hover_state((0.0, 0.0, -50.0)))  # keep it in the air
    return (time.perf_counter() - t0) / steps


#: (key, label, with disturbances, aggressive, wind) of the cases timed.
CASES = [("hover", "hover, gentle rates", False, False, False),
         ("wind", "+ wind", False, False, True),
         ("wind_disturbances", "+ wind + disturbances", True, False, True),
         ("aggressive", "aggressive (saturating)", False, True, False)]


def run(steps: int = 200_000, vehicle: str = "quad-x") -> dict[str, dict[str, float]]:
    """Per case key: ``step_us`` (mean wall time of one step) and ``x_realtime`` at the vehicle's step."""
    params = load_vehicle(vehicle)
    dist = DisturbanceSet([Cosine(kind="cosine", channels=["all"], amplitude=1.0, omega_rad_s=0.5),
                           Noise(kind="noise", channels=["x", "y", "z"], sigma=0.1)])
    out = {}
    for key, _, with_dist, aggressive, wind in CASES:
        m = Multirotor(params, disturbances=dist if with_dist else None)
        s = time_steps(m, steps, aggressive, wind)
        out[key] = {"step_us": s * 1e6, "x_realtime": m.dt_s / s, "rate_hz": 1 / m.dt_s}
    return out


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vehicle", default="quad-x")
    ap.add_argument("--steps", type=int, default=200_000)
    args = ap.parse_args(argv)
    res = run(args.steps, args.vehicle)
    for key, label, *_ in CASES:
        r = res[key]
        print(f"{label:28s} {r['step_us']:6.2f} µs/step   {r['x_realtime']:6.0f}× real time at {r['rate_hz']:.0f} Hz")


if __name__ == "__main__":
    main()
