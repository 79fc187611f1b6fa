"""The mock vehicle's flight recording: what crossed its links and what really happened.

``MockVehicle(cfg, recorder=Recorder("mock.mcap"))`` or ``sitl-mock --record mock.mcap`` writes,
through :class:`offboard.recording.Recorder` (JSON with a JSON Schema on every channel, crash-safe
chunks), every time on the **simulated clock** (seconds since boot, the mock's ``time_boot_ms``
/ 1000) — both the message fields (``t_rx_s``, ``t_s``) and the MCAP log times:

``/mavlink/in``
    every chunk as received from the socket (a UDP datagram, or a piece of a TCP stream), stamped
    with the simulated time at which the mock read it, **before** the inbound fault injection: what
    the ground station sent, not what survived the faults (lockstep grants included; also the
    bytes a test passes to :meth:`MockVehicle.inject`).
``/mavlink/out``
    every datagram (or TCP write) handed to the transport — after the outbound faults, so what left
    the vehicle — stamped with the simulated time it was sent (the end of its batch of steps).
``/truth/state``
    the true state (ground truth, not telemetry) as the law's ``VehicleState``: ENU/FLU, ZYX Euler
    angles and Euler-angle rates, converted by :mod:`offboard.frames` (as the daemon converts
    telemetry); ``rotor_gyro_rad_s`` is the true Ω of the paper's eq. 1 (:func:`rotor_gyro_rad_s`).
    At ``record.truth_rate_hz`` (default 50 Hz): at t = 0 and at the first physics step at or after
    each multiple of the interval.
``/vehicle/pose``, ``/tf``
    the same truth as ``foxglove.PoseInFrame`` / ``foxglove.FrameTransform`` (world = ENU,
    base_link = FLU), so Foxglove's 3D panel shows the true flight. A daemon recording uses the
    same two topics for its *estimated* pose; keep the two recordings in separate files (the
    mock's state topic, ``/truth/state``, differs from the daemon's ``/vehicle/state``).
``/truth/disturbance``
    a series at the truth rate: ``d_x, d_y, d_z`` (ENU m/s²) and ``d_roll, d_pitch, d_yaw`` (about
    body FLU, rad/s²) that acted during the last physics step (names as ``/paper/disturbance``), and
    the constant wind ``wind_x_m_s, wind_y_m_s, wind_z_m_s`` (ENU air velocity), and the plant's
    current total mass ``mass_kg`` (it changes with the config's ``payload`` schedule: a payload is
    a disturbance of the plant's parameters; events "payload" on ``/events`` say when).
``/events``
    every :class:`~sitl_mock.vehicle.MockEvent` (mode, arming, failsafe, lockstep, statustext,
    ekf, ...), with ``kind`` and ``text`` = the event's detail.

Several links share ``/mavlink/in`` and ``/mavlink/out`` (the recorder's channels carry no link
id). The recorder belongs to the caller, who closes it (after :meth:`MockVehicle.stop`, which
flushes the last datagrams). Without a recorder the mock pays one integer comparison per physics
step and nothing on its links.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from offboard import frames
from offboard.control.types import VehicleState
from sitl_mock.disturbances import DISTURBANCE_KEYS as CHANNEL_DISTURBANCE_KEYS

if TYPE_CHECKING:
    from offboard.recording.writer import Recorder
    from sitl_mock.multirotor import Multirotor

TRUTH_TOPIC = "/truth/state"
DISTURBANCE_TOPIC = "/truth/disturbance"
DISTURBANCE_KEYS = (*CHANNEL_DISTURBANCE_KEYS, "wind_x_m_s", "wind_y_m_s", "wind_z_m_s", "mass_kg")
#: "Never" for the next truth sample when nothing is recorded (a plain int compare per step).
NEVER_US = 1 << 62


def rotor_gyro_rad_s(rotor_rad_s: tuple[float, float, float, float]) -> float:
    """The paper's Ω (eq. 1: φ̈ ∋ (J_r/I_x) θ̇ Ω, θ̈ ∋ −(J_r/I_y) φ̇ Ω) from the mock's rotor speeds.

    The mock's rotor momentum is h_r = −J_r(ω1 + ω2 − ω3 − ω4) about body FRD z (motors 1, 2 CCW;
    3, 4 CW, PX4 order), i.e. +J_r(ω1 + ω2 − ω3 − ω4) about FLU z (up). Euler's −ω × h_r then gives
    φ̈ ∋ −q h_z/I_x, which is the paper's term for h_z = −J_r Ω: Ω = ω3 + ω4 − ω1 − ω2.
    """
    return rotor_rad_s[2] + rotor_rad_s[3] - rotor_rad_s[0] - rotor_rad_s[1]


def truth_vehicle_state(phys: Multirotor) -> VehicleState:
    """The physics' true state as the control law sees states: ENU/FLU, ZYX Euler, Euler rates."""
    euler = frames.euler_from_quat(frames.quat_ned_frd_to_enu_flu(phys.q_ned_frd))
    p, q, r = frames.frd_to_flu(phys.omega_frd_rad_s)
    return VehicleState(pos_enu_m=frames.ned_to_enu(phys.pos_ned_m), vel_enu_m_s=frames.ned_to_enu(phys.vel_ned_m_s),
                        euler_rad=euler, euler_rate_rad_s=frames.body_rates_to_euler_rates(euler[0], euler[1], p, q, r),
                        rotor_gyro_rad_s=rotor_gyro_rad_s(phys.rotor_rad_s))


class MockRecording:
    """The vehicle's side of a :class:`Recorder`: the samples, the link taps, the grid of truth times."""

    def __init__(self, recorder: Recorder, phys: Multirotor, wind_ned_m_s: tuple[float, float, float],
                 truth_rate_hz: float) -> None:
        self.recorder = recorder
        self.phys = phys
        self._wind_enu = frames.ned_to_enu(wind_ned_m_s)
        #: Truth interval, µs (0: no truth samples).
        self.interval_us = round(1e6 / truth_rate_hz) if truth_rate_hz > 0 else 0
        if truth_rate_hz > 0 and self.interval_us < 1:
            raise ValueError(f"record.truth_rate_hz {truth_rate_hz} is above 1 MHz")

    def first_due_us(self) -> int:
        return 0 if self.interval_us else NEVER_US

    def truth(self, t_us: int) -> int:
        """Record the truth at *t_us*; returns when the next sample is due."""
        t = t_us * 1e-6
        rec = self.recorder
        rec.state(t, truth_vehicle_state(self.phys), topic=TRUTH_TOPIC, pose=True)
        d = self.phys.applied_disturbance
        w = self._wind_enu
        rec.series(t, DISTURBANCE_TOPIC, dict(zip(DISTURBANCE_KEYS, (*d, *w, self.phys.mass_kg), strict=True)))
        return (t_us // self.interval_us + 1) * self.interval_us

    def inbound(self, t_s: float, data: bytes, datagram: bool) -> None:
        self.recorder.inbound_frame(t_s, data, datagram)

    def outbound(self, t_s: float, data: bytes) -> None:
        self.recorder.outbound_frame(t_s, data)

    def event(self, t_s: float, kind: str, detail: str) -> None:
        self.recorder.event(t_s, kind, detail)
