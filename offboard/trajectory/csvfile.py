"""Trajectory files: a CSV of timed positions (and optionally velocities, accelerations, yaw), read strictly
and interpolated smoothly.

**Format.** A header row names every column with its unit; lines starting with ``#`` and blank lines
are skipped; the columns may come in any order. The frame is the one of the position columns:

============  ====================================  ====================================
              NED (MAVSDK's names)                  ENU
============  ====================================  ====================================
time          ``t_s`` (required, strictly increasing; the first row is τ = 0)
position      ``north_m, east_m, down_m`` (required)  ``east_m, north_m, up_m`` (required)
velocity      ``vn_m_s, ve_m_s, vd_m_s``              ``ve_m_s, vn_m_s, vu_m_s``
acceleration  ``an_m_s2, ae_m_s2, ad_m_s2``           ``ae_m_s2, an_m_s2, au_m_s2``
yaw           ``yaw_rad``: heading from north,        ``yaw_rad``: from east,
              clockwise (MAVSDK's yaw)                counter-clockwise (ROS REP-103)
============  ====================================  ====================================

Velocity and acceleration columns come as sets of three, acceleration only with velocity. A file
starts and ends at rest: with velocity columns, the first and last rows' velocity must be 0 (within
1 mm/s).

**Interpolation.** Each interval between rows is the quintic that matches p, ṗ, p̈ at both rows
(:func:`offboard.trajectory.poly.hermite5`), so the position is C² everywhere and every given value
is met exactly. Where only positions are given, ṗ and p̈ at the rows are those of the C² cubic spline
through them, clamped to ṗ = 0 at the ends (so the quintic pieces *are* that spline, whose error on a
smooth path is at most 5/384 h⁴ max |p⁽⁴⁾|, Hall & Meyer 1976); with velocities but no accelerations, p̈
is the slope of the C² cubic spline through the velocities (ends: second-order one-sided differences).
The ``yaw_rad`` column is unwrapped and splined the same way, with zero rate at the ends.

Every error names the file, the line and the column.
"""

from __future__ import annotations

import csv
import difflib
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from offboard import frames
from offboard.conf import read_text
from offboard.trajectory.limits import Limits, TrajectoryError, Violation, sample_arrays
from offboard.trajectory.poly import PiecewisePolynomial, hermite5

#: The columns of each frame, ENU axis order (x east, y north, z up) within each group.
FRAMES: dict[str, dict[str, tuple[str, ...]]] = {
    "ned": {"position": ("east_m", "north_m", "down_m"), "velocity": ("ve_m_s", "vn_m_s", "vd_m_s"),
            "acceleration": ("ae_m_s2", "an_m_s2", "ad_m_s2")},
    "enu": {"position": ("east_m", "north_m", "up_m"), "velocity": ("ve_m_s", "vn_m_s", "vu_m_s"),
            "acceleration": ("ae_m_s2", "an_m_s2", "au_m_s2")},
}
#: The same columns as a NED file lists them (MAVSDK's order), for messages.
NED_ORDER = ("t_s", "north_m", "east_m", "down_m", "vn_m_s", "ve_m_s", "vd_m_s", "an_m_s2", "ae_m_s2", "ad_m_s2",
             "yaw_rad")
ENU_ORDER = ("t_s", "east_m", "north_m", "up_m", "ve_m_s", "vn_m_s", "vu_m_s", "ae_m_s2", "an_m_s2", "au_m_s2",
             "yaw_rad")
KNOWN = tuple(dict.fromkeys(NED_ORDER + ENU_ORDER))
#: |v| at the first and last rows, m/s: "at rest".
REST_TOL_M_S = 1e-3
#: Samples per interval in the limit checks (both rows included).
CHECK_SAMPLES = 9
#: The most data rows a file may have (100 Hz for 1000 s).
MAX_ROWS = 100_000


