"""Minimum-snap piecewise polynomials through waypoints, rest to rest, and their time allocation.

**The problem.** Knots q_0 … q_N (ENU, m) and segment durations T_1 … T_N: find the piecewise polynomial
of degree 7 that passes through every knot, starts and ends at rest (ṗ = p̈ = p⃛ = 0 at q_0 and q_N)
and minimizes the snap cost J = Σ ∫ ‖p⁽⁴⁾‖² dt.

**The closed form** (Richter, Bry & Roy 2016, the unconstrained QP). Each segment is fixed by its
end derivatives b = (p, ṗ, p̈, p⃛) at both ends (8 conditions, 8 coefficients), so continuity up to
the jerk (C³) is built in by sharing them at the knots. In the segment's normalized time
s = u / T ∈ [0, 1], with M the 8 × 8 map from coefficients to end derivatives in s and
S = diag(1, T, T², T³, 1, T, T², T³), the coefficients are c = M⁻¹ S b and

    J_i = ∫₀^T (p⁽⁴⁾)² du = T⁻⁷ cᵀ Q c = bᵀ H_i b,   H_i = T⁻⁷ S M⁻ᵀ Q M⁻¹ S,
    Q_jk = j!/(j−4)! · k!/(k−4)! / (j + k − 7)   (j, k ≥ 4).

Summed over the segments, J = xᵀ H x in the knot derivatives x, split into the fixed ones x_F (every
position, the rest conditions) and the free ones x_P (ṗ, p̈, p⃛ at interior knots); the optimum solves
H_PP x_P = −H_PF x_F (one linear solve, three right-hand sides: east, north, up). Stationarity in
x_P makes p⁽⁴⁾, p⁽⁵⁾, p⁽⁶⁾ continuous too (integrate δJ by parts: their jumps multiply δp⃛, δp̈, δṗ),
so the optimum is C⁶ at interior knots. With one segment it is the rest-to-rest polynomial
q_0 + (q_1 − q_0)(35s⁴ − 84s⁵ + 70s⁶ − 20s⁷). Times are solved normalized by their mean (the
solution of uniformly scaled times is the time-scaled solution, which keeps H well conditioned).

**Time allocation** (:func:`allocate`): start from the cruise time at the speed limit per segment (plus
a ramp on the first and last), then iterate — solve, sample, and per segment take the utilization
ρ = max(speed / limit, √(acceleration / limit)); scale all times by the largest ρ (time scaling by k
divides speeds by k and accelerations by k², so the trajectory then touches its limits and exceeds
none); shrink the segments that use less than the busiest one and keep that if the total time
dropped — until each uses at least 97 % of the limits or no step helps. The caller checks the result
on dense samples.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from offboard.trajectory.poly import PiecewisePolynomial

DEGREE = 7
#: Snap is the 4th derivative; the end derivatives shared at a knot are 0..3.
ORDER = 4


def _factorial_ratio(k: int, n: int) -> float:
    """k! / (k − n)! (0 for k < n): the n-th derivative of s^k at s = 1."""
    return float(math.perm(k, n)) if k >= n else 0.0


def _end_map() -> np.ndarray:
    """M: coefficients c (ascending) → (p, p', p'', p''') at s = 0 and at s = 1 (derivatives in s)."""
    m = np.zeros((2 * ORDER, DEGREE + 1))
    for n in range(ORDER):
        m[n, n] = math.factorial(n)
        for k in range(DEGREE + 1):
            m[ORDER + n, k] = _factorial_ratio(k, n)
    return m


def _snap_gram() -> np.ndarray:
    """Q_jk = ∫₀¹ (d⁴ s^j / ds⁴)(d⁴ s^k / ds⁴) ds."""
    q = np.zeros((DEGREE + 1, DEGREE + 1))
    for j in range(ORDER, DEGREE + 1):
        for k in range(ORDER, DEGREE + 1):
            q[j, k] = _factorial_ratio(j, ORDER) * _factorial_ratio(k, ORDER) / (j + k - 2 * ORDER + 1)
    return q


_M = _end_map()
_M_INV = np.linalg.inv(_M)
_Q = _snap_gram()


def _scales(t: float) -> np.ndarray:
    return np.array([t ** n for n in range(ORDER)] * 2)


def hermite7(times_s: np.ndarray, knot_derivs: np.ndarray) -> PiecewisePolynomial:
    """The piecewise polynomial (local time, s) whose segments match *knot_derivs* (shape (N + 1, 4, axes):
    p, ṗ, p̈, p⃛ at each knot) at both ends; *times_s* the N segment durations."""
    times = np.asarray(times_s, dtype=float)
    x = np.asarray(knot_derivs, dtype=float)
    coeffs = np.zeros((len(times), x.shape[2], DEGREE + 1))
    for i, t in enumerate(times):
        b = np.concatenate([x[i], x[i + 1]])  # (8, axes), t-units
        c_s = _M_INV @ (_scales(t)[:, None] * b)  # coefficients in s = u / T
        coeffs[i] = (c_s / np.array([t ** k for k in range(DEGREE + 1)])[:, None]).T
    return PiecewisePolynomial(np.concatenate([[0.0], np.cumsum(times)]), coeffs)


def snap_hessian(times_s: np.ndarray) -> np.ndarray:
    """H (4(N + 1) square) with J = xᵀ H x per axis, x the knot derivatives (knot-major: p, ṗ, p̈, p⃛)."""
    n = len(times_s)
    h = np.zeros((ORDER * (n + 1), ORDER * (n + 1)))
    for i, t in enumerate(times_s):
        s = np.diag(_scales(t))
        hi = s @ _M_INV.T @ _Q @ _M_INV @ s / t ** 7
        idx = slice(ORDER * i, ORDER * (i + 2))
        h[idx, idx] += hi
    return h


def free_indices(n_segments: int) -> np.ndarray:
    """Indices (into the knot-major x) of ṗ, p̈, p⃛ at the interior knots: the optimization's unknowns."""
    return np.array([ORDER * k + d for k in range(1, n_segments) for d in range(1, ORDER)], dtype=int)


