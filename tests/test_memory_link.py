"""The in-process link (``mem:NAME``, offboard/mavlink/memory.py): the same bytes as UDP through the
same codec, and lockstep over it gives the same flight as lockstep over loopback UDP."""

from __future__ import annotations

import asyncio

import numpy as np
import pytest

from offboard.demo import run_demo
from offboard.mavlink.connection import MavConnection
from offboard.mavlink.memory import MemoryTransport, fresh_name
from offboard.mavlink.url import UrlError, parse_url
from sitl_mock.testing import Gcs, LockstepController, mock_config
from sitl_mock.vehicle import MockVehicle
from tests.test_mock_lockstep import FAULTS, LOCKSTEP, climb_script


def test_mem_urls() -> None:
    ep = parse_url("mem:flight-1.a_b")
    assert (ep.scheme, ep.device, str(ep)) == ("mem", "flight-1.a_b", "mem:flight-1.a_b")
    for bad in ("mem:", "mem:a b", "mem:a:b"):
        with pytest.raises(UrlError):
            parse_url(bad)
    assert fresh_name() != fresh_name()


async def test_datagrams_reach_every_other_endpoint_in_order() -> None:
    name = fresh_name("t")
    a, b, c = (MavConnection(f"mem:{name}", s, 1) for s in (1, 2, 3))
    async with a, b, c:
        assert isinstance(a.transport, MemoryTransport)
        seen: dict[str, list[tuple[int, object]]] = {"b": [], "c": []}
        b.on_message.append(lambda m, ch: seen["b"].append((m.time_boot_ms, ch.peer)))
        c.on_message.append(lambda m, ch: seen["c"].append((m.time_boot_ms, ch.peer)))
        for t in range(5):
            a.send(a.mav.system_time_encode(0, t))
        await asyncio.sleep(0)
        addr = a.transport.local_address
        assert seen["b"] == seen["c"] == [(t, addr) for t in range(5)]  # one reader run, in send order
        assert a.transport.stats.chunks_out == 5 and b.transport.stats.chunks_in == 5
        assert addr == ("mem", name, 1) and b.transport.local_address == ("mem", name, 2)
    # Alone on the name: counted, not raised.
    async with MavConnection(f"mem:{fresh_name('t')}", 1, 1) as lone:
        lone.send(lone.mav.system_time_encode(0, 1))
        assert lone.transport.stats.no_peer == 1 and not lone.transport.has_peer


async def test_a_reopened_endpoint_gets_its_old_address_back() -> None:
    """Like a vehicle restarting on its UDP port: its peer, pinned to its address, keeps hearing it."""
    name = fresh_name("t")
    async with MavConnection(f"mem:{name}", 1, 1) as daemon:
        vehicle = MavConnection(f"mem:{name}", 2, 1)
        await vehicle.open()
        first = vehicle.transport.local_address
        await vehicle.close()
        again = MavConnection(f"mem:{name}", 2, 1)
        async with again:
            assert again.transport.local_address == first and daemon.transport.has_peer


def _rows(run: object) -> dict[str, np.ndarray]:
    return {k: np.asarray(v, float) for k, v in run.result.record.rows.items()}  # type: ignore[attr-defined]


async def _scripted(link: str, faults: list[str]) -> tuple[list, MockVehicle]:
    if link == "udp":
        cfg, p_vehicle, p_client = mock_config("px4", [*LOCKSTEP, *faults])
        gcs = Gcs(f"udpin:127.0.0.1:{p_client}", ("127.0.0.1", p_vehicle))
    else:
        name = fresh_name("t")
        cfg, _, _ = mock_config("px4", [*LOCKSTEP, *faults], udp=False, memory=name)
        gcs = Gcs(f"mem:{name}")
    async with gcs, MockVehicle(cfg) as veh:
        ctl = LockstepController(gcs, 4, climb_script(gcs), record=True)
        await ctl.run(1500)
    return ctl.recorded, veh


@pytest.mark.parametrize("faults", [[], FAULTS], ids=["clean", "with-faults"])
async def test_a_scripted_controller_sees_the_same_flight_over_udp_and_in_memory(faults: list[str]) -> None:
    """Message for message, the vehicle's truth and events: a controller that waits for each
    end-of-frame marker before it sends its frame (setpoint + grant) cannot tell the links apart."""
    (a, veh_a), (b, veh_b) = [await _scripted(link, faults) for link in ("udp", "memory")]
    assert len(a) > 500 and repr(a) == repr(b)
    assert veh_a.truth == veh_b.truth and veh_a.events == veh_b.events
    assert veh_a.mode == "OFFBOARD"


@pytest.mark.slow
@pytest.mark.parametrize("personality", ["px4", "ardupilot"])
async def test_the_daemon_flies_the_same_flight_over_udp_and_in_memory(personality: str) -> None:
    """The demo, frame for frame: every recorded row, and the same events in the same order (the
    link counters aside: the kernel's drop counter and the queue's peak are the link's own). An
    event the sequencing logs when an answer reaches it (ArduPilot's GUID_OPTIONS echo) may carry a
    time a frame or two apart: the sequencing is not synchronous with the lockstep frames, and the
    answer takes fewer event-loop iterations in memory (docs/mock.md, lockstep over memory)."""
    udp, mem = [await run_demo(personality, link=link) for link in ("udp", "memory")]
    assert mem.mock.links[0].conn.endpoint.scheme == "mem" and udp.mock.udp_address is not None
    ra, rb = _rows(udp), _rows(mem)
    assert ra.keys() == rb.keys() and len(ra["t_s"]) > 1000
    for key in ra:
        np.testing.assert_array_equal(ra[key], rb[key], err_msg=key)

    def events(run: object) -> list:
        return [e for e in run.result.events if not e[1].startswith("link counters")]  # type: ignore[attr-defined]

    wall = {"wall_time_s", "loop_rate_wall_hz", "latency_p50_ms", "latency_p99_ms", "events"}  # wall clock, or below
    assert {k: v for k, v in udp.metrics.items() if k not in wall} == {k: v for k, v in mem.metrics.items()
                                                                        if k not in wall}
    assert mem.metrics["scenario"] == "demo"
    ea, eb = events(udp), events(mem)
    assert [text for _, text in ea] == [text for _, text in eb] and udp.metrics["ok"] and mem.metrics["ok"]
    period_s = 1.0 / udp.settings.daemon.rate_hz
    assert all(abs(ta - tb) <= 2 * period_s + 1e-9 for (ta, _), (tb, _) in zip(ea, eb, strict=True))