@dataclass(frozen=True)
class CsvPath:
    """A trajectory file read and interpolated (ENU)."""

    file: str
    frame: str  #: "ned" or "enu"
    columns: tuple[str, ...]
    #: File line of each data row (1-based), and its time shifted to start at 0, s.
    lines: tuple[int, ...]
    t_s: np.ndarray
    #: The first row's t_s (τ = 0), s.
    t0_s: float
    path: PiecewisePolynomial
    #: The ``yaw_rad`` column as an ENU heading (None: no such column).
    yaw: PiecewisePolynomial | None

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1])

    def has(self, group: str) -> bool:
        return FRAMES[self.frame][group][0] in self.columns

    def where(self, tau_s: float) -> str:
        """The line (or lines) of the file around *tau_s*."""
        k = int(np.searchsorted(self.t_s, tau_s, side="right")) - 1
        k = min(max(k, 0), len(self.t_s) - 1)
        if abs(self.t_s[k] - tau_s) <= 1e-9 or k == len(self.t_s) - 1:
            return f"line {self.lines[k]}"
        return f"between lines {self.lines[k]} and {self.lines[k + 1]}"


def _shown(frame: str, group: str) -> tuple[str, ...]:
    """A group's columns in the order a file of *frame* names them (NED: north, east, down)."""
    cols = FRAMES[frame][group]
    return (cols[1], cols[0], cols[2]) if frame == "ned" else cols


def _err(path: str, where: str, text: str) -> TrajectoryError:
    return TrajectoryError(f"{path}: {where}: {text}")


def _hint(name: str, frame: str | None) -> str:
    other = {"ned": ENU_ORDER, "enu": NED_ORDER}.get(frame or "", ())
    own = {"ned": NED_ORDER, "enu": ENU_ORDER}.get(frame or "", KNOWN)
    if frame is not None and name in other and name not in own:
        return f" ({name} is a column of {'ENU' if frame == 'ned' else 'NED'} files; this file is {frame.upper()})"
    close = difflib.get_close_matches(name, list(KNOWN), n=1, cutoff=0.5)
    if close:
        return f" (did you mean {close[0]!r}? every column names its unit: _s, _m, _m_s, _m_s2, _rad)"
    return f" (known columns: {', '.join(own)})"


def read_rows(path: str | Path) -> tuple[list[str], list[int], np.ndarray]:
    """The header, the line number and the values of every data row (errors name file, line, column)."""
    p = Path(path)
    text = read_text(p, TrajectoryError, "trajectory file")
    header: list[str] | None = None
    lines: list[int] = []
    rows: list[list[float]] = []
    for number, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        if not stripped or stripped.startswith("#"):
            continue
        try:
            fields = [f.strip() for f in next(csv.reader([line]))]
        except csv.Error as exc:
            raise _err(str(p), f"line {number}", f"not CSV: {exc}") from None
        if header is None:
            header = fields
            continue
        if len(fields) != len(header):
            raise _err(str(p), f"line {number}", f"expected {len(header)} values ({', '.join(header)}), got "
                                                 f"{len(fields)}")
        row = []
        for col, field_ in zip(header, fields):
            try:
                x = float(field_)
            except ValueError:
                raise _err(str(p), f"line {number}, column {col}", f"not a number: {field_!r}") from None
            if not math.isfinite(x):
                raise _err(str(p), f"line {number}, column {col}", f"must be finite, got {field_!r}")
            row.append(x)
        rows.append(row)
        lines.append(number)
        if len(rows) > MAX_ROWS:
            raise _err(str(p), f"line {number}", f"more than {MAX_ROWS} data rows")
    if header is None:
        raise TrajectoryError(f"{p}: the file is empty: expected a header row naming the columns with their units, "
                              "e.g. t_s,north_m,east_m,down_m")
    return header, lines, np.array(rows, dtype=float).reshape(len(rows), len(header))


