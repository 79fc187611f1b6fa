"""``offboard paper``: run a scenario on the paper's plant and write metrics, series and figures."""

from __future__ import annotations

import contextlib
import csv
import json
from pathlib import Path
from typing import Any

import numpy as np

from offboard.conf import to_plain
from offboard.metrics import paper_metrics
from offboard.plots import plots_available, write_figures
from offboard.recording.writer import Recorder
from offboard.scenario import load_scenario
from offboard.simulate import COLUMNS, SimResult, simulate


def write_outputs(res: SimResult, metrics: dict[str, Any], out_dir: Path, figures: bool = True) -> list[Path]:
    """metrics.json, series.npz + series.csv, the resolved scenario and (if possible) the figures."""
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    path = out_dir / "metrics.json"
    path.write_text(json.dumps(metrics, indent=2) + "\n")
    written.append(path)
    np.savez_compressed(out_dir / "series.npz", **res.series)
    written.append(out_dir / "series.npz")
    with open(out_dir / "series.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(COLUMNS)
        cols = [res.series[c] for c in COLUMNS]
        for row in zip(*cols):
            w.writerow([f"{v:.9g}" for v in row])
    written.append(out_dir / "series.csv")
    (out_dir / "scenario.resolved.json").write_text(json.dumps(to_plain(res.scenario), indent=2) + "\n")
    written.append(out_dir / "scenario.resolved.json")
    if figures and plots_available():
        written += write_figures(res.series, out_dir, title=f"({res.scenario.controller.variant})")
    return written


def _fmt(v: Any, scale: float = 1.0, digits: int = 3) -> str:
    if v is None:
        return "—"
    if isinstance(v, bool):
        return "yes" if v else "no"
    return f"{v * scale:.{digits}f}"


SUMMARY_ROWS = (
    ("diverged", "diverged", 1.0, 0),
    ("settle (5 cm) [s]", "settle_time_s", 1.0, 2),
    ("RMS error last 10 s [mm]", "rms_position_error_m", 1e3, 2),
    ("final position error [mm]", "final_position_error_m", 1e3, 2),
    ("final yaw error [mrad]", "final_yaw_error_rad", 1e3, 2),
    ("u1 mean last 4π s [N]", "u1_mean_last_period_n", 1.0, 3),
    ("u1 min [N]", "u1_min_n", 1.0, 2),
    ("u1 max [N]", "u1_max_n", 1.0, 2),
    ("max tilt [deg]", "max_tilt_rad", 57.29577951308232, 1),
    ("wall time [s]", "wall_time_s", 1.0, 2),
)


def summary_table(runs: list[dict[str, Any]]) -> str:
    """A text table, one column per run (variant)."""
    head = ["metric", *[r["variant"] for r in runs]]
    rows = [head]
    for label, key, scale, digits in SUMMARY_ROWS:
        rows.append([label, *[_fmt(r.get(key), scale, digits) for r in runs]])
    rows.append(["max |d − d̂| after 5 s (x,y,z)",
                 *[",".join(_fmt(v, 1.0, 3) for v in r["ndo_max_abs_error_after_5s"][:3]) for r in runs]])
    rows.append(["δ̂ final (x,y,z)", *[",".join(_fmt(v, 1.0, 2) for v in r["delta_hat_final"][:3]) for r in runs]])
    widths = [max(len(row[i]) for row in rows) for i in range(len(head))]
    lines = ["  ".join(cell.ljust(w) for cell, w in zip(row, widths)) for row in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def run_paper(scenario: str | None, sets: list[str], out: Path, variants: list[str] | None,
              figures: bool = True, record: bool = False) -> list[dict[str, Any]]:
    results = []
    for variant in variants or [None]:
        extra = [f"controller.variant={variant}"] if variant else []
        sc = load_scenario(scenario, [*sets, *extra])
        sub = out / sc.controller.variant if variants and len(variants) > 1 else out
        sub.mkdir(parents=True, exist_ok=True)
        with contextlib.ExitStack() as stack:
            recorder = (stack.enter_context(Recorder(sub / "paper.mcap", config=to_plain(sc),
                                                     metadata={"command": "offboard paper"}))
                        if record else None)
            res = simulate(sc, recorder)
        metrics = paper_metrics(res)
        write_outputs(res, metrics, sub, figures)
        results.append(metrics)
    return results
