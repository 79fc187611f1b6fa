"""MAVLink 2 message signing for a :class:`~offboard.mavlink.codec.MavCodec` (pymavlink does the crypto).

The 32-byte secret key comes from a file (32 raw bytes, or 64 hex characters plus optional
whitespace) or from an environment variable holding 64 hex characters. It is never taken from the
command line and never logged: errors name the *source* (file path or variable name), never the key.

Per the MAVLink signing spec (https://mavlink.io/en/guide/message_signing.html):

- every outgoing frame is signed (incompat flag 0x01, 13-byte signature: link id, 48-bit timestamp,
  6-byte SHA-256 digest); the timestamp counts 10 µs units since 2015-01-01 00:00 UTC, starts at
  the wall clock, never goes back (pymavlink increments it per packet and raises it to the newest
  valid timestamp received);
- incoming frames with a bad signature, a replayed or too-old timestamp are always dropped once a
  key is configured;
- with ``require`` set, unsigned frames are dropped too, except RADIO_STATUS (the spec lets radios
  inject it unsigned). **HEARTBEAT is not accepted unsigned** (the spec allows it, but a spoofed
  HEARTBEAT could change which autopilot / mode the daemon believes it talks to, so we choose not
  to); without ``require``, unsigned frames are accepted (a mixed link) but badly signed ones are not.

Dropped frames are counted in ``MavCodec.stats.bad_reasons`` as ``"unsigned"`` or ``"bad signature"``
(pymavlink itself reports both as ``"Invalid signature"``; the codec tells them apart by the frame's
signed flag).
"""

from __future__ import annotations

import argparse
import binascii
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from offboard.conf import ConfigError, bounds
from offboard.mavlink.codec import MavCodec

#: 2015-01-01T00:00:00Z as a Unix time, s (the MAVLink signing epoch).
SIGNING_EPOCH_UNIX_S = 1420070400
#: Messages accepted unsigned even when signing is required (RADIO_STATUS, id 109).
ALLOWED_UNSIGNED_IDS = frozenset({109})
KEY_LEN = 32


class SigningError(ConfigError):
    """A key that cannot be loaded; the message names where it came from, never the key."""


@dataclass(frozen=True, slots=True)
class SigningConfig:
    #: File holding the key (32 raw bytes or 64 hex characters); null: not from a file.
    key_file: str | None = None
    #: NAME of an environment variable holding the key as 64 hex characters; null: not from the environment.
    key_env: str | None = None
    #: The link id put in outgoing signatures (0-255).
    link_id: int = field(default=0, metadata=bounds(ge=0, le=255))
    #: Drop unsigned frames (except RADIO_STATUS).
    require: bool = False

    def __post_init__(self) -> None:
        if self.key_file is not None and self.key_env is not None:
            raise ValueError("signing: give key_file or key_env, not both")
        if self.require and not self.enabled:
            raise ValueError("signing: require needs a key (key_file or key_env)")

    @property
    def enabled(self) -> bool:
        return self.key_file is not None or self.key_env is not None

    def __repr__(self) -> str:  # names of sources only; the key is never held here
        return (f"SigningConfig(key_file={self.key_file!r}, key_env={self.key_env!r}, "
                f"link_id={self.link_id}, require={self.require})")


def _from_hex(text: str, source: str) -> bytes:
    text = "".join(text.split())
    if len(text) != 2 * KEY_LEN:
        raise SigningError(f"{source}: expected a {KEY_LEN}-byte key as {2 * KEY_LEN} hex characters, "
                           f"got {len(text)} characters")
    try:
        return binascii.unhexlify(text)
    except (binascii.Error, ValueError):
        raise SigningError(f"{source}: the key is not valid hex") from None


def load_key(cfg: SigningConfig) -> bytes:
    """The 32-byte secret named by *cfg*; :class:`SigningError` (naming the source only) otherwise."""
    if cfg.key_file is not None:
        source = f"signing key file {cfg.key_file}"
        try:
            data = Path(cfg.key_file).read_bytes()
        except OSError as exc:
            raise SigningError(f"{source}: cannot read: {exc.strerror or type(exc).__name__}") from None
        if len(data) == KEY_LEN:
            return data
        try:
            text = data.decode("ascii")
        except UnicodeDecodeError:
            raise SigningError(f"{source}: expected {KEY_LEN} raw bytes or {2 * KEY_LEN} hex characters, "
                               f"got {len(data)} bytes") from None
        return _from_hex(text, source)
    if cfg.key_env is not None:
        source = f"signing key environment variable {cfg.key_env}"
        value = os.environ.get(cfg.key_env)
        if value is None:
            raise SigningError(f"{source}: not set")
        return _from_hex(value, source)
    raise SigningError("signing: no key source (key_file or key_env)")