def min_snap_knots(points_enu_m: np.ndarray, times_s: np.ndarray) -> np.ndarray:
    """The optimal knot derivatives, shape (N + 1, 4, 3), through *points_enu_m* ((N + 1) × 3) in
    *times_s* (N durations, s), rest to rest (module docstring)."""
    pts = np.asarray(points_enu_m, dtype=float)
    times = np.asarray(times_s, dtype=float)
    n = len(times)
    if pts.shape != (n + 1, 3) or n < 1 or not np.all(times > 0.0):
        raise ValueError(f"min_snap: need N + 1 points (3 coordinates) and N > 0 durations, got {pts.shape}, "
                         f"{times.shape}")
    scale = float(np.mean(times))
    tn = times / scale
    h = snap_hessian(tn)
    x = np.zeros((ORDER * (n + 1), 3))
    x[0::ORDER] = pts
    free = free_indices(n)
    if len(free):
        fixed = np.setdiff1d(np.arange(ORDER * (n + 1)), free)
        x[free] = np.linalg.solve(h[np.ix_(free, free)], -h[np.ix_(free, fixed)] @ x[fixed])
    knots = x.reshape(n + 1, ORDER, 3)
    # Back from the normalized time: the n-th derivative scales by scale⁻ⁿ.
    return knots / np.array([scale ** d for d in range(ORDER)])[None, :, None]


def min_snap(points_enu_m: np.ndarray, times_s: np.ndarray) -> PiecewisePolynomial:
    """The minimum-snap rest-to-rest piecewise polynomial (module docstring)."""
    times = np.asarray(times_s, dtype=float)
    return hermite7(times, min_snap_knots(points_enu_m, times))


@dataclass(frozen=True)
class Allocation:
    path: PiecewisePolynomial
    times_s: np.ndarray
    iterations: int


#: Samples per segment in the allocation loop, and the step of the dense samples at its end, s.
_SAMPLES = 64
DENSE_DT_S = 0.002


def segment_utilization(path: PiecewisePolynomial, ratio: Callable[[np.ndarray], np.ndarray]) -> np.ndarray:
    """Per segment, the largest of *ratio* (a per-sample utilization from ``path.many``) over its samples."""
    b = path.breaks_s
    x = np.linspace(0.0, 1.0, _SAMPLES)
    taus = (b[:-1, None] + np.diff(b)[:, None] * x[None, :]).ravel()
    r = ratio(path.many(taus))
    return r.reshape(len(b) - 1, _SAMPLES).max(axis=1)


def allocate(points_enu_m: np.ndarray, initial_times_s: np.ndarray, ratio: Callable[[np.ndarray], np.ndarray],
             max_iterations: int = 30) -> Allocation:
    """Segment times for :func:`min_snap` through *points_enu_m* (module docstring). *ratio* maps samples
    (``PiecewisePolynomial.many``: shape (4, 3, n)) to the utilization per sample: max of speed / limit and
    √(acceleration / limit) over what is limited; at most 1 is within the limits.

    Each candidate shrinks the segments that use less of the limits than the busiest one (T_i ρ_i^β) and is
    then scaled uniformly to touch the limits; it is kept only if the total time dropped (so the search
    never diverges: a min-snap segment given much more time than its neighbours bulges and speeds up, so a
    segment's utilization is not monotone in its own time), else β is halved."""
    points = np.asarray(points_enu_m, dtype=float)

    def normalized(times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        rho = segment_utilization(min_snap(points, times), ratio)
        k = float(np.max(rho))
        return times * k, rho / k  # uniform scaling by k divides every ρ by k exactly

    times, rho = normalized(np.array(initial_times_s, dtype=float))
    beta = 0.5
    it = 0
    for it in range(1, max_iterations + 1):  # noqa: B007 - the count is reported
        if float(np.min(rho)) >= 0.97 or beta < 0.03:
            break
        cand, rho_c = normalized(times * np.maximum(rho, 0.2) ** beta)
        if float(np.sum(cand)) < float(np.sum(times)) * (1.0 - 1e-4):
            times, rho = cand, rho_c
        else:
            beta *= 0.5
    # The loop samples coarsely: touch the limits on dense samples too (at most CHECK_DT_S apart, as the
    # trajectory's own check), with a hair of margin.
    path = min_snap(points, times)
    dense = np.linspace(0.0, path.duration_s, min(max(int(path.duration_s / DENSE_DT_S), 1), 500_000) + 1)
    times = times * float(np.max(ratio(path.many(np.union1d(dense, path.breaks_s))))) * (1.0 + 1e-4)
    return Allocation(min_snap(points, times), times, it)
