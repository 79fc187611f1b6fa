"""State assembly from MAVLink (NED/FRD) into the law's frame (ENU/FLU), against known poses."""

from __future__ import annotations

import math

import pytest

from offboard import frames
from offboard.daemon.autopilot import mode_name, set_mode_params
from offboard.daemon.state import StateAssembler
from offboard.frames import body_rates_to_euler_rates
from offboard.mavlink.codec import MavCodec

TX = MavCodec(1, 1)
M = TX.mav


def _att(t_ms, roll, pitch, yaw, p=0.0, q=0.0, r=0.0):
    return M.attitude_encode(t_ms, roll, pitch, yaw, p, q, r)


def _pos(t_ms, x, y, z, vx=0.0, vy=0.0, vz=0.0):
    return M.local_position_ned_encode(t_ms, x, y, z, vx, vy, vz)


def test_known_pose_ned_to_enu() -> None:
    a = StateAssembler("px4")
    assert a.state() is None
    a.update(_att(1000, 0.1, 0.2, 0.0, 0.1, 0.2, 0.3), 5.0)
    a.update(_pos(1000, 1.0, 2.0, -3.0, 0.5, 0.0, -1.0), 5.0)
    st = a.state()
    assert st is not None
    # 1 m north, 2 m east, 3 m up → ENU (2, 1, 3); moving north 0.5 m/s and up 1 m/s.
    assert st.pos_enu_m == (2.0, 1.0, 3.0)
    assert st.vel_enu_m_s == (0.0, 0.5, 1.0)
    # Facing north (NED yaw 0) is ENU yaw +90°; FLU pitch is the opposite sign of FRD pitch.
    assert st.euler_rad == pytest.approx((0.1, -0.2, math.pi / 2))
    expected = body_rates_to_euler_rates(0.1, -0.2, 0.1, -0.2, -0.3)
    assert st.euler_rate_rad_s == pytest.approx(expected)
    assert a.state_time_s == 1.0 and a.vehicle_time_s == 1.0


def test_attitude_quaternion_agrees_with_attitude() -> None:
    a, b = StateAssembler(), StateAssembler()
    roll, pitch, yaw = 0.3, -0.2, 2.5
    q = frames.quat_from_euler(roll, pitch, yaw)
    a.update(_att(10, roll, pitch, yaw), 0.0)
    b.update(M.attitude_quaternion_encode(10, *q, 0.0, 0.0, 0.0), 0.0)
    for s in (a, b):
        s.update(_pos(10, 0, 0, 0), 0.0)
    assert a.state().euler_rad == pytest.approx(b.state().euler_rad, abs=1e-6)


def test_odometry_body_velocity_is_rotated() -> None:
    a = StateAssembler()
    q = frames.quat_from_euler(0.0, 0.0, math.pi / 2)  # facing east
    odo = M.odometry_encode(2_000_000, 1, 12, 1.0, 2.0, -3.0, list(q), 1.0, 0.0, 0.0, 0, 0, 0,
                            [math.nan] * 21, [math.nan] * 21, 0, 0, 0)
    a.update(odo, 0.0)
    a.update(_att(2000, 0.0, 0.0, math.pi / 2), 0.0)
    st = a.state()
    # 1 m/s forward while facing east is 1 m/s east: ENU (1, 0, 0).
    assert st.vel_enu_m_s == pytest.approx((1.0, 0.0, 0.0), abs=1e-9)
    assert st.pos_enu_m == pytest.approx((2.0, 1.0, 3.0))


def test_non_finite_is_dropped_and_counted() -> None:
    a = StateAssembler()
    a.update(_att(10, 0.0, 0.0, 0.0), 0.0)
    a.update(_pos(10, 0, 0, -1), 0.0)
    a.update(_att(20, math.nan, 0.0, 0.0), 0.0)
    a.update(_pos(20, 0, math.inf, -1), 0.0)
    assert a.stats.non_finite["ATTITUDE"] == 1 and a.stats.non_finite["LOCAL_POSITION_NED"] == 1
    assert a.state_time_s == 0.01 and all(math.isfinite(v) for v in a.state().pos_enu_m)


def test_reordered_sample_is_ignored() -> None:
    a = StateAssembler(reboot_jump_s=1.0)
    a.update(_pos(5000, 1, 1, -1), 0.0)
    a.update(_pos(4990, 9, 9, -9), 0.0)  # duplicate/reordered: older than what we have
    a.update(_att(5000, 0, 0, 0), 0.0)
    assert a.state().pos_enu_m == (1.0, 1.0, 1.0) and a.stats.stale_order == 1


