"""Typed configuration of the MAVLink mock vehicle (:class:`MockConfig`), loaded strictly from YAML.

Every value lives in ``config/mock/*.yaml``, none in code. Resolution order (later wins, key by key):

1. the vehicle file under ``plant`` (what is simulated);
2. ``config/mock/defaults.yaml``;
3. ``config/mock/<personality>.yaml`` (``px4.yaml`` or ``ardupilot.yaml``);
3b. ``config/mock/tunes/<personality>-<vehicle>.yaml`` when it exists: the autopilot's tune of that
   airframe (parameters a user of that autopilot sets per frame, as AUTOTUNE does), e.g. ArduCopter's
   rate-target acceleration limits for the paper's quadrotor;
4. a mock scenario file (``--scenario``), then ``--set KEY=VALUE`` overrides, then the CLI's own
   flags (``--udp-listen`` …).

Errors name the dotted key and the file it came from (:mod:`offboard.conf`). Parameter values
(``px4.params``, ``ardupilot.params``) are typed per parameter, so a typo in a parameter name is an
error, not a silently unused value.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from offboard.conf import CONFIG_DIR, ConfigError, Layers, bounds, build, read_yaml
from offboard.mavlink.signing import SigningConfig
from offboard.vehicle import VehicleParams, vehicle_file
from sitl_mock.disturbances import DisturbanceSpec
from sitl_mock.estimator import EstimatorConfig
from sitl_mock.position_control import PositionControlConfig

Vec3 = tuple[float, float, float]
Personality = Literal["px4", "ardupilot"]
PERSONALITIES: tuple[str, ...] = ("px4", "ardupilot")
MOCK_CONFIG_DIR = CONFIG_DIR / "mock"


@dataclass(frozen=True, slots=True)
class TimeConfig:
    """How simulated time relates to wall time (see :mod:`sitl_mock.vehicle` for the lockstep protocol)."""

    #: Honour lockstep grants (SYSTEM_TIME from a peer). False: SYSTEM_TIME from peers is ignored.
    lockstep: bool
    #: Free-running speed, simulated seconds per wall second (a huge value = as fast as possible).
    speedup: float = field(metadata=bounds(gt=0))
    #: Lockstep disengages when no grant arrived for this long (wall clock), s.
    lockstep_timeout_wall_s: float = field(metadata=bounds(gt=0))
    #: With lockstep, stay at t = 0 until the first grant instead of free-running (deterministic start).
    hold_until_first_grant: bool
    #: time_unix_usec = epoch + simulated time, so every run reports the same wall-clock dates, µs.
    epoch_unix_us: int = field(metadata=bounds(ge=0))
    #: Physics steps between two yields to the event loop (sockets are served in between).
    max_batch_steps: int = field(metadata=bounds(ge=1))


@dataclass(frozen=True, slots=True)
class LinkConfig:
    """MAVLink endpoints as ``HOST:PORT`` (null: not opened) and the vehicle's ids."""

    #: UDP port the vehicle listens on; it replies to every sender (PX4 SITL: 127.0.0.1:14580).
    udp_listen: str | None
    #: Fixed UDP destination, sent to whether or not it spoke first (PX4 SITL: 127.0.0.1:14540).
    udp_send: str | None
    #: TCP server (ArduPilot SITL SERIAL0: 127.0.0.1:5760).
    tcp: str | None
    system_id: int = field(metadata=bounds(ge=1, le=255))
    component_id: int = field(metadata=bounds(ge=1, le=255))
    #: Pack the frames produced in one batch of physics steps into as few UDP datagrams of at most
    #: 1200 bytes as fit (PX4 also packs its UDP output); false: one datagram per frame.
    coalesce_frames: bool
    #: An in-process link (``mem:NAME``, :mod:`offboard.mavlink.memory`): a controller in the same
    #: process opens ``mem:NAME`` too (``offboard demo``, HIL runs, campaigns). Null: none.
    memory: str | None = None

    def __post_init__(self) -> None:
        if self.udp_listen is None and self.tcp is None and self.memory is None:
            raise ValueError("at least one of udp_listen, tcp and memory must be set")
        if self.udp_send is not None and self.udp_listen is None:
            raise ValueError("udp_send needs udp_listen (the socket it sends from)")
        for name in ("udp_listen", "udp_send", "tcp"):
            value = getattr(self, name)
            if value is not None:
                split_host_port(value, name)


