"""A circle (or helix) flown rest to rest: the arc length follows an S-curve (:mod:`offboard.trajectory.profile`).

ENU, about the centre c at radius r, from the start angle φ₀ (from east, counter-clockwise), with the arc
length s(τ) of the S-curve and σ = +1 counter-clockwise / −1 clockwise seen from above:

    φ = φ₀ + σ s / r,   p = (c_x + r cos φ, c_y + r sin φ, c_z + κ s),   κ = climb rate / cruise speed

so the climb ramps with the horizontal speed (a helix of constant pitch). By the chain rule with
φ̇ = σ ṡ / r, φ̈ = σ s̈ / r, φ⃛ = σ s⃛ / r:

    ẋ = −r sin φ φ̇,   ẍ = −r (cos φ φ̇² + sin φ φ̈),   x⃛ = r (sin φ φ̇³ − 3 cos φ φ̇ φ̈ − sin φ φ⃛)
    ẏ =  r cos φ φ̇,   ÿ =  r (cos φ φ̈ − sin φ φ̇²),   y⃛ = r (cos φ φ⃛ − 3 sin φ φ̇ φ̈ − cos φ φ̇³)

The horizontal acceleration is √(s̈² + (ṡ²/r)²): the centripetal v²/r at cruise, the tangential s̈ of
the spin-up and spin-down on top of the centripetal part of that moment's speed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from offboard.trajectory.poly import Derivs
from offboard.trajectory.profile import SCurve

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class CirclePath:
    center_enu_m: Vec3
    radius_m: float
    start_angle_rad: float
    #: +1 counter-clockwise, −1 clockwise, seen from above.
    sense: int
    climb_per_m: float
    arc: SCurve

    @property
    def duration_s(self) -> float:
        return self.arc.duration_s

    def at(self, tau_s: float) -> Derivs:
        return self._derivs(*self.arc.at(tau_s), math.cos, math.sin)  # type: ignore[return-value]

    def many(self, tau_s: np.ndarray) -> np.ndarray:
        """Shape (4, 3, n): p, ṗ, p̈, p⃛ at each time."""
        s, sd, sdd, sddd = self.arc.many(tau_s)
        return np.array(self._derivs(s, sd, sdd, sddd, np.cos, np.sin))

    def _derivs(self, s: Any, sd: Any, sdd: Any, sddd: Any, cos: Any, sin: Any) -> Any:
        """The module docstring's formulas, on floats (math) or arrays (numpy) alike."""
        r, k = self.radius_m, self.sense / self.radius_m
        phi = self.start_angle_rad + k * s
        w, wd, wdd = k * sd, k * sdd, k * sddd
        c, si = cos(phi), sin(phi)
        cx, cy, cz = self.center_enu_m
        kz = self.climb_per_m
        return ((cx + r * c, cy + r * si, cz + kz * s),
                (-r * si * w, r * c * w, kz * sd),
                (-r * (c * w * w + si * wd), r * (c * wd - si * w * w), kz * sdd),
                (r * (si * w ** 3 - 3.0 * c * w * wd - si * wdd), r * (c * wdd - 3.0 * si * w * wd - c * w ** 3),
                 kz * sddd))


class TangentYaw:
    """The heading of the circle's tangent in the direction flown: ψ = φ + σ π/2, ψ̇ = σ ṡ / r, ψ̈ = σ s̈ / r.
    Where the vehicle moves it is the heading of its velocity; at rest (the spin-up's start, the spin-down's
    end) it is still defined, so the heading needs no blending on a circle."""

    __slots__ = ("circle",)

    def __init__(self, circle: CirclePath) -> None:
        self.circle = circle

    def at(self, tau_s: float, v: tuple[float, ...], a: tuple[float, ...],
           j: tuple[float, ...]) -> tuple[float, float, float]:
        c = self.circle
        s, sd, sdd, _ = c.arc.at(tau_s)
        k = c.sense / c.radius_m
        return c.start_angle_rad + c.sense * math.pi / 2 + k * s, k * sd, k * sdd

    def many(self, tau_s: np.ndarray, d: np.ndarray) -> np.ndarray:
        c = self.circle
        sv = c.arc.many(tau_s)
        k = c.sense / c.radius_m
        return np.array([c.start_angle_rad + c.sense * math.pi / 2 + k * sv[0], k * sv[1], k * sv[2]])
