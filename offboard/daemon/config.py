"""Daemon configuration: ``config/daemon/defaults.yaml`` + controller presets + ``--config`` + ``--set``."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from offboard.conf import CONFIG_DIR, ConfigError, Layers, bounds, build, read_yaml
from offboard.control.config import ControllerConfig
from offboard.mavlink.signing import SigningConfig
from offboard.scenario import controller_layers
from offboard.vehicle import vehicle_file

Vec3 = tuple[float, float, float]
DAEMON_DEFAULTS = CONFIG_DIR / "daemon" / "defaults.yaml"
TUNING_DIR = CONFIG_DIR / "controllers" / "tuning"


@dataclass(frozen=True)
class Geofence:
    min_enu_m: Vec3
    max_enu_m: Vec3

    def __post_init__(self) -> None:
        if any(lo >= hi for lo, hi in zip(self.min_enu_m, self.max_enu_m)):
            raise ValueError("geofence: every min_enu_m must be below max_enu_m")

    def contains(self, p: Vec3) -> bool:
        return all(lo <= x <= hi for lo, x, hi in zip(self.min_enu_m, p, self.max_enu_m))


@dataclass(frozen=True)
class DaemonConfig:
    rate_hz: float = field(metadata=bounds(gt=0, le=1000))
    telemetry_rate_hz: float | None = field(metadata=bounds(gt=0, le=1000))
    autopilot: Literal["auto", "px4", "ardupilot"]
    sysid: int | None = field(metadata=bounds(ge=1, le=255))
    connect_timeout_s: float = field(metadata=bounds(gt=0))
    estimate_timeout_s: float = field(metadata=bounds(gt=0))
    stale_after_s: float = field(metadata=bounds(gt=0))
    heartbeat_lost_s: float = field(metadata=bounds(gt=0))
    stream_preroll_s: float = field(metadata=bounds(ge=0))
    arm_timeout_s: float = field(metadata=bounds(gt=0))
    handover: Literal["hold", "land"]
    mode_confirm_timeout_s: float = field(metadata=bounds(gt=0))
    landing_timeout_s: float = field(metadata=bounds(gt=0))
    lockstep_wait_wall_s: float = field(metadata=bounds(gt=0))
    takeoff_altitude_m: float = field(metadata=bounds(gt=0))
    takeoff_timeout_s: float = field(metadata=bounds(gt=0))
    predict_latency: bool
    #: Wall clock only: move the loop's ticks to just after the telemetry (offboard/daemon/phase_lock.py).
    phase_lock: bool
    geofence: Geofence
    signing: SigningConfig
    # Keys added after recordings were made carry their default here too, so those still load (replay).
    #: Drop datagrams from another UDP address than the vehicle's (counted); false for links that move.
    pin_vehicle_address: bool = True
    #: Wall clock: step the law as soon as a complete new sample arrived (the timer is the watchdog).
    step_on_telemetry: bool = True


@dataclass(frozen=True)
class DaemonSettings:
    vehicle: str
    daemon: DaemonConfig
    controller: ControllerConfig
    #: A tuning profile layered over the defaults (``config/controllers/tuning/NAME.yaml`` or a file);
    #: None: the defaults, which are tuned for real autopilots (see :func:`tuning_file`).
    tuning: str | None = None


def tuning_file(name: str) -> Path:
    """``config/controllers/tuning/NAME.yaml``, or *name* itself when it is a path to a file."""
    p = Path(name)
    if p.suffix in (".yaml", ".yml") or p.parent != Path("."):
        return p
    return TUNING_DIR / f"{name}.yaml"


def tuning_profile_file(tuning: Any, source: str) -> Path:
    """The file of tuning profile *tuning* (named in *source*); ConfigError when there is none."""
    if not isinstance(tuning, str):
        raise ConfigError(f"{source}: tuning: expected a tuning profile name or file, got {tuning!r}")
    tfile = tuning_file(tuning)
    if not tfile.is_file():
        known = sorted(p.stem for p in TUNING_DIR.glob("*.yaml"))
        raise ConfigError(f"{source}: tuning: no tuning profile {tuning!r} ({tfile}); known: {known}")
    return tfile


def load_daemon_settings(config: str | Path | None = None, sets: list[str] | tuple[str, ...] = (),
                         overrides: Sequence[tuple[Mapping[str, Any], str]] = ()) -> DaemonSettings:
    """Defaults, then *config* (a file), then *overrides* ((mapping, source) pairs), then *sets*."""
    own = read_yaml(config) if config is not None else {}
    raw = Layers().add_file(DAEMON_DEFAULTS).add(own, str(config))
    for mapping, source in overrides:
        raw.add(mapping, source)
    raw.add_sets(sets)
    variant = raw.get("controller.variant", "robust")
    vehicle = raw.get("vehicle")
    if not isinstance(vehicle, str):
        raise ConfigError(f"{raw.source_of('vehicle')}: vehicle: expected a vehicle name or file")
    tuning = raw.get("tuning")
    layers = Layers()
    controller_layers(layers, variant)
    vfile = vehicle_file(vehicle)
    layers.add(read_yaml(vfile), str(vfile), ("controller", "model"))
    layers.add_file(DAEMON_DEFAULTS)
    if tuning is not None:
        layers.add_file(tuning_profile_file(tuning, raw.source_of("tuning")))
    if config is not None:
        layers.add(own, str(config))
    for mapping, source in overrides:
        layers.add(mapping, source)
    layers.add_sets(sets)
    return build(DaemonSettings, layers.data, layers)