def split_host_port(text: str, what: str = "address") -> tuple[str, int]:
    """``HOST:PORT`` → (host, port); ValueError naming *what* otherwise."""
    host, sep, port = text.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ValueError(f"{what}: expected HOST:PORT with PORT in 1..65535, got {text!r}")
    return host.strip("[]"), int(port)


@dataclass(frozen=True, slots=True)
class DirectionFaults:
    """Faults injected on one direction of every link (inbound = to the vehicle)."""

    loss_pct: float = field(metadata=bounds(ge=0, le=100))
    #: Added delay on the simulated clock, ms (so lockstep runs stay deterministic).
    latency_ms: float = field(metadata=bounds(ge=0))
    #: Uniform ± jitter added to the latency, ms (the delay never goes below 0).
    jitter_ms: float = field(metadata=bounds(ge=0))
    duplicate_pct: float = field(metadata=bounds(ge=0, le=100))
    #: Chance that a packet is held back and delivered after the next one.
    reorder_pct: float = field(metadata=bounds(ge=0, le=100))
    #: Chance that one random bit of a packet is flipped (the receiver sees a bad CRC).
    corrupt_pct: float = field(metadata=bounds(ge=0, le=100))
    #: Simulated-time windows [start, end) in which nothing passes, s.
    blackout_s: list[tuple[float, float]] = field(default_factory=list)
    #: Late duplicates: this many times per simulated second, a packet sent ``late_duplicate_age_s``
    #: ago (the ages in turn) is sent again — within ``late_duplicate_windows_s`` [start, end) if any.
    late_duplicate_hz: float = field(default=0.0, metadata=bounds(ge=0, le=1000))
    late_duplicate_age_s: list[float] = field(default_factory=list)
    late_duplicate_windows_s: list[tuple[float, float]] = field(default_factory=list)

    def __post_init__(self) -> None:
        for name in ("blackout_s", "late_duplicate_windows_s"):
            for start, end in getattr(self, name):
                if not 0 <= start < end:
                    raise ValueError(f"{name} window [{start}, {end}) must have 0 <= start < end")
        if any(not 0 < a <= 60 for a in self.late_duplicate_age_s):
            raise ValueError("late_duplicate_age_s: every age must be in (0, 60] s")
        if self.late_duplicate_hz and not self.late_duplicate_age_s:
            raise ValueError("late_duplicate_hz needs late_duplicate_age_s (how late the copies are)")

    @property
    def active(self) -> bool:
        return bool(self.loss_pct or self.latency_ms or self.jitter_ms or self.duplicate_pct
                    or self.reorder_pct or self.corrupt_pct or self.blackout_s or self.late_duplicate_hz)


@dataclass(frozen=True, slots=True)
class FaultsConfig:
    #: Seed of the fault RNGs (each link and direction draws from its own generator).
    seed: int
    inbound: DirectionFaults
    outbound: DirectionFaults


@dataclass(frozen=True, slots=True)
class HomeConfig:
    """Home = the EKF origin = where the vehicle boots (GLOBAL_POSITION_INT, HOME_POSITION)."""

    lat_deg: float = field(metadata=bounds(ge=-90, le=90))
    lon_deg: float = field(metadata=bounds(ge=-180, le=180))
    alt_amsl_m: float


@dataclass(frozen=True, slots=True)
class InitialConfig:
    #: Boot position relative to home, NED m (z = 0: on the ground; z < 0 starts hovering there).
    position_ned_m: Vec3
    #: Boot heading, deg from north, clockwise.
    yaw_deg: float


