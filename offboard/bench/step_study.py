"""The mock's physics step against a fine reference: ``python -m offboard.bench.step_study``.

The daemon (its defaults, the robust law) flies the in-process mock (PX4 personality, ``quad-x``,
exact telemetry: ``estimator.model: ideal``) in lockstep through three missions — ``hover-3m``
(take-off and hover), ``figure8`` (tracking) and a 5 m position step (HIL ``step-position``) — once
per physics step ``physics_dt_s`` (the reference: the finest, 0.25 ms). Per mission and step it
reports, against the reference flight at the same tick times: the RMS and the largest difference of
the flown position (m) and of the attitude (the angle between the two attitudes, rad), the mission's
tracking error (RMS distance from the law's reference, for scale) and the wall time. The steps must divide
the lockstep frame (the loop period) and the telemetry intervals (4 ms at 250 Hz).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from offboard.daemon.mission import Mission, load_mission

STEPS_S = (0.00025, 0.0005, 0.001, 0.002)
_STEP_MISSION = """name: step-position
segments:
  - {kind: hover, position_enu_m: [0.0, 0.0, 5.0], yaw_enu_rad: 1.5708, acceptance_m: 0.05, hold_s: 10.0}
  - {kind: hover, position_enu_m: [3.0, 4.0, 5.0], yaw_enu_rad: 1.5708, acceptance_m: 0.05, hold_s: 15.0}
land_at_end: true
"""


def missions(tmp: Path) -> dict[str, Mission]:
    step = tmp / "step-position.yaml"
    step.write_text(_STEP_MISSION)
    return {"hover": load_mission("hover-3m"), "figure8": load_mission("figure8"), "step": load_mission(str(step))}


async def fly(mission: Mission, dt_s: float) -> tuple[dict[str, np.ndarray], dict[str, Any], float]:
    from offboard.demo import fly_mock

    t0 = time.perf_counter()
    run = await fly_mock("px4", mission, mock_overrides=[({"vehicle": "quad-x", "estimator": {"model": "ideal"},
                                                           "physics_dt_s": dt_s}, "step study")],
                         # The daemon's HEARTBEAT watchdog counts wall time: the finest step is slow.
                         offboard_overrides=[({"daemon": {"heartbeat_lost_s": 120.0}}, "step study")],
                         name="step-study", command="offboard.bench.step_study")
    wall = time.perf_counter() - t0
    if not run.result.ok:
        raise RuntimeError(f"{mission.name} at physics_dt_s={dt_s}: {run.result.reason}")
    return {k: np.asarray(v, float) for k, v in run.result.record.rows.items()}, run.metrics, wall


def _angle(a: dict[str, np.ndarray], b: dict[str, np.ndarray], n: int) -> np.ndarray:
    """Angle between two ZYX-Euler attitudes per row, rad."""
    def quat(r: dict[str, np.ndarray]) -> np.ndarray:
        cr, sr = np.cos(r["roll_rad"][:n] / 2), np.sin(r["roll_rad"][:n] / 2)
        cp, sp = np.cos(r["pitch_rad"][:n] / 2), np.sin(r["pitch_rad"][:n] / 2)
        cy, sy = np.cos(r["yaw_rad"][:n] / 2), np.sin(r["yaw_rad"][:n] / 2)
        return np.stack([cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                         cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy])
    dot = np.abs(np.sum(quat(a) * quat(b), axis=0))
    return 2 * np.arccos(np.clip(dot, 0.0, 1.0))


def compare(ref: dict[str, np.ndarray], rows: dict[str, np.ndarray]) -> dict[str, float]:
    n = min(len(ref["t_s"]), len(rows["t_s"]))
    assert np.array_equal(ref["t_s"][:n], rows["t_s"][:n]), "the flights tick at different times"
    d = np.sqrt(sum((ref[k][:n] - rows[k][:n]) ** 2 for k in ("x_m", "y_m", "z_m")))
    ang = _angle(ref, rows, n)
    return {"pos_rms_m": float(np.sqrt(np.mean(d ** 2))), "pos_max_m": float(d.max()),
            "att_rms_rad": float(np.sqrt(np.mean(ang ** 2))), "att_max_rad": float(ang.max()),
            "rows": float(n), "rows_ref": float(len(ref["t_s"]))}


def _tracking_rms_m(rows: dict[str, np.ndarray]) -> float:
    """RMS distance between the flown position and the law's reference over the flight, m: the
    control error itself, for scale."""
    e2 = sum((rows[f"{c}_m"] - rows[f"ref_{c}"]) ** 2 for c in "xyz")
    return float(np.sqrt(np.mean(e2)))


def run(steps: tuple[float, ...] = STEPS_S) -> list[dict[str, Any]]:
    out = []
    with tempfile.TemporaryDirectory() as d:
        for kind, mission in missions(Path(d)).items():
            flights = {dt: asyncio.run(fly(mission, dt)) for dt in steps}
            ref_rows = flights[min(steps)][0]
            for dt, (rows, metrics, wall) in flights.items():
                out.append({"mission": kind, "physics_dt_s": dt, **compare(ref_rows, rows), "wall_s": wall,
                            "tracking_rms_m": _tracking_rms_m(rows), "sim_s": metrics["sim_time_s"]})
    return out


def format_rows(rows: list[dict[str, Any]]) -> str:
    lines = [f"{'mission':8s} {'step ms':>7s} {'pos RMS mm':>10s} {'pos max mm':>10s} {'att RMS mrad':>12s} "
             f"{'att max mrad':>12s} {'tracking RMS mm':>15s} {'wall s':>7s}"]
    for r in rows:
        lines.append(f"{r['mission']:8s} {1e3 * r['physics_dt_s']:7.2f} {1e3 * r['pos_rms_m']:10.3f} "
                     f"{1e3 * r['pos_max_m']:10.3f} {1e3 * r['att_rms_rad']:12.3f} {1e3 * r['att_max_rad']:12.3f} "
                     f"{1e3 * r['tracking_rms_m']:15.1f} {r['wall_s']:7.2f}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps-ms", type=float, nargs="+", help="physics steps, ms (the finest is the reference)")
    ap.add_argument("--out", type=Path, help="write the rows as JSON here")
    args = ap.parse_args(argv)
    steps = tuple(s * 1e-3 for s in args.steps_ms) if args.steps_ms else STEPS_S
    rows = run(steps)
    print(format_rows(rows))
    if args.out:
        args.out.write_text(json.dumps(rows, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
