"""``offboard bench``: speed measurements of the control core and the simulations.

Timings are medians over repetitions with ``time.perf_counter``; they describe this machine only
and belong in the README with the machine named, never in a pass/fail test.
"""

from __future__ import annotations

import json
import platform
import statistics
import time
from pathlib import Path
from typing import Any

from offboard.control import make_controller
from offboard.control.ndo import DisturbanceObserver
from offboard.control.types import Reference, VehicleState
from offboard.scenario import load_scenario
from offboard.simulate import simulate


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


def run_bench(out_dir: Path | None, quick: bool = False) -> dict[str, Any]:
    n, repeats = (2000, 3) if quick else (20000, 5)
    results: dict[str, Any] = {
        "machine": {"python": platform.python_version(), "implementation": platform.python_implementation(),
                    "processor": platform.processor() or platform.machine(), "system": platform.platform()},
    }
    for variant in ("robust", "paper", "pid"):
        for output in ("torque", "rates"):
            results[f"controller_step_us.{variant}.{output}"] = controller_step_us(variant, output, n, repeats)
    obs = DisturbanceObserver(10.0)
    v = [0.0]

    def ndo_step() -> None:
        v[0] += 1e-4
        obs.update(v[0], 0.001)
        obs.applied(0.5)

    results["ndo_step_us"] = _per_call_us(ndo_step, n * 5, repeats)
    walls = []
    for _ in range(1 if quick else 3):
        res = simulate(load_scenario())
        walls.append(res.wall_time_s)
    results["paper_scenario_30s_1khz_wall_s"] = min(walls)
    results["paper_scenario_real_time_factor"] = 30.0 / min(walls)
    width = max(len(k) for k in results)
    for key, value in results.items():
        if key == "machine":
            print(f"{'machine'.ljust(width)}  {value['processor']}, {value['implementation']} {value['python']}")
        else:
            print(f"{key.ljust(width)}  {value:10.2f}")
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
        (out_dir / "bench.json").write_text(json.dumps(results, indent=2) + "\n")
        print(f"wrote {out_dir / 'bench.json'}")
    return results