@dataclass(frozen=True, slots=True)
class BatteryConfig:
    """A battery that never drains (BATTERY_STATUS / SYS_STATUS only report it)."""

    cells: int = field(metadata=bounds(ge=1, le=10))
    cell_voltage_v: float = field(metadata=bounds(gt=0))
    current_a: float = field(metadata=bounds(ge=0))
    remaining_pct: int = field(metadata=bounds(ge=0, le=100))


@dataclass(frozen=True, slots=True)
class StreamRates:
    """Default rate of every telemetry stream, Hz (0: off until requested; null: the personality
    does not know the message, so SET_MESSAGE_INTERVAL / REQUEST_MESSAGE for it fail)."""

    HEARTBEAT: float | None = field(metadata=bounds(ge=0))
    SYS_STATUS: float | None = field(metadata=bounds(ge=0))
    EXTENDED_SYS_STATE: float | None = field(metadata=bounds(ge=0))
    ATTITUDE: float | None = field(metadata=bounds(ge=0))
    ATTITUDE_QUATERNION: float | None = field(metadata=bounds(ge=0))
    LOCAL_POSITION_NED: float | None = field(metadata=bounds(ge=0))
    ODOMETRY: float | None = field(metadata=bounds(ge=0))
    HIGHRES_IMU: float | None = field(metadata=bounds(ge=0))
    GLOBAL_POSITION_INT: float | None = field(metadata=bounds(ge=0))
    BATTERY_STATUS: float | None = field(metadata=bounds(ge=0))
    TIMESYNC: float | None = field(metadata=bounds(ge=0))
    SYSTEM_TIME: float | None = field(metadata=bounds(ge=0))
    HOME_POSITION: float | None = field(metadata=bounds(ge=0))
    ATTITUDE_TARGET: float | None = field(metadata=bounds(ge=0))
    POSITION_TARGET_LOCAL_NED: float | None = field(metadata=bounds(ge=0))
    #: MAVLink common messages outside pymavlink's ardupilotmega dialect (:mod:`sitl_mock.extra_messages`).
    LINK_NODE_STATUS: float | None = field(default=None, metadata=bounds(ge=0))
    TIME_ESTIMATE_TO_TARGET: float | None = field(default=None, metadata=bounds(ge=0))
    CURRENT_EVENT_SEQUENCE: float | None = field(default=None, metadata=bounds(ge=0))
    CURRENT_MODE: float | None = field(default=None, metadata=bounds(ge=0))

    def items(self) -> list[tuple[str, float | None]]:
        return [(name, getattr(self, name)) for name in self.__slots__]  # type: ignore[attr-defined]


@dataclass(frozen=True, slots=True)
class Px4Params:
    """The PX4 parameters the mock honours, with PX4's names, units and types (int32 / float)."""

    COM_OF_LOSS_T: float = field(metadata=bounds(ge=0))  #: s, offboard setpoint timeout
    COM_OBL_RC_ACT: int = field(metadata=bounds(ge=0, le=7))  #: offboard-loss action
    MPC_THR_HOVER: float = field(metadata=bounds(gt=0, lt=1))  #: hover thrust of the internal controller
    COM_DISARM_PRFLT: float  #: s, auto-disarm when not taking off after arming (≤ 0: off)
    COM_DISARM_LAND: float  #: s, auto-disarm after landing (≤ 0: off)
    MPC_LAND_SPEED: float = field(metadata=bounds(gt=0))  #: m/s, AUTO.LAND descent
    MPC_TKO_SPEED: float = field(metadata=bounds(gt=0))  #: m/s, AUTO.TAKEOFF climb
    MIS_TAKEOFF_ALT: float = field(metadata=bounds(gt=0))  #: m above home, default takeoff altitude
    RTL_RETURN_ALT: float = field(metadata=bounds(ge=0))  #: m above home, AUTO.RTL return altitude
    # The RTL time estimate (TIME_ESTIMATE_TO_TARGET.safe_return, navigator's RtlTimeEstimator):
    RTL_MIN_DIST: float = field(metadata=bounds(ge=0))  #: m, closer than this RTL does not climb first
    RTL_TIME_FACTOR: float = field(metadata=bounds(gt=0))  #: safety factor on the estimate
    RTL_TIME_MARGIN: int = field(metadata=bounds(ge=0))  #: s, added to the estimate
    MPC_XY_CRUISE: float = field(metadata=bounds(gt=0))  #: m/s, horizontal speed in auto modes
    MPC_Z_V_AUTO_UP: float = field(metadata=bounds(gt=0))  #: m/s, auto climb speed
    MPC_Z_V_AUTO_DN: float = field(metadata=bounds(gt=0))  #: m/s, auto descent speed


