"""The API's own settings (``config/api/defaults.yaml``: ``api`` and the in-process mock's ``mock`` section) and
how ``connect(url, sets=[…])`` routes ``--set``-style overrides: ``api.KEY=V`` here, ``mock.KEY=V`` to the
bundled mock (``mock:`` URLs), anything else to the daemon's settings (``daemon.rate_hz=250``,
``controller.variant=pid``, ``vehicle=…``)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from offboard.conf import CONFIG_DIR, ConfigError, Layers, bounds, build, parse_set

API_DEFAULTS = CONFIG_DIR / "api" / "defaults.yaml"


@dataclass(frozen=True)
class ApiConfig:
    #: A take-off or goto has arrived within this distance of its target, m ...
    acceptance_m: float = field(metadata=bounds(gt=0))
    #: ... and slower than this, m/s.
    rest_speed_m_s: float = field(metadata=bounds(gt=0))
    #: Vehicle time from the reference reaching the target to NotArrived, s.
    arrival_timeout_s: float = field(metadata=bounds(gt=0))
    #: Samples a telemetry() reader may fall behind before its oldest are dropped.
    telemetry_buffer: int = field(metadata=bounds(ge=1))


@dataclass(frozen=True)
class ApiSettings:
    api: ApiConfig
    #: Overrides of the bundled mock's configuration (sitl_mock validates them) with their source.
    mock: tuple[dict[str, Any], str]
    mock_sets: tuple[str, ...]
    daemon_sets: tuple[str, ...]


def split_sets(sets: Sequence[str]) -> tuple[list[str], list[str], list[str]]:
    """(api, mock without its ``mock.`` prefix, daemon) ``KEY=VALUE`` overrides, by their first key."""
    api, mock, daemon = [], [], []
    for expr in sets:
        keys, _ = parse_set(expr)
        if keys[0] == "api":
            api.append(expr)
        elif keys[0] == "mock":
            if len(keys) < 2:
                raise ConfigError(f"--set {expr}: give a key of the mock's configuration (mock.KEY=VALUE)")
            mock.append(expr.split(".", 1)[1])
        else:
            daemon.append(expr)
    return api, mock, daemon


def load_api_settings(sets: Sequence[str] = ()) -> ApiSettings:
    """The defaults file and *sets* (errors name the key and where it was set)."""
    api_sets, mock_sets, daemon_sets = split_sets(sets)
    layers = Layers().add_file(API_DEFAULTS).add_sets(api_sets)
    unknown = set(layers.data) - {"api", "mock"}
    if unknown:
        key = sorted(unknown)[0]
        raise ConfigError(f"{layers.source_of(key)}: {key}: unknown key (known: api, mock)")
    api = build(ApiConfig, layers.data.get("api"), layers, "api")
    mock = layers.data.get("mock") or {}
    if not isinstance(mock, dict):
        raise ConfigError(f"{layers.source_of('mock')}: mock: expected a mapping")
    return ApiSettings(api, (mock, f"{API_DEFAULTS} (mock)"), tuple(mock_sets), tuple(daemon_sets))