# -- the time base: late duplicates, reboots (offboard/daemon/state.py module docstring) ----------------

HB = M.heartbeat_encode(2, 12, 0x9D, 393216, 4)  # PX4 in OFFBOARD, armed


def _flying(t0_ms: int = 20_000, rate_hz: float = 100.0) -> StateAssembler:
    """An assembler that has flown on the vehicle's clock up to *t0_ms* (ATTITUDE + LOCAL_POSITION_NED)."""
    a = StateAssembler(loop_rate_hz=rate_hz)
    a.update(HB, 0.0)
    for ms in range(t0_ms - 500, t0_ms + 1, 10):
        a.update(_att(ms, 0.1, 0.0, 0.0), ms * 1e-3)
        a.update(_pos(ms, 5.0, 0.0, -2.0), ms * 1e-3)
        a.tick()
    return a


def _held(a: StateAssembler) -> tuple[float, float]:
    return a.attitude.vehicle_time_s, a.position.vehicle_time_s


@pytest.mark.parametrize("age_s", [1.01, 1.5, 3.0, 10.0, 19.99])
def test_one_late_duplicate_of_any_age_is_dropped_and_counted(age_s: float) -> None:
    a = _flying()
    before = a.state()
    ms = round(20_000 - age_s * 1e3)
    a.update(_att(ms, 0.9, 0.0, 0.0), 20.005)
    a.update(_pos(ms, -7.0, 3.0, -1.0), 20.005)
    assert a.reboots == 0 and a.state() == before and _held(a) == (20.0, 20.0)
    assert a.stats.off_base == 2 and a.candidate is not None and a.candidate.behind
    a.update(_att(20_010, 0.1, 0.0, 0.0), 20.01)  # the vehicle's own clock goes on: the candidate is dropped
    assert a.candidate is None and a.stats.time_bases_dropped == 1 and a.attitude.vehicle_time_s == 20.01


def test_a_late_copy_of_a_whole_second_in_order_between_live_samples_is_never_a_reboot() -> None:
    """A buffering link delivers a 1 s old segment again, sample by sample and in order, with its
    HEARTBEATs, interleaved with the live stream: each live sample drops the candidate."""
    a = _flying()
    for k in range(1, 200):
        live, old = 20_000 + 10 * k, 18_000 + 10 * k
        a.update(_att(old, 0.9, 0.0, 0.0), live * 1e-3)
        a.update(_pos(old, -7.0, 3.0, -1.0), live * 1e-3)
        if k % 50 == 0:
            a.update(HB, live * 1e-3)
        a.update(_att(live, 0.1, 0.0, 0.0), live * 1e-3)
        a.update(_pos(live, 5.0, 0.0, -2.0), live * 1e-3)
        a.tick()
    assert a.reboots == 0 and a.forward_jumps == 0 and _held(a) == (21990 * 1e-3, 21990 * 1e-3)
    assert a.stats.off_base == 2 * 199 and a.state().pos_enu_m == (0.0, 5.0, 2.0)


def test_a_burst_of_old_datagrams_dumped_at_once_is_not_a_reboot() -> None:
    """Two seconds of old telemetry with HEARTBEATs arriving in one burst (no control tick in
    between) while the live stream pauses: it spans the confirmation time on its own clock, but not
    on the loop's, so the next live sample drops it."""
    a = _flying()
    for ms in range(17_000, 19_000, 10):
        a.update(_att(ms, 0.9, 0.0, 0.0), 20.001)
        a.update(_pos(ms, -7.0, 3.0, -1.0), 20.001)
        if ms % 1000 == 0:
            a.update(HB, 20.001)
    c = a.candidate
    assert c is not None and c.samples == 400 and c.heartbeat and c.span_s >= 1.9 and c.ticks == 0
    assert a.reboots == 0 and _held(a) == (20.0, 20.0)
    a.update(_att(20_010, 0.1, 0.0, 0.0), 20.01)
    assert a.candidate is None and a.reboots == 0


