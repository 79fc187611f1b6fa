"""The control law's speed: ``python -m offboard.bench.law [--quick]``.

* one step of the controller (robust NDO-SBC, the paper's exact law, the PX4-style PID; torque and
  rate output), µs, median over repetitions of *n* steps timed with ``time.perf_counter``;
* one update of the disturbance observer, µs;
* the 30 s paper scenario at 1 kHz (:func:`offboard.simulate.simulate`: plant RK4 + controller +
  recording of the series), wall s and simulated s per wall s.

Numbers describe the machine they ran on.
"""

from __future__ import annotations

import argparse
import statistics
import time
from typing import Any

from offboard.control import make_controller
from offboard.control.ndo import DisturbanceObserver
from offboard.control.types import Reference, VehicleState
from offboard.scenario import load_scenario
from offboard.simulate import simulate

#: (variant, output) pairs timed by :func:`controller_steps`.
VARIANTS = ("robust", "paper", "pid")
OUTPUTS = ("torque", "rates")


def _per_call_us(fn: Any, n: int, repeats: int) -> float:
    samples = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        samples.append((time.perf_counter() - t0) / n * 1e6)
    return statistics.median(samples)


def controller_step_us(variant: str, output: str, n: int, repeats: int) -> float:
    sc = load_scenario(sets=[f"controller.variant={variant}"])
    ctrl = make_controller(sc.controller, output=output)  # type: ignore[arg-type]
    state = VehicleState((4.9, 5.1, 9.9), (0.1, -0.1, 0.05), (0.02, -0.01, 0.09), (0.1, 0.0, -0.1))
    ref = Reference((5.0, 5.0, 10.0), 0.1)
    clock = [0.0]

    def step() -> None:
        clock[0] += 0.001
        ctrl.step(clock[0], state, ref)

    return _per_call_us(step, n, repeats)


def ndo_step_us(n: int, repeats: int) -> float:
    obs = DisturbanceObserver(10.0)
    v = [0.0]

    def step() -> None:
        v[0] += 1e-4
        obs.update(v[0], 0.001)
        obs.applied(0.5)

    return _per_call_us(step, n, repeats)


def controller_steps(quick: bool) -> dict[str, float]:
    """``{variant}_{output}_step_us`` for every variant and output."""
    n, repeats = (2000, 3) if quick else (20000, 5)
    return {f"{variant}_{output}_step_us": controller_step_us(variant, output, n, repeats)
            for variant in VARIANTS for output in OUTPUTS}


def ndo_steps(quick: bool) -> dict[str, float]:
    """``step_us``: one observer update."""
    n, repeats = (2000, 3) if quick else (20000, 5)
    return {"step_us": ndo_step_us(n * 5, repeats)}


def paper_sim(quick: bool) -> dict[str, float]:
    """The paper scenario (30 s simulated), best wall time of 1 (quick) or 3 runs."""
    walls = [simulate(load_scenario()).wall_time_s for _ in range(1 if quick else 3)]
    return {"sim_s": 30.0, "wall_s": min(walls), "x_realtime": 30.0 / min(walls)}


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repetitions, one paper run")
    args = ap.parse_args(argv)
    for key, us in controller_steps(args.quick).items():
        print(f"controller {key:24s} {us:7.2f} µs")
    print(f"observer update                    {ndo_steps(args.quick)['step_us']:7.2f} µs")
    p = paper_sim(args.quick)
    print(f"paper scenario, 30 s at 1 kHz      {p['wall_s']:7.2f} s wall ({p['x_realtime']:.1f}x real time)")


if __name__ == "__main__":
    main()
