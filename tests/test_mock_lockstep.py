"""Lockstep: the mock advances only as far as it is granted, marks each frame's end, is
deterministic with a scripted controller (link faults included: seeded, on the simulated clock),
and falls back to free-running when grants stop."""

from __future__ import annotations

import asyncio
import time
from collections.abc import Sequence
from typing import Any

import pytest

from sitl_mock.testing import Gcs, LockstepController, mock_config
from sitl_mock.vehicle import MockVehicle

# A generous wall-clock timeout: a loaded CI machine must not make the mock disengage mid-run.
LOCKSTEP = ["time.lockstep=true", "time.hold_until_first_grant=true", "time.lockstep_timeout_wall_s=5"]
FAULTS = ["faults.inbound={loss_pct: 5, latency_ms: 8, jitter_ms: 4, duplicate_pct: 5, reorder_pct: 5, "
          "corrupt_pct: 2, blackout_s: []}",
          "faults.outbound={loss_pct: 5, latency_ms: 6, jitter_ms: 3, duplicate_pct: 5, reorder_pct: 5, "
          "corrupt_pct: 2, blackout_s: [[0.5, 0.7]]}"]


def climb_script(gcs: Gcs):
    """Arm, then OFFBOARD (each sent three times, as a client retries over a lossy link), then climb
    with a little roll rate: exercises the physics."""
    def script(t_ms: int, frame: list[Any]) -> tuple[tuple[float, float, float], float]:
        if t_ms in (20, 60, 100):
            gcs.send(gcs.mav.command_long_encode(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))
        if t_ms in (140, 180, 220):
            gcs.send(gcs.mav.command_long_encode(1, 1, 176, 0, 1, 6, 0, 0, 0, 0, 0))
        return (0.1 if t_ms > 500 else 0.0, 0.0, 0.0), 0.65
    return script


async def run_once(sets: Sequence[str], until_ms: int = 1500) -> tuple[list, MockVehicle]:
    cfg, p_vehicle, p_client = mock_config("px4", [*LOCKSTEP, *sets])
    async with Gcs(f"udpin:127.0.0.1:{p_client}", ("127.0.0.1", p_vehicle)) as gcs, MockVehicle(cfg) as veh:
        ctl = LockstepController(gcs, 4, climb_script(gcs), record=True)
        await ctl.run(until_ms)
        await asyncio.sleep(0.05)
        assert veh.t_us == until_ms * 1000  # never beyond the newest grant
        assert ctl.frames == until_ms // 4
    return ctl.recorded, veh


@pytest.mark.parametrize("faults", [[], FAULTS], ids=["clean", "with-faults"])
async def test_two_lockstep_runs_are_identical(faults: list[str]) -> None:
    a, veh_a = await run_once(faults)
    b, veh_b = await run_once(faults)
    assert len(a) > 500
    assert repr(a) == repr(b)  # (repr: ODOMETRY's NaN covariances never compare equal)
    assert veh_a.truth == veh_b.truth and veh_a.events == veh_b.events
    assert veh_a.mode == "OFFBOARD" and veh_a.truth.pos_ned_m[2] < -0.5
    if faults:
        fo = veh_a.counters.faults_outbound
        assert fo.lost > 0 and fo.duplicated > 0 and fo.reordered > 0 and fo.blacked_out > 0


async def test_marker_follows_the_telemetry_due_at_t() -> None:
    cfg, p_vehicle, p_client = mock_config("px4", [*LOCKSTEP, "px4.streams.ATTITUDE=250"])
    async with Gcs(f"udpin:127.0.0.1:{p_client}", ("127.0.0.1", p_vehicle)) as gcs, MockVehicle(cfg) as veh:
        frames: list[tuple[int, list[Any]]] = []
        ctl = LockstepController(gcs, 4, lambda t, f: frames.append((t, f)))
        await ctl.run(200)
        assert veh.lockstep_engaged
    for t, msgs in frames[1:]:  # (frame 1 also holds the t = 0 burst sent before lockstep engaged)
        # the ATTITUDE stamped T (250 Hz = every 4 ms) arrives before T's marker
        assert [m.time_boot_ms for m in msgs if m.get_type() == "ATTITUDE"][-1] == t
        assert not any(m.get_type() == "SYSTEM_TIME" for m in msgs)  # no stream SYSTEM_TIME while engaged


