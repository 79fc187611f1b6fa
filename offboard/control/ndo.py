"""Nonlinear disturbance observer of paper eqs. 5-9, one per channel, in discrete time.

Channel model (paper eq. 4): ẋ_vel = f(x) + g(x) U + d. The paper's observer with p(x) = a·x_vel,

    z = d̂ − a x_vel,    ż = −a z − a (a x_vel + g U + f),

gives d̃̇ = −a d̃ for constant d. Discretized by zero-order hold over a step of length Δt (f + g U
held, velocity measured at both ends), with E = e^{−a Δt}:

    d̂_{k+1} = E d̂_k + (1 − E) [ (v_{k+1} − v_k)/Δt − (f_k + g_k U_k) ]

which is the paper's z-form with p(x) = a_d x_vel, a_d = (1 − E)/Δt → a as Δt → 0. It makes the
error obey d̃_{k+1} = E d̃_k *exactly* for a constant d on a double integrator, at any step length,
and needs no differentiated velocity beyond the step difference the z-form also implies.
U_k must be the input that actually acted over the step (ndo-sbc.md §6.6), which is why
:meth:`update` takes the applied ``f + g U`` of the previous step rather than the commanded one.
"""

from __future__ import annotations

import math


class DisturbanceObserver:
    """One channel's observer. ``d_hat`` is the current estimate (channel acceleration units)."""

    __slots__ = ("_v_prev", "_w_prev", "a", "d_hat")

    def __init__(self, a: float, d_hat: float = 0.0) -> None:
        if not a > 0.0:
            raise ValueError(f"observer gain a must be > 0, got {a}")
        self.a = a
        self.d_hat = d_hat
        self._v_prev: float | None = None
        self._w_prev = 0.0

    def reset(self, d_hat: float = 0.0) -> None:
        self.d_hat = d_hat
        self._v_prev = None
        self._w_prev = 0.0

    @property
    def z(self) -> float:
        """The paper's internal state z = d̂ − a x_vel (for logging)."""
        return self.d_hat - self.a * (self._v_prev or 0.0)

    def update(self, v: float, dt_s: float, w: float | None = None) -> float:
        """Take the velocity measured now, *dt_s* after the previous call; return the new d̂.

        *w* is f + g U averaged over that step if the caller knows it better than the last
        :meth:`applied` value (inputs re-timed to a delayed measurement, see :class:`InputHistory`).
        """
        if self._v_prev is not None and dt_s > 0.0:
            decay = math.exp(-self.a * dt_s)
            measured = (v - self._v_prev) / dt_s - (self._w_prev if w is None else w)
            self.d_hat = decay * self.d_hat + (1.0 - decay) * measured
        self._v_prev = v
        return self.d_hat

    def applied(self, f_plus_g_u: float) -> None:
        """Record f(x) + g(x)·U of the input that acts from now until the next :meth:`update`."""
        self._w_prev = f_plus_g_u


class InputHistory:
    """Applied inputs f + g U of several channels with the time each took effect (piecewise constant).

    When the state arrives late (telemetry latency τ), the velocity change between two state times
    t0 < t1 was caused by the inputs in force over [t0, t1), not by the newest one: :meth:`mean`
    gives their time-weighted average, which keeps the observer exact for a delayed measurement.
    """

    __slots__ = ("_items",)

    def __init__(self) -> None:
        self._items: list[tuple[float, tuple[float, ...]]] = []

    def clear(self) -> None:
        self._items.clear()

    def add(self, t_s: float, w: tuple[float, ...]) -> None:
        self._items.append((t_s, w))

    def mean(self, t0: float, t1: float) -> tuple[float, ...] | None:
        """Average input over [t0, t1) (None if nothing was applied before t1); drops what is older."""
        items = self._items
        if not items:
            return None
        # The input in force at t0 is the last one applied at or before it.
        k = 0
        while k + 1 < len(items) and items[k + 1][0] <= t0 + 1e-9:
            k += 1
        del items[:k]
        if len(items) == 1 or items[1][0] >= t1 - 1e-9:
            return items[0][1]  # one input over the whole step: exactly it
        total = [0.0] * len(items[0][1])
        span = t1 - t0
        for j, (t_a, w) in enumerate(items):
            start = max(t_a, t0)
            end = items[j + 1][0] if j + 1 < len(items) else t1
            end = min(end, t1)
            if end <= start:
                continue
            for i, x in enumerate(w):
                total[i] += x * (end - start)
        return tuple(x / span for x in total)
