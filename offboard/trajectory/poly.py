"""Piecewise polynomials in time: the representation of every straight leg, min-snap path and CSV spline.

Piece i covers [t_i, t_{i+1}] (s) and holds, per axis, the coefficients a_0 … a_d of
p(u) = Σ a_k u^k in its local time u = t − t_i (s), ascending powers. :meth:`at` evaluates
p, ṗ, p̈ and the jerk p⃛ at one time in pure-Python float math (Horner; the control loop calls it once
per tick); :meth:`many` evaluates many times at once with numpy (planning and checks).
Outside [t_0, t_N] the first / last piece is evaluated at its end: the path holds, at the derivatives
it had there (callers clamp τ to the duration and put the end at rest themselves).
"""

from __future__ import annotations

import bisect
from collections.abc import Sequence

import numpy as np

#: Value and first three time derivatives per axis: ((p…), (ṗ…), (p̈…), (p⃛…)).
Derivs = tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...], tuple[float, ...]]


class PiecewisePolynomial:
    """``breaks_s`` (N + 1 increasing times) and ``coeffs`` (N × axes × (degree + 1), local time, ascending)."""

    __slots__ = ("_breaks", "_coef", "_inner", "axes", "breaks_s", "coeffs", "degree")

    def __init__(self, breaks_s: Sequence[float] | np.ndarray, coeffs: np.ndarray) -> None:
        b = np.asarray(breaks_s, dtype=float)
        c = np.asarray(coeffs, dtype=float)
        if c.ndim != 3 or len(b) != c.shape[0] + 1 or c.shape[0] == 0:
            raise ValueError(f"expected N + 1 breaks and N × axes × (degree + 1) coefficients, got {b.shape}, "
                             f"{c.shape}")
        if not np.all(np.diff(b) > 0.0):
            raise ValueError("breaks must increase")
        self.breaks_s = b
        self.coeffs = c
        self.axes = c.shape[1]
        self.degree = c.shape[2] - 1
        # Plain Python floats for the per-tick path (numpy scalars are slow in float math).
        self._breaks = [float(x) for x in b]
        self._inner = self._breaks[1:-1]
        self._coef = [[[float(x) for x in axis] for axis in piece] for piece in c]

    @property
    def duration_s(self) -> float:
        return self._breaks[-1] - self._breaks[0]

    def at(self, t_s: float) -> Derivs:
        """(p, ṗ, p̈, p⃛) per axis at *t_s* (clamped into the breaks)."""
        br = self._breaks
        t = br[0] if t_s < br[0] else (br[-1] if t_s > br[-1] else t_s)
        i = bisect.bisect_right(self._inner, t)
        u = t - br[i]
        p: list[float] = []
        v: list[float] = []
        a: list[float] = []
        j: list[float] = []
        for c in self._coef[i]:
            # Horner on the Taylor coefficients p^(m)(u) / m!, m = 0..3, together.
            p0 = p1 = p2 = p3 = 0.0
            for k in range(len(c) - 1, -1, -1):
                p3 = p3 * u + p2
                p2 = p2 * u + p1
                p1 = p1 * u + p0
                p0 = p0 * u + c[k]
            p.append(p0)
            v.append(p1)
            a.append(2.0 * p2)
            j.append(6.0 * p3)
        return tuple(p), tuple(v), tuple(a), tuple(j)

    def many(self, t_s: np.ndarray) -> np.ndarray:
        """Shape (4, axes, len(t_s)): p, ṗ, p̈, p⃛ at each time (clamped into the breaks)."""
        t = np.clip(np.asarray(t_s, dtype=float), self.breaks_s[0], self.breaks_s[-1])
        i = np.clip(np.searchsorted(self.breaks_s, t, side="right") - 1, 0, len(self._coef) - 1)
        u = t - self.breaks_s[i]
        c = self.coeffs[i]  # (n, axes, d + 1)
        out = np.zeros((4, self.axes, len(t)))
        for k in range(self.degree, -1, -1):
            out[3] = out[3] * u + out[2]
            out[2] = out[2] * u + out[1]
            out[1] = out[1] * u + out[0]
            out[0] = out[0] * u + c[:, :, k].T
        out[2] *= 2.0
        out[3] *= 6.0
        return out


def hermite5(h: np.ndarray, y0: np.ndarray, v0: np.ndarray, a0: np.ndarray, y1: np.ndarray, v1: np.ndarray,
             a1: np.ndarray) -> np.ndarray:
    """Coefficients (local time, ascending, shape (..., 6)) of the quintic through (y, ẏ, ÿ) at both ends of
    intervals of length *h* — the unique polynomial of degree ≤ 5 matching them (so one of lower degree that
    matches them, e.g. a cubic spline's piece, is reproduced exactly)."""
    h = np.asarray(h, dtype=float)
    # In x = u / h: c0..c2 from the start; c3..c5 solve the three end conditions.
    c0, c1, c2 = y0, v0 * h, 0.5 * a0 * h * h
    d0 = y1 - (c0 + c1 + c2)
    d1 = v1 * h - (c1 + 2.0 * c2)
    d2 = a1 * h * h - 2.0 * c2
    c3 = 10.0 * d0 - 4.0 * d1 + 0.5 * d2
    c4 = -15.0 * d0 + 7.0 * d1 - d2
    c5 = 6.0 * d0 - 3.0 * d1 + 0.5 * d2
    xs = np.stack([c0, c1, c2, c3, c4, c5], axis=-1)
    powers = np.stack([h ** k for k in range(6)], axis=-1)
    return xs / powers