def _reboot(a: StateAssembler, heartbeat_at_ms: int | None, ticks_per_sample: int = 1, until_ms: int = 2000) -> int:
    """The vehicle's clock restarts at 0 (telemetry every 10 ms; one HEARTBEAT at *heartbeat_at_ms*);
    returns the new-base time (ms) of the sample at which the reboot was declared (−1: never)."""
    for ms in range(0, until_ms, 10):
        a.update(_att(ms, 0.3, 0.0, 0.0), 0.0)
        a.update(_pos(ms, 1.0, 1.0, 0.0), 0.0)
        if heartbeat_at_ms is not None and ms == heartbeat_at_ms:
            a.update(HB, 0.0)
        for _ in range(ticks_per_sample):
            a.tick()
        if a.reboots:
            return ms
    return -1


def test_a_reboot_is_declared_once_the_new_clock_persisted_and_a_heartbeat_came() -> None:
    a = _flying()
    declared = _reboot(a, heartbeat_at_ms=600)
    assert declared == 600 and a.reboots == 1 and a.last_reboot_jump_s == (20.0, 0.0)
    # The state from before is forgotten (declared at a tick: nothing held); new-base samples from then on.
    assert a.state() is None and a.vehicle_time_s == 0.6 and a.candidate is None
    a.update(_att(610, 0.3, 0.0, 0.0), 0.0)
    a.update(_pos(610, 1.0, 2.0, 0.0), 0.0)
    assert a.state_time_s == 0.61 and a.state().pos_enu_m == (2.0, 1.0, 0.0)


def test_the_reboot_needs_the_confirmation_time_on_both_clocks() -> None:
    # A HEARTBEAT at once: the new clock must still span 0.25 s and the loop run 25 ticks (100 Hz).
    a = _flying()
    assert _reboot(a, heartbeat_at_ms=0) == 250
    # With ten ticks per sample (a 1 kHz loop's view) the span of the new clock is what limits.
    a = _flying(rate_hz=1000.0)
    assert _reboot(a, heartbeat_at_ms=0, ticks_per_sample=10) == 250
    # A slow loop: 25 ticks take longer than 0.25 s of samples.
    a = _flying(rate_hz=100.0)
    for ms in range(0, 400, 10):  # 40 samples but a tick only every 4th
        a.update(_att(ms, 0.3, 0.0, 0.0), 0.0)
        if ms == 0:
            a.update(HB, 0.0)
        if ms % 40 == 0:
            a.tick()
    assert a.reboots == 0 and a.candidate is not None and a.candidate.ticks == 10


def test_no_reboot_without_a_heartbeat_or_system_time_on_the_new_clock() -> None:
    a = _flying()
    assert _reboot(a, heartbeat_at_ms=None) == -1
    assert a.reboots == 0 and _held(a) == (20.0, 20.0) and a.candidate is not None


def test_system_time_corroborates_only_when_the_boot_instant_moved() -> None:
    epoch_s = 1_800_000_000.0
    a = _flying()
    a.update(M.system_time_encode(round((epoch_s + 20.0) * 1e6), 20_000), 20.0)  # boot at epoch_s
    # A copy of an old SYSTEM_TIME (stamped 5 s, booted at epoch_s): no corroboration.
    for ms in range(5000, 5400, 10):
        a.update(_att(ms, 0.3, 0.0, 0.0), 20.1)
        a.tick()
    a.update(M.system_time_encode(round((epoch_s + 5.3) * 1e6), 5300), 20.1)
    for ms in range(5400, 5600, 10):
        a.update(_att(ms, 0.3, 0.0, 0.0), 20.1)
        a.tick()
    assert a.reboots == 0 and a.candidate is not None and not a.candidate.system_time
    # A real reboot: the new boot is 25 s after the old one.
    b = _flying()
    b.update(M.system_time_encode(round((epoch_s + 20.0) * 1e6), 20_000), 20.0)
    b.update(M.system_time_encode(round((epoch_s + 25.1) * 1e6), 100), 20.1)
    for ms in range(100, 400, 10):
        b.update(_att(ms, 0.3, 0.0, 0.0), 20.1)
        b.tick()
    assert b.reboots == 1


