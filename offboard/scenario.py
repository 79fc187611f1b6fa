"""Simulation scenarios (``config/scenarios/*.yaml``) and the layered controller configuration.

A scenario names a vehicle file; its values fill both ``plant`` (what is simulated) and
``controller.model`` (what the law believes), and the scenario's own ``plant:`` / ``controller.model:``
keys override either side, so model mismatch is one ``--set plant.mass_kg=2.5`` away.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from offboard.conf import CONFIG_DIR, ConfigError, Layers, bounds, build, read_yaml
from offboard.control.config import ControllerConfig
from offboard.controller_files import LAW_VARIANTS, controller_layers
from offboard.vehicle import VehicleParams, vehicle_file
from sitl_mock.disturbances import DisturbanceSpec

Vec3 = tuple[float, float, float]
DEFAULT_SCENARIO = CONFIG_DIR / "scenarios" / "paper.yaml"


@dataclass(frozen=True)
class SimSettings:
    duration_s: float = field(metadata=bounds(gt=0))
    #: RK4 step of the plant, s.
    plant_dt_s: float = field(metadata=bounds(gt=0, le=0.1))
    #: Controller period, s; a whole multiple of plant_dt_s.
    control_dt_s: float = field(metadata=bounds(gt=0, le=1.0))

    def __post_init__(self) -> None:
        ratio = self.control_dt_s / self.plant_dt_s
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ValueError(f"control_dt_s ({self.control_dt_s}) must be a whole multiple of plant_dt_s "
                             f"({self.plant_dt_s})")


@dataclass(frozen=True)
class InitialState:
    """Initial state in the paper's frame (ENU, ZYX Euler)."""

    position_m: Vec3
    velocity_m_s: Vec3
    euler_rad: Vec3
    euler_rate_rad_s: Vec3


@dataclass(frozen=True)
class Target:
    """Hover target (ENU) and yaw, held from t = 0 (paper Section 4)."""

    position_m: Vec3
    yaw_rad: float


@dataclass(frozen=True)
class Scenario:
    name: str
    description: str
    vehicle: str
    sim: SimSettings
    initial: InitialState
    target: Target
    disturbance: list[DisturbanceSpec]
    plant: VehicleParams
    controller: ControllerConfig


def load_scenario(path: str | Path | None = None, sets: list[str] | tuple[str, ...] = ()) -> Scenario:
    """Load a scenario file (default: the paper's) with ``--set`` overrides, strictly."""
    path = Path(path) if path is not None else DEFAULT_SCENARIO
    own = read_yaml(path)
    raw = Layers().add(own, str(path)).add_sets(sets)
    vehicle = raw.get("vehicle")
    if not isinstance(vehicle, str):
        raise ConfigError(f"{raw.source_of('vehicle')}: vehicle: expected a vehicle name or file, got {vehicle!r}")
    variant = raw.get("controller.variant", "robust")
    layers = Layers()
    controller_layers(layers, variant, variants=LAW_VARIANTS)  # the paper's plant has no autopilot
    vfile = vehicle_file(vehicle)
    vdata = read_yaml(vfile)
    layers.add(vdata, str(vfile), ("plant",))
    layers.add(vdata, str(vfile), ("controller", "model"))
    layers.add(own, str(path)).add_sets(sets)
    return build(Scenario, layers.data, layers)
