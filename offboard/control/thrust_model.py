"""Collective thrust in newtons ↔ normalized thrust 0..1 (what SET_ATTITUDE_TARGET carries).

``hover``: n = hover_throttle · T / (m g) — PX4's own normalization (PositionControl.cpp), exact at
hover, linear elsewhere. ``max``: n = T / T_max. Either way the z-channel observer absorbs the
map's error as a disturbance (ndo-sbc.md §7).
"""

from __future__ import annotations

from dataclasses import dataclass

from offboard.vehicle import VehicleParams


@dataclass(frozen=True, slots=True)
class ThrustModel:
    newtons_per_unit: float  #: thrust (N) at normalized thrust 1

    @classmethod
    def from_vehicle(cls, kind: str, vehicle: VehicleParams) -> ThrustModel:
        if kind == "hover":
            return cls(vehicle.weight_n / vehicle.hover_throttle)
        if kind == "max":
            return cls(vehicle.max_thrust_n)
        raise ValueError(f"unknown thrust model {kind!r}")

    def normalize(self, thrust_n: float) -> float:
        n = thrust_n / self.newtons_per_unit
        return 0.0 if n < 0.0 else (1.0 if n > 1.0 else n)

    def newtons(self, thrust_norm: float) -> float:
        return thrust_norm * self.newtons_per_unit