def test_a_bogus_future_stamp_is_dropped_and_a_clock_that_really_moved_on_is_followed() -> None:
    a = _flying()
    a.update(_att(90_000, 0.9, 0.0, 0.0), 20.0)  # 70 s ahead, once, with no silence before it
    a.update(_att(20_010, 0.1, 0.0, 0.0), 20.01)
    assert a.forward_jumps == 0 and a.attitude.vehicle_time_s == 20.01 and a.stats.off_base == 1
    # The vehicle's clock leaps 3 s ahead without a gap (a stamp from elsewhere until it persists):
    # adopted after 0.25 s with a HEARTBEAT on it, the state kept meanwhile.
    for ms in range(23_010, 23_400, 10):
        a.update(_att(ms, 0.2, 0.0, 0.0), ms * 1e-3)
        a.update(_pos(ms, 6.0, 0.0, -2.0), ms * 1e-3)
        if ms == 23_010:
            a.update(HB, 23.01)
            assert a.state().pos_enu_m == (0.0, 5.0, 2.0)  # not yet: the old state is kept
        a.tick()
    assert a.forward_jumps == 1 and a.reboots == 0 and a.attitude.vehicle_time_s > 23.2


def test_telemetry_back_after_a_gap_is_used_at_once() -> None:
    """3 s without a sample while the loop ticked on (the watchdog): the next sample, 3 s ahead, is
    the vehicle's clock after a gap, not a stamp from elsewhere — used at once."""
    a = _flying()
    for _ in range(300):
        a.tick()
    a.update(_att(23_000, 0.2, 0.0, 0.0), 23.0)
    a.update(_pos(23_000, 6.0, 0.0, -2.0), 23.0)
    assert _held(a) == (23.0, 23.0) and a.stats.off_base == 0 and a.candidate is None
    # Without a loop (the open-loop log replays) every leap ahead is taken as such a gap.
    b = StateAssembler()
    b.update(_att(1000, 0.0, 0.0, 0.0), 0.0)
    b.update(_att(5000, 0.1, 0.0, 0.0), 0.0)
    assert b.attitude.vehicle_time_s == 5.0


@pytest.mark.parametrize("custom_mode,name", [(50593792, "AUTO.LOITER"), (393216, "OFFBOARD"),
                                              (196608, "POSCTL"), (100925440, "AUTO.LAND")])
def test_px4_observed_heartbeat_modes(custom_mode: int, name: str) -> None:
    # Values from the spec's table of a real PX4 SITL (Hold, OFFBOARD, POSCTL, AUTO.LAND).
    assert mode_name("px4", custom_mode) == name
    a = StateAssembler("px4")
    a.update(M.heartbeat_encode(2, 12, 0x9D, custom_mode, 4), 1.0)
    assert a.mode == name and a.armed


def test_mode_requests() -> None:
    assert set_mode_params("px4", "OFFBOARD") == (1.0, 6.0, 0.0)
    assert set_mode_params("px4", "AUTO.LOITER") == (1.0, 4.0, 3.0)
    assert set_mode_params("ardupilot", "GUIDED") == (1.0, 4.0, 0.0)
    assert mode_name("ardupilot", 4) == "GUIDED" and mode_name("ardupilot", 99) == "UNKNOWN(99)"
    with pytest.raises(ValueError, match="unknown PX4 mode"):
        set_mode_params("px4", "GUIDED")


def test_a_lone_heartbeat_showing_another_mode_is_not_taken() -> None:
    """A late copy of an old HEARTBEAT (AUTO.LOITER, disarmed) amid OFFBOARD armed ones changes
    nothing; a change shown by two in a row is taken; the one being waited for, from one."""
    offboard, loiter_disarmed = 393216 | 0, 50593792
    a = StateAssembler("px4")
    a.update(M.heartbeat_encode(2, 12, 0x9D, offboard, 4), 1.0)
    a.update(M.heartbeat_encode(2, 12, 0x1D, loiter_disarmed, 3), 1.5)  # the stale copy
    assert (a.mode, a.armed) == ("OFFBOARD", True) and a.stats.heartbeats_unconfirmed == 1
    a.update(M.heartbeat_encode(2, 12, 0x9D, offboard, 4), 2.0)
    a.update(M.heartbeat_encode(2, 12, 0x1D, loiter_disarmed, 3), 3.0)  # a real change: twice
    assert (a.mode, a.armed) == ("OFFBOARD", True)
    a.update(M.heartbeat_encode(2, 12, 0x1D, loiter_disarmed, 3), 4.0)
    assert (a.mode, a.armed) == ("AUTO.LOITER", False)
    a.expected = ("AUTO.LAND", False)
    a.update(M.heartbeat_encode(2, 12, 0x1D, 100925440, 3), 5.0)
    assert a.mode == "AUTO.LAND"
