"""Collective thrust in newtons ↔ normalized thrust 0..1 (what SET_ATTITUDE_TARGET carries).

* ``hover``: n = hover_throttle · T / (m g) — PX4's own normalization (PositionControl.cpp), exact
  at hover, linear elsewhere.
* ``max``: n = T / T_max.
* ``curve``: T / T_max = f n² + (1 − f) n, PX4's THR_MDL_FAC thrust curve, with f chosen so that
  the vehicle's hover throttle h gives m g:  f = (m g / T_max − h) / (h² − h). Use it when the
  autopilot passes normalized thrust straight to the motors (the mock; PX4 with THR_MDL_FAC = 0 on
  rotors whose thrust goes as ω²); keep ``hover`` where the autopilot linearizes thrust itself.

Whatever the map's error, the z-channel observer absorbs it as a disturbance (ndo-sbc.md §7); a
map closer to the truth keeps the z loop's gain at its design value.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from offboard.vehicle import VehicleParams


@dataclass(frozen=True, slots=True)
class ThrustModel:
    newtons_per_unit: float  #: thrust (N) at normalized thrust 1
    curve_factor: float = 0.0  #: f of the ``curve`` map; 0 is linear

    @classmethod
    def from_vehicle(cls, kind: str, vehicle: VehicleParams) -> ThrustModel:
        if kind == "hover":
            return cls(vehicle.weight_n / vehicle.hover_throttle)
        if kind == "max":
            return cls(vehicle.max_thrust_n)
        if kind == "curve":
            h = vehicle.hover_throttle
            f = (vehicle.weight_n / vehicle.max_thrust_n - h) / (h * h - h)
            if not 0.0 <= f <= 1.0:
                raise ValueError(f"thrust_model curve: hover_throttle {h} and max_thrust_n {vehicle.max_thrust_n} N "
                                 f"give a thrust-curve factor {f:.3f} outside [0, 1]")
            return cls(vehicle.max_thrust_n, f)
        raise ValueError(f"unknown thrust model {kind!r}")

    def normalize(self, thrust_n: float) -> float:
        x = thrust_n / self.newtons_per_unit
        x = 0.0 if x < 0.0 else (1.0 if x > 1.0 else x)
        f = self.curve_factor
        if f == 0.0:
            return x
        b = 1.0 - f
        n = (-b + math.sqrt(b * b + 4.0 * f * x)) / (2.0 * f)
        return 1.0 if n > 1.0 else n  # x = 1 can round to 1 + 1 ulp (the daemon refuses thrust > 1)

    def newtons(self, thrust_norm: float) -> float:
        f = self.curve_factor
        return self.newtons_per_unit * (f * thrust_norm * thrust_norm + (1.0 - f) * thrust_norm)
