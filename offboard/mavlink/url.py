"""Connection URLs, parsed in one place (pymavlink/MAVSDK style).

``udpin:HOST:PORT``   listen on HOST:PORT, reply to whoever sent last (PX4 SITL sends to 14540)
``udpout:HOST:PORT``  send to HOST:PORT from an ephemeral port (and receive the replies there)
``tcp:HOST:PORT``     connect to a TCP server (ArduPilot SITL serves 5760)
``tcpin:HOST:PORT``   serve TCP (the mock's ArduPilot-style link)
``serial:DEVICE:BAUD`` a serial port (e.g. ``serial:/dev/ttyACM0:921600``)
``mem:NAME``          an in-process link: every endpoint opened on NAME in this process gets the
                      datagrams the others send (:mod:`offboard.mavlink.memory`; the in-process mock)

``udpin://0.0.0.0:14540`` (MAVSDK's spelling) is accepted too. A bare ``HOST:PORT`` is refused:
pymavlink silently guesses UDP for it, and guessing the direction of a link is how setpoints get
sent nowhere.
"""

from __future__ import annotations

import ipaddress
from dataclasses import dataclass
from typing import Literal

Scheme = Literal["udpin", "udpout", "tcp", "tcpin", "serial", "mem"]
SCHEMES: tuple[Scheme, ...] = ("udpin", "udpout", "tcp", "tcpin", "serial", "mem")
_ALIASES = {"udp": None, "tcpout": "tcp", "serial": "serial"}


class UrlError(ValueError):
    """A connection URL that cannot be used, with the reason."""


@dataclass(frozen=True, slots=True)
class Endpoint:
    scheme: Scheme
    host: str = ""
    port: int = 0
    device: str = ""
    baud: int = 0

    def __str__(self) -> str:
        if self.scheme == "serial":
            return f"serial:{self.device}:{self.baud}"
        if self.scheme == "mem":
            return f"mem:{self.device}"
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"{self.scheme}:{host}:{self.port}"


def _port(text: str, url: str) -> int:
    try:
        port = int(text)
    except ValueError:
        raise UrlError(f"{url!r}: port {text!r} is not a number") from None
    if not 0 < port < 65536:
        raise UrlError(f"{url!r}: port {port} is out of range 1..65535")
    return port


def _host(text: str, url: str) -> str:
    host = text[1:-1] if text.startswith("[") and text.endswith("]") else text
    if not host:
        raise UrlError(f"{url!r}: missing host")
    try:
        ipaddress.ip_address(host)
    except ValueError:
        if not all(part and (part.isalnum() or "-" in part) for part in host.split(".")):
            raise UrlError(f"{url!r}: {host!r} is neither an IP address nor a host name") from None
    return host


def parse_url(url: str) -> Endpoint:
    """Parse *url* into an :class:`Endpoint`; anything ambiguous is a :class:`UrlError`."""
    if not isinstance(url, str) or not url.strip():
        raise UrlError("empty connection URL; expected e.g. udpin:0.0.0.0:14540")
    text = url.strip()
    scheme, sep, rest = text.partition(":")
    if not sep:
        raise UrlError(f"{url!r}: expected SCHEME:HOST:PORT with SCHEME one of {', '.join(SCHEMES)}")
    scheme = scheme.lower()
    if rest.startswith("//"):
        rest = rest[2:]
    if scheme == "udp":
        raise UrlError(f"{url!r}: 'udp' does not say the direction; use udpin:HOST:PORT (listen) or "
                       "udpout:HOST:PORT (send)")
    scheme = _ALIASES.get(scheme, scheme) or scheme
    if scheme not in SCHEMES:
        if scheme.replace(".", "").isdigit() or scheme == "localhost":
            raise UrlError(f"{url!r}: a bare HOST:PORT is ambiguous; write udpin:{text} or udpout:{text}")
        raise UrlError(f"{url!r}: unknown scheme {scheme!r}; expected one of {', '.join(SCHEMES)}")
    if scheme == "mem":
        if not rest or not all(c.isalnum() or c in "-_." for c in rest):
            raise UrlError(f"{url!r}: expected mem:NAME with NAME of letters, digits, '-', '_' or '.'")
        return Endpoint("mem", device=rest)
    if scheme == "serial":
        device, sep2, baud = rest.rpartition(":")
        if not sep2 or not device:
            raise UrlError(f"{url!r}: expected serial:DEVICE:BAUD, e.g. serial:/dev/ttyACM0:921600")
        try:
            b = int(baud)
        except ValueError:
            raise UrlError(f"{url!r}: baud {baud!r} is not a number") from None
        if b <= 0:
            raise UrlError(f"{url!r}: baud must be positive")
        return Endpoint("serial", device=device, baud=b)
    host, sep2, port = rest.rpartition(":")
    if not sep2:
        raise UrlError(f"{url!r}: expected {scheme}:HOST:PORT")
    return Endpoint(scheme, host=_host(host, url), port=_port(port, url))  # type: ignore[arg-type]
