"""Disturbance models shared by every simulation (paper plant, mock vehicle, harness).

Each model adds a value to a list of channels (``x, y, z, roll, pitch, yaw`` or ``all``). On the
paper's plant the values are the d_i of eq. 1: accelerations in m/s² on x, y, z (ENU) and in
rad/s² on the Euler channels. A plant evaluates :meth:`DisturbanceSet.at` at any time within a step
(RK4 sub-steps) after one :meth:`DisturbanceSet.begin_step`, which draws the white noise that is
held over that step.

Kinds: ``cosine``/``sinusoid`` A·cos(ω t + φ); ``constant`` v; ``step`` v for t ≥ t_s;
``gust`` v·(1 − cos(2π (t − t_s)/T))/2 for t_s ≤ t ≤ t_s + T; ``noise`` N(0, σ²) per plant step.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass, field
from typing import Literal

from offboard.conf import bounds

CHANNEL_NAMES = ("x", "y", "z", "roll", "pitch", "yaw")
#: Names of the six channel values in recorded series (``/paper/disturbance``, ``/truth/disturbance``).
DISTURBANCE_KEYS = tuple(f"d_{c}" for c in CHANNEL_NAMES)
ChannelName = Literal["x", "y", "z", "roll", "pitch", "yaw", "all"]


def _check_channels(channels: list[str]) -> None:
    if not channels:
        raise ValueError("channels must name at least one channel")


@dataclass(frozen=True)
class Cosine:
    kind: Literal["cosine", "sinusoid"]
    channels: list[ChannelName]
    amplitude: float
    omega_rad_s: float = field(metadata=bounds(ge=0))
    phase_rad: float = 0.0

    def __post_init__(self) -> None:
        _check_channels(self.channels)

    def at(self, t_s: float) -> float:
        return self.amplitude * math.cos(self.omega_rad_s * t_s + self.phase_rad)


@dataclass(frozen=True)
class Constant:
    kind: Literal["constant"]
    channels: list[ChannelName]
    value: float

    def __post_init__(self) -> None:
        _check_channels(self.channels)

    def at(self, t_s: float) -> float:
        return self.value


@dataclass(frozen=True)
class Step:
    kind: Literal["step"]
    channels: list[ChannelName]
    value: float
    t_s: float = field(metadata=bounds(ge=0))

    def __post_init__(self) -> None:
        _check_channels(self.channels)

    def at(self, t_s: float) -> float:
        return self.value if t_s >= self.t_s else 0.0


@dataclass(frozen=True)
class Gust:
    kind: Literal["gust"]
    channels: list[ChannelName]
    value: float
    t_s: float = field(metadata=bounds(ge=0))
    duration_s: float = field(metadata=bounds(gt=0))

    def __post_init__(self) -> None:
        _check_channels(self.channels)

    def at(self, t_s: float) -> float:
        tau = t_s - self.t_s
        if tau < 0.0 or tau > self.duration_s:
            return 0.0
        return self.value * 0.5 * (1.0 - math.cos(math.tau * tau / self.duration_s))


@dataclass(frozen=True)
class Noise:
    kind: Literal["noise"]
    channels: list[ChannelName]
    sigma: float = field(metadata=bounds(ge=0))
    seed: int = 0

    def __post_init__(self) -> None:
        _check_channels(self.channels)


DisturbanceSpec = Cosine | Constant | Step | Gust | Noise


_ALL = tuple(range(6))


def channel_indices(channels: list[str]) -> tuple[int, ...]:
    if "all" in channels:
        return _ALL
    return tuple(sorted({CHANNEL_NAMES.index(c) for c in channels}))


class DisturbanceSet:
    """The sum of several disturbance models, evaluated per channel."""

    def __init__(self, specs: list[DisturbanceSpec] | tuple[DisturbanceSpec, ...] = ()) -> None:
        self.specs = tuple(specs)
        self._smooth = [(s, channel_indices(s.channels)) for s in self.specs if not isinstance(s, Noise)]
        #: (value at t, channel indices) of the smooth models, in order (bound once: ``at`` runs per RK4 stage).
        self._smooth_at = [(s.at, idx) for s, idx in self._smooth]
        self._noise = [(s, channel_indices(s.channels), random.Random(s.seed))
                       for s in self.specs if isinstance(s, Noise)]
        self._held = [0.0] * 6

    def reset(self) -> None:
        self._noise = [(s, idx, random.Random(s.seed)) for s, idx, _ in self._noise]
        self._held = [0.0] * 6

    def begin_step(self) -> None:
        """Draw the white noise held over the coming plant step."""
        held = [0.0] * 6
        for spec, idx, rng in self._noise:
            for i in idx:
                held[i] += rng.gauss(0.0, spec.sigma)
        self._held = held

    def at(self, t_s: float) -> list[float]:
        """The six channel values at time *t_s* (noise: the value held this step)."""
        out = list(self._held)
        for at, idx in self._smooth_at:
            v = at(t_s)
            if idx is _ALL:  # every channel, in order: the same additions as the loop below
                out = [o + v for o in out]
                continue
            for i in idx:
                out[i] += v
        return out