async def test_stall_falls_back_to_free_running_and_reengages() -> None:
    cfg, p_vehicle, p_client = mock_config("px4", ["time.lockstep=true", "time.lockstep_timeout_wall_s=0.2"],
                                           speedup=1.0)
    async with Gcs(f"udpin:127.0.0.1:{p_client}", ("127.0.0.1", p_vehicle)) as gcs, MockVehicle(cfg) as veh:
        # Before any grant it free-runs at the speedup (1×).
        await asyncio.sleep(0.1)
        assert veh.t_us > 0 and not veh.lockstep_engaged
        with gcs.conn.subscribe({"SYSTEM_TIME"}, lambda m: m.get_srcSystem() == 1) as markers:
            gcs.send(gcs.mav.system_time_encode(0, 0))  # a stale grant: answered with where it is
            marker = await markers.get(1.0)
            now_ms = marker.time_boot_ms
            assert veh.lockstep_engaged and abs(now_ms - veh.t_us // 1000) <= 1
            gcs.send(gcs.mav.system_time_encode(0, now_ms + 10))
            marker = await markers.get(1.0)
            assert marker.time_boot_ms == now_ms + 10
            assert marker.time_unix_usec == cfg.time.epoch_unix_us + (now_ms + 10) * 1000
            await asyncio.sleep(0.1)
            assert veh.t_us == (now_ms + 10) * 1000  # paused at the grant
        wall = time.monotonic()
        await asyncio.sleep(0.4)  # no grant for > lockstep_timeout_wall_s (0.2 s)
        assert veh.counters.lockstep_stalls == 1 and not veh.lockstep_engaged
        assert veh.t_us > (now_ms + 10) * 1000 + 100_000  # free-running again at 1×
        assert [e.detail for e in veh.events_of("lockstep")] == ["engaged", "no grant: free-running"]
        assert time.monotonic() - wall < 2.0


async def test_a_live_in_process_controller_is_waited_for_past_the_timeout() -> None:
    """With ``controller_alive`` answering True the mock stays paused at the grant however long no
    new grant comes; once it answers False, the next wake-up is the usual stall and free-running."""
    cfg, p_vehicle, p_client = mock_config("px4", ["time.lockstep=true", "time.hold_until_first_grant=true",
                                                   "time.lockstep_timeout_wall_s=0.1"], speedup=1.0)
    alive = [True]
    async with Gcs(f"udpin:127.0.0.1:{p_client}", ("127.0.0.1", p_vehicle)) as gcs, \
            MockVehicle(cfg, controller_alive=lambda: alive[0]) as veh:
        with gcs.conn.subscribe({"SYSTEM_TIME"}, lambda m: m.get_srcSystem() == 1) as markers:
            gcs.send(gcs.mav.system_time_encode(0, 20))
            while (await markers.get(1.0)).time_boot_ms != 20:  # the t = 0 SYSTEM_TIME comes first
                pass
        time.sleep(0.25)  # noqa: ASYNC251 (the whole loop stalls for 2.5 timeouts: a loaded machine)
        await asyncio.sleep(0.35)  # and then nobody grants for 3.5 more
        assert veh.t_us == 20_000 and veh.lockstep_engaged and veh.counters.lockstep_stalls == 0
        alive[0] = False
        await asyncio.sleep(0.3)
        assert veh.counters.lockstep_stalls == 1 and not veh.lockstep_engaged and veh.t_us > 20_000


async def test_clock_sleepers_wake_at_their_deadline() -> None:
    """A coroutine sleeping on the mock's simulated clock wakes at the first step at or after its
    deadline (1 kHz physics: exactly on the millisecond), not at the end of a batch of steps."""
    cfg, _, _ = mock_config("px4", speedup=1e9)
    async with MockVehicle(cfg) as veh:
        for deadline, woke in ((0.005, 0.005), (0.1, 0.1), (0.2375, 0.238)):
            await veh.clock.sleep_until(deadline)
            assert veh.sim_time_s == pytest.approx(woke, abs=1e-9)


class _FakeVehicle:
    """What the Lockstep drives (sitl_mock.lockstep.LockstepVehicle), recording what it is told."""

    def __init__(self, dt_us: int = 1000, batch: int = 100) -> None:
        self.t_us, self.dt_us, self.batch = 0, dt_us, batch
        self.markers: list[int] = []
        self.stalls = 0
        self.lockstep: Any = None

    def advance(self, limit_us: float, grant_us: int | None = None) -> None:
        n = self.batch
        while n and self.t_us + self.dt_us <= limit_us:
            self.t_us += self.dt_us
            n -= 1
        if grant_us is not None and self.t_us + self.dt_us > grant_us and self.lockstep.marker_for != grant_us:
            self.markers.append(self.t_us)
            self.lockstep.marker_for = grant_us

    def send_markers(self) -> None:
        self.markers.append(self.t_us)

    async def yield_to_loop(self) -> None:
        await asyncio.sleep(0)

    def forget_datagrams(self) -> None:
        pass

    def reanchor(self) -> None:
        pass

    def on_stall(self) -> None:
        self.stalls += 1

    def record(self, kind: str, detail: str) -> None:
        pass


async def test_the_lockstep_states() -> None:
    """HOLDING until the first grant, RUNNING to it, PARKED at it with its marker out, DUE when a newer
    grant comes while parked (that frame then runs from the reader, the loop's task never woken),
    a stale grant answered at once with where the vehicle is, FREE after the timeout."""
    from sitl_mock.config import TimeConfig
    from sitl_mock.lockstep import Lockstep, LockstepState

    veh = _FakeVehicle()
    cfg = TimeConfig(lockstep=True, speedup=1.0, lockstep_timeout_wall_s=0.3, hold_until_first_grant=True,
                     epoch_unix_us=0, max_batch_steps=20)
    ls = veh.lockstep = Lockstep(cfg, veh.dt_us, veh)
    ls.start()
    assert ls.state is LockstepState.HOLDING and ls.holding and not ls.engaged
    ls.on_grant_ms(4)
    assert ls.state is LockstepState.RUNNING and ls.engaged
    assert await ls.run_engaged() and veh.t_us == 4000 and veh.markers == [4000]
    loop_task = asyncio.get_running_loop().create_task(ls.run_engaged())
    await asyncio.sleep(0)
    assert ls.state is LockstepState.PARKED
    ls.on_grant_ms(8)
    assert ls.state is LockstepState.DUE and ls.frame_due
    ls.run_due_frame(0)
    assert ls.state is LockstepState.PARKED and veh.t_us == 8000 and veh.markers == [4000, 8000]
    assert not loop_task.done()  # the frame ran without waking the loop
    ls.on_grant_ms(6)  # stale: answered with the current time, nothing advanced
    assert veh.markers == [4000, 8000, 8000] and ls.state is LockstepState.PARKED and veh.t_us == 8000
    ls.on_grant_ms(12)
    ls.run_due_frame(3)  # more input waits: the loop is woken instead
    assert await loop_task and veh.t_us == 8000 and ls.state is LockstepState.RUNNING
    assert await ls.run_engaged() and veh.t_us == 12_000
    t0 = time.monotonic()
    while ls.engaged:  # parks, then gives up after the timeout
        await ls.run_engaged()
    assert ls.state is LockstepState.FREE and veh.stalls == 1 and time.monotonic() - t0 >= 0.25
    ls.stop()