def _columns(path: str, header: list[str]) -> str:
    """Check the header; the frame ("ned" / "enu")."""
    seen: set[str] = set()
    for col in header:
        if col in seen:
            raise _err(path, "header", f"column {col!r} appears twice")
        seen.add(col)
    frame = "ned" if "down_m" in seen else ("enu" if "up_m" in seen else None)
    if "down_m" in seen and "up_m" in seen:
        raise _err(path, "header", "both down_m (NED) and up_m (ENU): a file is in one frame")
    for col in header:
        if col not in (NED_ORDER if frame == "ned" else ENU_ORDER if frame == "enu" else KNOWN):
            raise _err(path, f"header, column {col!r}", f"unknown column{_hint(col, frame)}")
    if frame is None:
        raise _err(path, "header", "missing column down_m (a NED file: t_s,north_m,east_m,down_m) or up_m "
                                   "(an ENU file: t_s,east_m,north_m,up_m)")
    need = ("t_s", *FRAMES[frame]["position"])
    for col in need:
        if col not in seen:
            raise _err(path, "header", f"missing column {col} (a {frame.upper()} file needs "
                                       f"{', '.join(NED_ORDER[:4] if frame == 'ned' else ENU_ORDER[:4])})")
    for group in ("velocity", "acceleration"):
        cols = _shown(frame, group)
        have = [c for c in cols if c in seen]
        if have and len(have) < 3:
            missing = [c for c in cols if c not in seen]
            raise _err(path, "header", f"{group} columns come as a set of three ({', '.join(cols)}): missing "
                                       f"{', '.join(missing)}")
    if FRAMES[frame]["acceleration"][0] in seen and FRAMES[frame]["velocity"][0] not in seen:
        raise _err(path, "header", f"acceleration columns need the velocity columns "
                                   f"({', '.join(_shown(frame, 'velocity'))})")
    return frame


