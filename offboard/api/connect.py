"""``offboard.connect(url)``: a :class:`~offboard.api.vehicle.Vehicle` for a URL, its settings loaded and checked
(nothing is opened until the ``async with`` block is entered)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from offboard.api.config import load_api_settings
from offboard.api.vehicle import Vehicle
from offboard.conf import ConfigError
from offboard.daemon.config import load_daemon_settings
from offboard.mavlink.url import parse_url

MOCK_SCHEME = "mock:"


def connect(url: str, *, config: str | Path | None = None, sets: Sequence[str] = (),
            record: str | Path | None = None, remotes: Sequence[tuple[str, int]] = ()) -> Vehicle:
    """The vehicle at *url*, to use as ``async with offboard.connect(url) as vehicle:``.

    *url*: any URL of ``offboard run`` (``udpin://0.0.0.0:14540`` for PX4 SITL, ``tcp:127.0.0.1:5760`` for
    ArduPilot SITL's SERIAL0, ``serial:/dev/ttyACM0:921600`` …, docs/daemon.md), or ``mock:px4`` /
    ``mock:ardupilot``: the bundled mock vehicle in this process, in lockstep (a flight of a minute of
    vehicle time takes seconds). *config*: a daemon settings file, as ``offboard run --config``. *sets*:
    ``KEY=VALUE`` overrides — ``api.KEY`` (config/api/defaults.yaml), ``mock.KEY`` (the mock's
    configuration; ``mock:`` URLs only), anything else the daemon's settings (``daemon.rate_hz=250``,
    ``daemon.signing.key_file=…``). *record*: an MCAP file the whole flight is recorded to (what
    ``offboard replay``, ``info``, ``plot`` and ``hil judge`` read). *remotes*: UDP peers to send to before
    they are heard (``udpin`` to a vehicle that waits for us). Bad settings or a bad URL raise here."""
    settings_api = load_api_settings(sets)
    overrides = []
    mock = None
    if url.startswith(MOCK_SCHEME):
        from offboard.api.mock import InProcessMock  # sitl_mock only for a mock: URL

        mock = InProcessMock(url[len(MOCK_SCHEME):], overrides=[settings_api.mock], sets=settings_api.mock_sets)
        overrides = mock.daemon_overrides()
        daemon_url = mock.url
    else:
        if settings_api.mock_sets:
            raise ConfigError(f"{url}: mock.* overrides apply to mock: URLs only")
        parse_url(url)  # a bad URL fails now, with the reason
        daemon_url = url
    settings = load_daemon_settings(config, sets=settings_api.daemon_sets, overrides=overrides)
    return Vehicle(url, daemon_url, settings, settings_api.api, lockstep=mock is not None, mock=mock,
                   record=Path(record) if record is not None else None, remotes=tuple(remotes))
