"""``mock:px4`` / ``mock:ardupilot``: the bundled mock vehicle (:mod:`sitl_mock`) in this process, in lockstep.

The daemon reaches it over an in-process MAVLink link (``mem:NAME``: the same bytes and codec as UDP, no
sockets, :mod:`offboard.mavlink.memory`), as ``offboard demo`` and ``offboard hil run`` do; simulated time
advances only as the daemon grants it, so a flight repeats exactly and takes a few seconds of wall time.
Only this module of :mod:`offboard.api` imports :mod:`sitl_mock`, and only for a ``mock:`` URL.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

from offboard.mavlink.memory import fresh_name
from sitl_mock.config import MockConfig, load_mock_config
from sitl_mock.vehicle import MockVehicle

PERSONALITIES = ("px4", "ardupilot")


class InProcessMock:
    """The mock of a ``mock:PERSONALITY`` URL: *overrides* / *sets* on its configuration (config/mock/)."""

    def __init__(self, personality: str, overrides: Sequence[tuple[Mapping[str, Any], str]] = (),
                 sets: Sequence[str] = ()) -> None:
        if personality not in PERSONALITIES:
            raise ValueError(f"mock:{personality}: unknown personality (mock:px4 or mock:ardupilot)")
        self.name = fresh_name("api")
        link = {"udp_listen": None, "udp_send": None, "tcp": None, "memory": self.name}
        time = {"lockstep": True, "hold_until_first_grant": True, "speedup": 1e9}
        self.config: MockConfig = load_mock_config(personality, sets=sets, overrides=[
            *overrides, ({"link": link, "time": time}, f"mock:{personality} (in-process, lockstep)")])
        self.vehicle: MockVehicle | None = None

    @property
    def url(self) -> str:
        """The daemon's URL of the mock."""
        return f"mem:{self.name}"

    def daemon_overrides(self) -> list[tuple[dict[str, Any], str]]:
        """The daemon's settings layer this mock calls for: the exact-telemetry tuning when it reports its
        exact truth (as ``offboard demo``)."""
        from offboard.demo import exact_telemetry_tuning

        return exact_telemetry_tuning(self.config)

    async def start(self, controller_alive: Callable[[], bool]) -> MockVehicle:
        """Start it (once the daemon's link is open); *controller_alive*: while True, it waits for the daemon's
        grants however long they take."""
        self.vehicle = MockVehicle(self.config, controller_alive=controller_alive)
        await self.vehicle.start()
        return self.vehicle

    async def stop(self) -> None:
        if self.vehicle is not None:
            await self.vehicle.stop()