@dataclass(frozen=True, slots=True)
class Px4SihConfig:
    """PX4 SIH's simulation parameters the mock knows (:mod:`sitl_mock.sim_params`): SIH_MASS, SIH_T_MAX and
    SIH_KDV always (their values at boot are the flown airframe's); SIH_WIND_N / SIH_WIND_E only with
    ``wind_params`` (PX4 since PR 26467, February 2026; the recorded real SITL is older)."""

    wind_params: bool


@dataclass(frozen=True, slots=True)
class Px4Config:
    streams: StreamRates
    params: Px4Params
    sih: Px4SihConfig
    #: Observed: POSCTL entered as a failsafe with no RC connected descends at about this speed, m/s.
    posctl_no_rc_descent_m_s: float = field(metadata=bounds(ge=0))
    #: AUTOPILOT_VERSION.flight_sw_version as (major, minor, patch).
    flight_sw_version: tuple[int, int, int]


@dataclass(frozen=True, slots=True)
class ArduPilotParams:
    """The ArduCopter parameters the mock honours (names, units and types as ArduCopter's)."""

    GUID_OPTIONS: int = field(metadata=bounds(ge=0))  #: int32 bitmask; bit 3 (8): thrust is thrust
    GUID_TIMEOUT: float = field(metadata=bounds(ge=0))  #: s, attitude-target timeout (min 0.1 used)
    DISARM_DELAY: int = field(metadata=bounds(ge=0, le=127))  #: int8 s, auto-disarm on the ground (0 off)
    WPNAV_SPEED_UP: float = field(metadata=bounds(gt=0))  #: cm/s, climb rate at thrust 1 (climb mode)
    WPNAV_SPEED_DN: float = field(metadata=bounds(gt=0))  #: cm/s, descent rate at thrust 0
    LAND_SPEED: float = field(metadata=bounds(gt=0))  #: cm/s, LAND descent
    RTL_ALT: float = field(metadata=bounds(ge=0))  #: cm, RTL return altitude
    MOT_THST_HOVER: float = field(metadata=bounds(gt=0, lt=1))  #: hover thrust of the internal controller
    #: Body-rate target acceleration limits, cdeg/s² (0: none), ArduCopter AC_AttitudeControl.
    ATC_ACCEL_R_MAX: float = field(metadata=bounds(ge=0))
    ATC_ACCEL_P_MAX: float = field(metadata=bounds(ge=0))
    ATC_ACCEL_Y_MAX: float = field(metadata=bounds(ge=0))
    #: s, AP_Motors' spool-up from ground idle to full range (and back), MOT_SPOOL_TIME.
    MOT_SPOOL_TIME: float = field(metadata=bounds(ge=0))
    #: int8 0/1: the offboard thrust (GUID_OPTIONS 8) is divided by the tilt's cosine (``get_throttle_boosted``).
    ATC_ANGLE_BOOST: int = field(metadata=bounds(ge=0, le=1))