def signing_timestamp(now_unix_s: float | None = None) -> int:
    """The MAVLink signing timestamp for *now_unix_s* (default: the wall clock): 10 µs since 2015-01-01."""
    t = time.time() if now_unix_s is None else now_unix_s
    return max(0, int((t - SIGNING_EPOCH_UNIX_S) * 100_000))


def configure_signing(codec: MavCodec, key: bytes, link_id: int = 0, require: bool = False) -> None:
    """Sign everything *codec* sends with *key* and check what it receives (see the module docstring)."""
    if len(key) != KEY_LEN:
        raise SigningError(f"signing: the key must be {KEY_LEN} bytes, got {len(key)}")
    if not 0 <= link_id <= 255:
        raise SigningError(f"signing: link_id must be 0-255, got {link_id}")
    s = codec.mav.signing
    s.secret_key = bytes(key)
    s.link_id = link_id
    s.timestamp = max(int(s.timestamp or 0), signing_timestamp())  # never backwards
    s.sign_outgoing = True

    def allow_unsigned(mav: object, msg_id: int) -> bool:
        # pymavlink also calls this for a *badly signed* frame: never let one of those through.
        if codec.current_frame_signed:
            return False
        return (not require) or msg_id in ALLOWED_UNSIGNED_IDS

    s.allow_unsigned_callback = allow_unsigned
    codec.signing_required = require
    _guard_stream_timestamps(codec.mav)


def _guard_stream_timestamps(mav: Any) -> None:
    """pymavlink 2.4.50's ``check_signature`` records a stream's timestamp *before* comparing the
    digest, so one forged frame with a future timestamp would make every genuine frame of that
    (link id, sysid, compid) stream look like a replay. Undo the update when the signature fails."""
    if getattr(mav, "_offboard_ts_guard", False):
        return
    check = mav.check_signature

    def checked(msgbuf: bytearray, src_system: int, src_component: int) -> bool:
        streams = mav.signing.stream_timestamps
        key = (msgbuf[-13], src_system, src_component) if len(msgbuf) >= 13 else None
        had, before = key in streams, streams.get(key)
        ok = bool(check(msgbuf, src_system, src_component))
        if not ok and key is not None:
            if had:
                streams[key] = before
            else:
                streams.pop(key, None)
        return ok

    mav.check_signature = checked
    mav._offboard_ts_guard = True


def apply_signing(codec: MavCodec, cfg: SigningConfig | None) -> bool:
    """Configure *codec* from *cfg* when it names a key; True if signing is on."""
    if cfg is None or not cfg.enabled:
        return False
    configure_signing(codec, load_key(cfg), cfg.link_id, cfg.require)
    return True


def add_signing_args(p: argparse.ArgumentParser) -> None:
    """``--signing-key-file FILE | --signing-key-env NAME [--require-signing]`` (never the key itself)."""
    g = p.add_mutually_exclusive_group()
    g.add_argument("--signing-key-file", metavar="FILE",
                   help="MAVLink 2 signing: file holding the 32-byte key (raw, or 64 hex characters)")
    g.add_argument("--signing-key-env", metavar="NAME",
                   help="MAVLink 2 signing: environment variable holding the key as 64 hex characters")
    p.add_argument("--require-signing", action="store_true",
                   help="drop unsigned and badly signed frames (RADIO_STATUS excepted); needs a key")


def signing_overrides(args: argparse.Namespace) -> dict[str, Any]:
    """The ``signing`` section set by :func:`add_signing_args`' flags (empty if none was given)."""
    out: dict[str, Any] = {}
    if args.signing_key_file is not None:
        out.update(key_file=args.signing_key_file, key_env=None)
    elif args.signing_key_env is not None:
        out.update(key_env=args.signing_key_env, key_file=None)
    if args.require_signing:
        out["require"] = True
    return out
