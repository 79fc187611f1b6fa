"""Daemon configuration: ``config/daemon/defaults.yaml`` + controller presets + ``--config`` + ``--set``."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from offboard.conf import CONFIG_DIR, ConfigError, Layers, bounds, build, read_yaml
from offboard.control.config import ControllerConfig
from offboard.controller_files import controller_layers
from offboard.mavlink.signing import SigningConfig
from offboard.trajectory.limits import MotionLimits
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
class ReferenceStreamConfig:
    """``offboard run --reference URL`` (offboard/daemon/reference_stream.py)."""

    #: No target accepted for this long (vehicle time): the stream is held at its last received position.
    timeout_s: float = field(default=0.5, metadata=bounds(gt=0))
    #: Between targets the reference moves on with their velocity and acceleration for at most this long.
    extrapolate_s: float = field(default=0.1, metadata=bounds(ge=0))

    def __post_init__(self) -> None:
        if self.extrapolate_s > self.timeout_s:
            raise ValueError("reference_stream: extrapolate_s must not exceed timeout_s")


@dataclass(frozen=True)
class PositionTargetConfig:
    """The autopilot's own position control (``controller.variant: autopilot``): its SET_POSITION_TARGET_LOCAL_NED
    stream (offboard/daemon/position_target.py)."""

    #: Targets sent per second of vehicle time (at most one per loop tick; PX4 needs > 2 Hz to keep OFFBOARD).
    rate_hz: float = field(default=50.0, metadata=bounds(gt=2, le=1000))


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
    #: ArduPilot: send the thrust times cos tilt, because ArduCopter's GUIDED multiplies a thrust setpoint by
    #: 1/cos tilt (ATC_ANGLE_BOOST, on by default): the vehicle then delivers the thrust the law asked for.
    #: Off where a configuration does not name it (recordings of before replay as they flew).
    ardupilot_angle_boost: bool = False
    #: What trajectories may ask for (speeds, accelerations, yaw rate: docs/trajectories.md); None only in a
    #: recording from before the block (its missions had no trajectory to plan).
    limits: MotionLimits | None = None
    #: A live reference stream's timing (``offboard run --reference``).
    reference_stream: ReferenceStreamConfig = field(default_factory=ReferenceStreamConfig)
    #: ArduPilot, from the ground: the law starts once the motors can fly (offboard/daemon/spool.py), not at
    #: the arm — ArduCopter keeps them idle for its arming delay and MOT_SPOOL_TIME. Off where a configuration
    #: does not name it (recordings of before replay as they flew).
    takeoff_waits_for_motors: bool = False
    #: ArduCopter's ARMING_DELAY_SEC (ArduCopter/config.h: a build constant, not a parameter), s.
    ardupilot_arming_delay_s: float = field(default=2.0, metadata=bounds(ge=0))
    #: MOT_SPOOL_TIME when the parameter cannot be read (ArduCopter's default), s.
    ardupilot_spool_time_s: float = field(default=0.5, metadata=bounds(ge=0))
    #: Thrust streamed while the motors spool, as a fraction of m g: positive (ArduCopter spools up only for
    #: a positive thrust), below 1 (the vehicle must not leave the ground before the law flies it).
    takeoff_spool_thrust_of_weight: float = field(default=0.2, metadata=bounds(gt=0, lt=1))
    #: The autopilot's own position control's stream (``controller.variant: autopilot``).
    position_target: PositionTargetConfig = field(default_factory=PositionTargetConfig)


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