@dataclass(frozen=True, slots=True)
class ArduPilotSitlParams:
    """ArduPilot SITL's simulation parameters the mock knows, with their names, units, types and defaults
    (``libraries/SITL/SITL.cpp``; what they do: :mod:`sitl_mock.sim_params`)."""

    SIM_WIND_SPD: float = field(metadata=bounds(ge=0))  #: m/s
    SIM_WIND_DIR: float  #: deg, where the wind comes from
    SIM_WIND_TURB: float = field(metadata=bounds(ge=0))  #: m/s
    SIM_WIND_TC: float  #: s, the wind's filter "time constant" (acts as TC / 2π)
    SIM_WIND_DIR_Z: float  #: deg, 0 horizontal, 90 an updraft
    SIM_WIND_T: int = field(metadata=bounds(ge=0, le=2))  #: int8: 0 square-law profile, 1 none, 2 linear
    SIM_WIND_T_ALT: float  #: m
    SIM_WIND_T_COEF: float  #: (m/s)/m
    SIM_ENGINE_MUL: float  #: PWM scale above 1000 of the servos in SIM_ENGINE_FAIL
    SIM_ENGINE_FAIL: int = field(metadata=bounds(ge=0))  #: int32 bitmask of servo outputs (bit 0: servo 1)
    SIM_SHOVE_X: float  #: m/s², body frame
    SIM_SHOVE_Y: float  #: m/s²
    SIM_SHOVE_Z: float  #: m/s²
    SIM_SHOVE_TIME: int = field(metadata=bounds(ge=0))  #: int32 ms; the SITL sets it back to 0 at the end


@dataclass(frozen=True, slots=True)
class SitlMotorConfig:
    """ArduPilot SITL's motor model (``SIM_Frame.h`` FrameModel defaults, ``SIM_Motor::pwm_to_command``)."""

    pwm_min: float = field(metadata=bounds(ge=0))  #: MOT_PWM_MIN
    pwm_max: float = field(metadata=bounds(gt=0))  #: MOT_PWM_MAX
    spin_min: float = field(metadata=bounds(ge=0, lt=1))  #: MOT_SPIN_MIN
    spin_max: float = field(metadata=bounds(gt=0, le=1))  #: MOT_SPIN_MAX
    expo: float = field(metadata=bounds(ge=0, le=1))  #: propExpo (MOT_THST_EXPO)

    def __post_init__(self) -> None:
        if not self.pwm_min < self.pwm_max or not self.spin_min < self.spin_max:
            raise ValueError("needs pwm_min < pwm_max and spin_min < spin_max")


@dataclass(frozen=True, slots=True)
class ArduPilotSitlConfig:
    """What ArduPilot SITL's own simulation parameters do in the mock (:mod:`sitl_mock.sim_params`)."""

    params: ArduPilotSitlParams
    #: SIM_RATE_HZ: the SITL's physics rate, whose steps its turbulence filter counts, Hz.
    rate_hz: float = field(metadata=bounds(gt=0))
    #: The wind acts only from this long after boot (SITL_State's ``wind_start_delay_micros``), s.
    wind_start_delay_s: float = field(metadata=bounds(ge=0))
    #: Seed of the turbulence's random draws (lockstep runs repeat).
    turbulence_seed: int
    motor: SitlMotorConfig


@dataclass(frozen=True, slots=True)
class ArduPilotConfig:
    streams: StreamRates
    params: ArduPilotParams
    sitl: ArduPilotSitlConfig
    #: Simulated seconds after boot until the "EKF" has a position (LOCAL_POSITION_NED, arming).
    ekf_ready_s: float = field(metadata=bounds(ge=0))
    #: Observed: the NAV_TAKEOFF climb starts this long after the ACK (motor spool-up), s.
    takeoff_spool_s: float = field(metadata=bounds(ge=0))
    #: ArduCopter's ARMING_DELAY_SEC (config.h, not a parameter): no motor output this long after arming, s.
    arming_delay_s: float = field(metadata=bounds(ge=0))
    #: Default NAV_TAKEOFF altitude when param7 is 0 or not finite, m.
    default_takeoff_alt_m: float = field(metadata=bounds(gt=0))
    flight_sw_version: tuple[int, int, int]


