"""PNG figures from a recorded time series (one code path for ``paper``, ``plot`` and replays).

The series is a mapping of column name → array with the columns of
:data:`offboard.simulate.COLUMNS` (missing columns are skipped). The figures mirror the paper's
Figs. 1-7: position vs target, attitude vs desired, u1, u2..u4, the 3D path, and d vs d̂.
Needs the ``plot`` extra (matplotlib); :func:`plots_available` says whether it is installed.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from offboard.simulate import CH


def plots_available() -> bool:
    return importlib.util.find_spec("matplotlib") is not None


def write_figures(series: Mapping[str, np.ndarray], out_dir: str | Path, title: str = "") -> list[Path]:
    """Write the figures that *series* has data for into *out_dir*; return their paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t = series["t_s"]
    written: list[Path] = []

    def save(fig: object, name: str) -> None:
        path = out / name
        fig.tight_layout()  # type: ignore[attr-defined]
        fig.savefig(path, dpi=110)  # type: ignore[attr-defined]
        plt.close(fig)  # type: ignore[arg-type]
        written.append(path)

    def has(*cols: str) -> bool:
        return all(c in series for c in cols)

    if has("x_m", "y_m", "z_m"):
        fig, axes = plt.subplots(3, 1, figsize=(7, 6), sharex=True)
        for ax, c, lab in zip(axes, ("x", "y", "z"), ("x (east) [m]", "y (north) [m]", "z (up) [m]")):
            ax.plot(t, series[f"{c}_m"], label=c)
            if f"ref_{c}" in series:
                ax.plot(t, series[f"ref_{c}"], "--", label=f"{c} reference")
            ax.set_ylabel(lab)
            ax.grid(True)
            ax.legend(loc="lower right")
        axes[0].set_title(f"Fig. 1 — position vs reference {title}")
        axes[-1].set_xlabel("t [s]")
        save(fig, "fig1_position.png")
    if has("roll_rad", "pitch_rad", "yaw_rad"):
        fig, axes = plt.subplots(3, 1, figsize=(7, 6), sharex=True)
        for ax, c, des in zip(axes, ("roll", "pitch", "yaw"), ("roll_des_rad", "pitch_des_rad", "ref_yaw")):
            ax.plot(t, series[f"{c}_rad"], label=c)
            if des in series:
                ax.plot(t, series[des], "--", label=f"{c} desired")
            ax.set_ylabel(f"{c} [rad]")
            ax.grid(True)
            ax.legend(loc="lower right")
        axes[0].set_title(f"Fig. 2 — attitude vs desired {title}")
        axes[-1].set_xlabel("t [s]")
        save(fig, "fig2_attitude.png")
    if has("u1_n"):
        fig, ax = plt.subplots(figsize=(7, 3))
        ax.plot(t, series["u1_n"], label="u1")
        ax.set_ylabel("u1 [N]")
        ax.set_xlabel("t [s]")
        ax.set_title(f"Fig. 3 — collective thrust {title}")
        ax.grid(True)
        save(fig, "fig3_thrust.png")
    if has("u2_n", "u3_n", "u4_n_m"):
        fig, axes = plt.subplots(3, 1, figsize=(7, 6), sharex=True)
        for ax, c, lab in zip(axes, ("u2_n", "u3_n", "u4_n_m"), ("u2 [N]", "u3 [N]", "u4 [N·m]")):
            ax.plot(t, series[c])
            ax.set_ylabel(lab)
            ax.grid(True)
        axes[0].set_title(f"Fig. 4 — attitude inputs {title}")
        axes[-1].set_xlabel("t [s]")
        save(fig, "fig4_attitude_inputs.png")
    if has("p_rad_s", "q_rad_s", "r_rad_s", "thrust_norm"):
        fig, axes = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
        for c in ("p_rad_s", "q_rad_s", "r_rad_s"):
            axes[0].plot(t, series[c], label=c.split("_")[0])
        axes[0].set_ylabel("body rate setpoint FLU [rad/s]")
        axes[0].legend(loc="upper right")
        axes[0].grid(True)
        axes[1].plot(t, series["thrust_norm"])
        axes[1].set_ylabel("normalized thrust")
        axes[1].set_xlabel("t [s]")
        axes[1].grid(True)
        axes[0].set_title(f"Offboard setpoints (thrust + body rates) {title}")
        save(fig, "fig_offboard_setpoints.png")
    if has("x_m", "y_m", "z_m"):
        fig = plt.figure(figsize=(6, 5))
        ax3 = fig.add_subplot(projection="3d")
        ax3.plot(series["x_m"], series["y_m"], series["z_m"])
        if has("ref_x", "ref_y", "ref_z"):
            ax3.scatter([series["ref_x"][-1]], [series["ref_y"][-1]], [series["ref_z"][-1]], color="r",
                        label="target")
            ax3.legend()
        ax3.set_xlabel("x [m]")
        ax3.set_ylabel("y [m]")
        ax3.set_zlabel("z [m]")
        ax3.set_title(f"Fig. 5 — trajectory {title}")
        save(fig, "fig5_trajectory_3d.png")
    for name, chans, fig_no in (("translation", CH[:3], 6), ("rotation", CH[3:], 7)):
        if not all(f"d_hat_{c}" in series for c in chans):
            continue
        fig, axes = plt.subplots(3, 1, figsize=(7, 6), sharex=True)
        for ax, c in zip(axes, chans):
            if f"d_{c}" in series:
                ax.plot(t, series[f"d_{c}"], label=f"d ({c})")
            ax.plot(t, series[f"d_hat_{c}"], "--", label=f"d̂ ({c})")
            ax.set_ylabel(c)
            ax.grid(True)
            ax.legend(loc="lower right")
        axes[0].set_title(f"Fig. {fig_no} — disturbance vs estimate, {name} {title}")
        axes[-1].set_xlabel("t [s]")
        save(fig, f"fig{fig_no}_disturbance_{name}.png")
    if has("loop_dt_s"):
        fig, ax = plt.subplots(figsize=(7, 3))
        ax.plot(t, np.asarray(series["loop_dt_s"]) * 1e3)
        ax.set_ylabel("loop period [ms]")
        ax.set_xlabel("t [s]")
        ax.grid(True)
        ax.set_title(f"Loop timing {title}")
        save(fig, "fig_loop_timing.png")
    return written