def clamped_spline(t: np.ndarray, y: np.ndarray, d0: np.ndarray, dn: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The C² cubic spline through (t, y) (y: n × m) with end slopes d0, dn (m): its slope and second
    derivative at every knot, each n × m (tridiagonal system in the second derivatives, Thomas algorithm)."""
    n = len(t)
    h = np.diff(t)
    dy = np.diff(y, axis=0) / h[:, None]
    lower = np.zeros(n)
    diag = np.zeros(n)
    upper = np.zeros(n)
    rhs = np.zeros_like(y, dtype=float)
    diag[0], upper[0] = 2.0 * h[0], h[0]
    rhs[0] = 6.0 * (dy[0] - d0)
    diag[-1], lower[-1] = 2.0 * h[-1], h[-1]
    rhs[-1] = 6.0 * (dn - dy[-1])
    lower[1:-1], diag[1:-1], upper[1:-1] = h[:-1], 2.0 * (h[:-1] + h[1:]), h[1:]
    rhs[1:-1] = 6.0 * (dy[1:] - dy[:-1])
    # Forward sweep, back substitution.
    c = np.zeros(n)
    d = np.zeros_like(rhs)
    c[0] = upper[0] / diag[0]
    d[0] = rhs[0] / diag[0]
    for k in range(1, n):
        den = diag[k] - lower[k] * c[k - 1]
        c[k] = upper[k] / den
        d[k] = (rhs[k] - lower[k] * d[k - 1]) / den
    m2 = np.zeros_like(rhs)
    m2[-1] = d[-1]
    for k in range(n - 2, -1, -1):
        m2[k] = d[k] - c[k] * m2[k + 1]
    slope = np.empty_like(rhs)
    slope[:-1] = dy - h[:, None] * (2.0 * m2[:-1] + m2[1:]) / 6.0
    slope[-1] = dn
    return slope, m2


def _end_slopes(t: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Second-order one-sided differences at both ends (first-order with two rows)."""
    if len(t) < 3:
        s = (y[1] - y[0]) / (t[1] - t[0])
        return s, s

    def one_sided(t0: float, t1: float, t2: float, y0: np.ndarray, y1: np.ndarray, y2: np.ndarray) -> np.ndarray:
        h1, h2 = t1 - t0, t2 - t0
        return (-(h1 + h2) / (h1 * h2) * y0 + h2 / (h1 * (h2 - h1)) * y1 - h1 / (h2 * (h2 - h1)) * y2)

    return (one_sided(t[0], t[1], t[2], y[0], y[1], y[2]), one_sided(t[-1], t[-2], t[-3], y[-1], y[-2], y[-3]))


def _quintic(t: np.ndarray, p: np.ndarray, v: np.ndarray, a: np.ndarray) -> PiecewisePolynomial:
    h = np.diff(t)[:, None]
    coeffs = hermite5(h, p[:-1], v[:-1], a[:-1], p[1:], v[1:], a[1:])  # (n − 1, m, 6)
    return PiecewisePolynomial(t, coeffs)


def read_csv(path: str | Path) -> CsvPath:
    """Read and interpolate a trajectory file (module docstring); :class:`TrajectoryError` names what is wrong."""
    name = str(path)
    header, lines, data = read_rows(path)
    frame = _columns(name, header)
    if len(data) < 2:
        raise _err(name, "data", f"{len(data)} data row(s): a trajectory needs at least two")
    col = {c: data[:, i] for i, c in enumerate(header)}
    t = col["t_s"]
    for k in range(1, len(t)):
        if not t[k] > t[k - 1]:
            raise _err(name, f"line {lines[k]}, column t_s", f"time {t[k]:g} s does not increase (line "
                                                             f"{lines[k - 1]} has {t[k - 1]:g} s)")
    tau = t - t[0]

    def group(g: str) -> np.ndarray | None:
        cols = FRAMES[frame][g]
        if cols[0] not in col:
            return None
        x, y, z = (col[c] for c in cols)
        return np.column_stack([x, y, -z if frame == "ned" else z])  # ENU: z up

    pos = group("position")
    vel = group("velocity")
    acc = group("acceleration")
    assert pos is not None
    zero = np.zeros(3)
    if vel is None:
        vel, acc = clamped_spline(tau, pos, zero, zero)
    else:
        for k in (0, len(tau) - 1):
            if float(np.linalg.norm(vel[k])) > REST_TOL_M_S:
                raise _err(name, f"line {lines[k]}, columns {', '.join(_shown(frame, 'velocity'))}",
                           f"a trajectory {'starts' if k == 0 else 'ends'} at rest (|v| <= {REST_TOL_M_S:g} m/s), "
                           f"got {float(np.linalg.norm(vel[k])):.4g} m/s")
        if acc is None:
            acc = clamped_spline(tau, vel, *_end_slopes(tau, vel))[0]
    yaw = None
    if "yaw_rad" in col:
        heading = np.unwrap(col["yaw_rad"])
        heading = frames.heading_ned_to_enu(heading) if frame == "ned" else heading
        rate, yacc = clamped_spline(tau, heading[:, None], np.zeros(1), np.zeros(1))
        yaw = _quintic(tau, heading[:, None], rate, yacc)
    return CsvPath(file=name, frame=frame, columns=tuple(header), lines=tuple(lines), t_s=tau, t0_s=float(t[0]),
                   path=_quintic(tau, pos, vel, acc), yaw=yaw)


def _columns_of(csv_path: CsvPath, v: Violation) -> str:
    f = FRAMES[csv_path.frame]
    if v.quantity == "geofence":
        return f["position"][v.axis or 0]
    if v.quantity.startswith("yaw"):
        return "yaw_rad"
    group = "velocity" if v.quantity.startswith("speed") else "acceleration"
    source = group if csv_path.has(group) else ("velocity" if csv_path.has("velocity") else "position")
    cols = f[source]
    vertical = v.quantity.endswith(("up_m_s", "down_m_s", "up_m_s2", "down_m_s2"))
    picked = cols[2:] if vertical else _shown(csv_path.frame, source)[:2]
    if source != group:
        return f"{', '.join(picked)} (the {group} interpolated from them)"
    return ", ".join(picked)


def check_csv(csv_path: CsvPath, limits: Limits) -> None:
    """The interpolated path against *limits* (geofence, speeds, accelerations, tilt; the yaw column's rate
    and acceleration), sampled at every row and in between; the first violation names its line(s) and
    column(s)."""
    t = csv_path.t_s
    x = np.linspace(0.0, 1.0, CHECK_SAMPLES)
    taus = np.unique(np.concatenate([(t[:-1, None] + np.diff(t)[:, None] * x[None, :]).ravel(), t]))
    d = csv_path.path.many(taus)
    if csv_path.yaw is not None:
        y = csv_path.yaw.many(taus)
        yaw_rate, yaw_acc = y[1, 0], y[2, 0]
    else:
        yaw_rate = yaw_acc = np.zeros_like(taus)
    _, bad = sample_arrays(taus, d[0], d[1], d[2], yaw_rate, yaw_acc, limits)
    if bad is not None:
        raise _err(csv_path.file, f"{csv_path.where(bad.tau_s)} (t_s {csv_path.t0_s + bad.tau_s:.3f}), "
                                  f"column {_columns_of(csv_path, bad)}", bad.describe())