@dataclass(frozen=True, slots=True)
class PayloadEvent:
    """A payload picked up (added mass > 0) or dropped (< 0) in flight, at simulated time ``t_s``.

    Give exactly one of ``add_mass_kg`` and ``add_mass_pct``. Events add up: the mass after an event
    is ``plant.mass_kg`` plus every added mass so far, and must stay > 0. Applied by the vehicle loop
    at the first physics step boundary at or after ``t_s`` (exactly ``t_s`` when it is a multiple of
    ``physics_dt_s``); the payload is at rest relative to the body (:meth:`Multirotor.set_payload
    <sitl_mock.multirotor.Multirotor.set_payload>`): velocity and body rates are continuous.
    """

    #: Simulated time (the lockstep clock: seconds since boot), s.
    t_s: float = field(metadata=bounds(ge=0))
    #: Added mass, kg (negative: a drop).
    add_mass_kg: float | None = None
    #: Added mass in percent of the vehicle file's mass ``plant.mass_kg`` (30: +30 %; negative: a drop).
    add_mass_pct: float | None = None
    #: Principal inertia (Ixx, Iyy, Izz) FRD of the whole vehicle after the event, kg·m²; null: the
    #: vehicle file's scaled by (mass after the event) / ``plant.mass_kg``, whatever earlier events set.
    inertia_kg_m2: tuple[float, float, float] | None = field(default=None, metadata=bounds(gt=0))

    def __post_init__(self) -> None:
        if (self.add_mass_kg is None) == (self.add_mass_pct is None):
            raise ValueError("give exactly one of add_mass_kg and add_mass_pct")

    def added_kg(self, nominal_mass_kg: float) -> float:
        """The added mass in kg, for a vehicle whose file says *nominal_mass_kg*."""
        if self.add_mass_kg is not None:
            return self.add_mass_kg
        assert self.add_mass_pct is not None
        return nominal_mass_kg * self.add_mass_pct / 100.0


@dataclass(frozen=True, slots=True)
class RecordConfig:
    """What the mock writes when it records (``sitl-mock --record FILE.mcap``, :mod:`sitl_mock.recording`)."""

    #: Rate of the ground-truth samples (``/truth/state``, the pose, ``/truth/disturbance``) on the
    #: simulated clock, Hz; taken at the first physics step at or after each multiple of 1/rate (0: none).
    truth_rate_hz: float = field(metadata=bounds(ge=0))


@dataclass(frozen=True, slots=True)
class MockConfig:
    personality: Personality
    #: Vehicle name (``config/vehicles/NAME.yaml``) or path; loaded into ``plant``.
    vehicle: str
    #: Physics step, s (a whole number of microseconds).
    physics_dt_s: float = field(metadata=bounds(gt=0, le=0.005))
    initial: InitialConfig
    home: HomeConfig
    #: Constant wind, NED m/s (air velocity).
    wind_ned_m_s: Vec3
    #: Shared disturbance models (:mod:`sitl_mock.disturbances`): x, y, z are ENU m/s².
    disturbance: list[DisturbanceSpec]
    #: Scheduled payload changes (mass picked up / dropped in flight), in increasing ``t_s``.
    payload: list[PayloadEvent]
    battery: BatteryConfig
    link: LinkConfig
    #: MAVLink 2 signing on every link (:mod:`offboard.mavlink.signing`).
    signing: SigningConfig
    time: TimeConfig
    faults: FaultsConfig
    #: The mock autopilot's own position / attitude control (Hold, Land, Takeoff, failsafes).
    position_control: PositionControlConfig
    #: What the autopilot reports and flies on (:mod:`sitl_mock.estimator`): truth or an EKF-like estimate.
    estimator: EstimatorConfig
    record: RecordConfig
    plant: VehicleParams
    #: The personality's own section; only the active personality's file is loaded.
    px4: Px4Config | None = None
    ardupilot: ArduPilotConfig | None = None

    def __post_init__(self) -> None:
        us = self.physics_dt_s * 1e6
        if abs(us - round(us)) > 1e-6:
            raise ValueError(f"physics_dt_s ({self.physics_dt_s}) must be a whole number of microseconds")
        if not all(math.isfinite(v) for v in self.wind_ned_m_s):
            raise ValueError("wind_ned_m_s must be finite")
        if getattr(self, self.personality) is None:
            raise ValueError(f"personality {self.personality!r} needs its {self.personality!r} section "
                             f"(config/mock/{self.personality}.yaml)")

    def payload_schedule(self) -> list[tuple[int, float, PayloadEvent]]:
        """(time µs, payload kg after the event, event) per payload event, the time rounded up to
        the physics step at or after ``t_s`` (when the vehicle applies it). ValueError (naming
        ``payload[i]``) when the events are not in increasing time or the mass would reach 0."""
        dt_us, nominal = self.physics_dt_us, self.plant.mass_kg
        out: list[tuple[int, float, PayloadEvent]] = []
        payload_kg, last_t = 0.0, -math.inf
        for i, ev in enumerate(self.payload):
            if not ev.t_s > last_t:
                raise ValueError(f"payload[{i}].t_s: {ev.t_s} s is not after the previous event's {last_t} s "
                                 "(list the events in increasing time; merge two at one time)")
            last_t = ev.t_s
            payload_kg += ev.added_kg(nominal)
            if not nominal + payload_kg > 0.0:
                raise ValueError(f"payload[{i}]: the mass after this event would be {nominal + payload_kg:.6g} kg "
                                 f"(plant.mass_kg {nominal} {payload_kg:+.6g}); it must stay > 0")
            out.append((-(-round(ev.t_s * 1e6) // dt_us) * dt_us, payload_kg, ev))
        return out

    @property
    def physics_dt_us(self) -> int:
        return round(self.physics_dt_s * 1e6)

    @property
    def streams(self) -> StreamRates:
        section = self.px4 if self.personality == "px4" else self.ardupilot
        assert section is not None  # checked in __post_init__
        return section.streams


def load_mock_config(personality: str | None = None, vehicle: str | None = None,
                     scenario: str | Path | None = None, sets: Sequence[str] = (),
                     overrides: Sequence[tuple[Mapping[str, Any], str]] = ()) -> MockConfig:
    """Load the mock's configuration (see the module docstring for the order of the layers).

    *personality* / *vehicle* come from the CLI flags; *overrides* are extra (mapping, source) layers
    applied last (the CLI's ``--udp-listen``, a HIL scenario's ``mock:`` section …). The vehicle is
    the one the layers name, the personality file's (``px4-sih-quadx`` / ``ardupilot-sitl-quad``)
    unless a scenario, ``--set``, ``--vehicle`` or an override names another.
    """
    defaults = MOCK_CONFIG_DIR / "defaults.yaml"

    def stack(personality_file: Path | None, under: Layers | None = None, tune_file: Path | None = None) -> Layers:
        layers = (under or Layers()).add_file(defaults)
        if personality_file is not None:  # under the scenario and --set, so a scenario may override it
            layers.add_file(personality_file)
        if tune_file is not None:
            layers.add_file(tune_file)
        if scenario is not None:
            layers.add_file(scenario)
        layers.add_sets(list(sets))
        if personality is not None:
            layers.add({"personality": personality}, "--personality")
        if vehicle is not None:
            layers.add({"vehicle": vehicle}, "--vehicle")
        for mapping, source in overrides:
            layers.add(mapping, source)
        return layers

    top = stack(None)
    pers = top.get("personality")
    if pers not in PERSONALITIES:
        raise ConfigError(f"{top.source_of('personality')}: personality: {pers!r} is not one of "
                          f"{list(PERSONALITIES)}")
    layers = stack(MOCK_CONFIG_DIR / f"{pers}.yaml")
    veh = layers.get("vehicle")
    if not isinstance(veh, str):
        raise ConfigError(f"{layers.source_of('vehicle')}: vehicle: expected a vehicle name or file, got {veh!r}")
    vfile = vehicle_file(veh)
    tune = MOCK_CONFIG_DIR / "tunes" / f"{pers}-{Path(vfile).stem}.yaml"
    full = stack(MOCK_CONFIG_DIR / f"{pers}.yaml", Layers().add(read_yaml(vfile), str(vfile), ("plant",)),
                 tune if tune.is_file() else None)
    cfg = build(MockConfig, full.data, full)
    try:
        cfg.payload_schedule()
    except ValueError as exc:
        raise ConfigError(f"{full.source_of('payload')}: {exc}") from None
    return cfg
