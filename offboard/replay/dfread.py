"""Reading ArduPilot DataFlash logs (``.bin``, text ``.log``) with pymavlink's DFReader, guarded.

pymavlink's :mod:`pymavlink.DFReader` does all the parsing. What it does on damaged input (pymavlink
2.4.x, found by the tests and the fuzzing in ``tests/test_dataflash.py``, ``tests/test_fuzz.py``) and
how each case is guarded here:

* Its compiled indexer (``dfindexer``) stops at the first FMT whose Length is below 3 — the rest of
  the log vanishes from the index — and in pymavlink's current source calls ``exit()`` there and at
  a header whose type has no FMT yet (the whole process ends). The pure-Python indexer is always
  used instead (``init_arrays``: 0.3 s for 12.8 MB, the same on every pymavlink build).
* Its indexer stops without an error at a header whose type is unknown (one line on stderr: a
  corrupt byte pair A3 95, a cut of a log) and raises on a malformed FMT / FMTU (an unsupported
  format character, a redefinition); without its index the constructor fails or the messages after
  the stop are lost to ``recv_match``. The log is then read message by message from the start
  (DFReader's own resynchronization over bad bytes), slower but complete.
* It prints a line per bad byte, recurses once per consecutive message it gives up on, and (text
  logs) raises on bytes that are not UTF-8 or numbers that do not parse. Its prints are counted,
  never shown (:class:`_Sink`); its recursion becomes a loop; a message or line that raises is
  skipped and counted (:meth:`_Guarded._parse_next`).

Damage, the rule of the tlog / ULog readers: bytes between messages that DFReader skipped (the file
size minus the bytes of the messages its index found), refused FMTs, unparsable messages or lines
are **problems** (exit code 2); a partial message at the very end — how a log ends whose logger was
not stopped cleanly (the bundled ArduCopter SITL log ends 2 bytes into a header), indistinguishable
from a cut copy — is a **warning** (exit code 0, 2 with ``--strict``). Everything readable is used.
"""

from __future__ import annotations

import bisect
import collections
import contextlib
import io
import re
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pymavlink import DFReader as _df

from offboard.recording.reader import LogError

#: A binary DataFlash log starts with an FMT message: header A3 95, type 0x80.
BINARY_MAGIC = b"\xa3\x95\x80"
TEXT_MAGIC = b"FMT,"
MAX_LISTED = 8
FMT_TYPE = 0x80


def looks_like_text_log(head: bytes) -> bool:
    """A text DataFlash log (``mavlogdump``, Mission Planner) starts with its ``FMT, ...`` lines."""
    return head.lstrip(b"\xef\xbb\xbf \t\r\n").startswith(TEXT_MAGIC)


class _Sink(io.TextIOBase):
    """Where DFReader's prints go while it reads: counted by kind (digits folded), a few kept."""

    def __init__(self) -> None:
        self.kinds: collections.Counter[str] = collections.Counter()
        self.examples: dict[str, str] = {}
        self._buf = ""

    def writable(self) -> bool:
        return True

    def write(self, s: str) -> int:
        if "\n" not in s:
            self._buf += s  # print() writes the text, then its end
            return len(s)
        *lines, self._buf = (self._buf + s).split("\n")
        for line in lines:
            self._line(line.strip())
        return len(s)

    def _line(self, line: str) -> None:
        if line.startswith("bad header"):  # one per bad byte: the hot path
            self.kinds["bad header"] += 1
        elif line:
            kind = re.sub(r"0x[0-9a-fA-F]+|\d+", "N", line)[:60]
            self.kinds[kind] += 1
            self.examples.setdefault(kind, line[:160])


class _SkipMessage(Exception):
    """Raised in place of DFReader's recursive call to get past a message it could not use."""


class _CheckedFormats(dict):  # type: ignore[type-arg]
    """DFReader's format table, refusing the FMTs that would make it loop or misread (module docstring)."""

    def __init__(self, owner: _Guarded, initial: dict[Any, Any], binary: bool) -> None:
        super().__init__(initial)
        self.owner = owner
        self.binary = binary

    def _refusal(self, key: Any, fmt: Any) -> str | None:
        old = self.get(key)
        what = f"FMT for type {key} ({fmt.name!r}, format {fmt.format!r}, length {fmt.len})"
        if self.binary:
            size = struct.calcsize(fmt.msg_struct) + 3
            if fmt.len != size:
                return f"{what}: its format is {size} bytes long"
        if fmt.columns and len(fmt.columns) != len(fmt.msg_fmts):
            return f"{what}: {len(fmt.columns)} column names for {len(fmt.msg_fmts)} fields"
        if old is not None and (old.name, old.format, old.len) != (fmt.name, fmt.format, fmt.len):
            return f"{what}: redefines {old.name!r} (format {old.format!r})"
        return None

    def __setitem__(self, key: Any, fmt: Any) -> None:
        why = self._refusal(key, fmt)
        if why is None:
            super().__setitem__(key, fmt)
        elif why not in self.owner.refused:  # the indexer and the reader both meet the same FMT
            self.owner.refused.append(why)


class _Guarded:
    """The guards around DFReader (module docstring); mixed in before DFReader_binary / _text."""

    binary = True
    offset: int
    data_len: int
    data_map: Any
    formats: Any
    offsets: Any  # DFReader's index: offsets per type id (binary) / name (text)
    counts: Any
    id_to_name: Any

    def _guard_init(self) -> None:
        self.refused: list[str] = []  # the FMTs refused, described
        self.unparsable = 0  # messages / lines DFReader raised on
        self.unparsable_examples: list[str] = []
        self.gave_up = 0  # messages / lines DFReader skipped by recursing (unknown type, too few columns...)
        self.index_error: str | None = None
        self.parsed = 0
        self.parsed_bytes = 0
        self._depth = 0

    def reset_counters(self) -> None:
        self.unparsable = self.gave_up = self.parsed = self.parsed_bytes = 0
        self.unparsable_examples = []

    # -- indexing -----------------------------------------------------------------------------
    def init_arrays_fast(self, progress_callback: Any = None) -> None:
        self.init_arrays(progress_callback)  # never the compiled indexer: it exit()s on bad input

    def init_arrays(self, progress_callback: Any = None) -> None:
        self.formats = _CheckedFormats(self, self.formats, self.binary)
        try:
            super().init_arrays(progress_callback)  # type: ignore[misc]
        except Exception as exc:
            self.index_error = f"{type(exc).__name__}: {exc}"
            if not hasattr(self, "offsets"):
                self.offsets = [[] for _ in range(256)] if self.binary else {}
                self.counts = [0] * 256 if self.binary else {}
                self._count = 0
            self.offset = 0

    def init_clock(self) -> None:
        try:
            super().init_clock()  # type: ignore[misc]
        except Exception:  # a field that does not parse (text logs): TimeUS is used, not this clock
            self.clock = _df.DFReaderClock_usec()
            self._rewind(keep_messages=True)  # type: ignore[attr-defined]

    # -- parsing ------------------------------------------------------------------------------
    def _parse_next(self) -> Any:
        if self._depth:
            raise _SkipMessage  # DFReader recursing to get past a message: unwound into the loop below
        self._depth = 1
        try:
            while True:
                start = self.offset
                try:
                    m = super()._parse_next()  # type: ignore[misc]
                except _SkipMessage:
                    self.gave_up += 1
                    if self.offset <= start:
                        self._past(start)
                    continue
                except Exception as exc:
                    self.unparsable += 1
                    if len(self.unparsable_examples) < MAX_LISTED:
                        self.unparsable_examples.append(f"byte {start}: {type(exc).__name__}: {exc}"[:160])
                    if self.offset <= start or isinstance(exc, UnicodeDecodeError):
                        self._past(start)
                    continue
                if m is not None:
                    self.parsed += 1
                    if self.binary:
                        self.parsed_bytes += m.fmt.len
                return m
        finally:
            self._depth = 0

    def _past(self, start: int) -> None:
        """Move past what could not be read at *start*: a byte (binary), the line (text)."""
        if self.binary:
            self.offset = start + 1
            return
        nl = self.data_map.find(b"\n", self.offset if self.offset > start else start)
        self.offset = self.data_len + 1 if nl < 0 else nl + 1


class _BinaryReader(_Guarded, _df.DFReader_binary):
    binary = True

    def __init__(self, filename: str) -> None:
        self._guard_init()
        super().__init__(filename)

    def indexed(self) -> tuple[int, int, int]:
        """(messages, their bytes, end of the last one) as DFReader's index found them; the end may
        lie beyond the file (a partial message at the end)."""
        n = size = end = 0
        for t in range(256):
            c = self.counts[t]
            fmt = self.formats.get(t)
            if c and fmt is not None:
                n += c
                size += c * fmt.len
                end = max(end, self.offsets[t][c - 1] + fmt.len)
        return n, size, end


class _TextReader(_Guarded, _df.DFReader_text):
    binary = False

    def __init__(self, filename: str) -> None:
        self._guard_init()
        super().__init__(filename)


@dataclass
class DataflashLog:
    """A DataFlash log opened by :func:`open_dataflash`; :meth:`read` the messages wanted, then the
    damage is in ``problems`` / ``warnings`` (module docstring)."""

    path: Path
    encoding: str  # "binary" | "text"
    size_bytes: int
    reader: Any = None
    sink: _Sink = field(default_factory=_Sink)
    #: The messages read, in file order.
    messages: list[Any] = field(default_factory=list)
    #: Messages per type in the whole file (known on opening when the index is complete, else after
    #: :meth:`read`).
    counts: collections.Counter[str] = field(default_factory=collections.Counter)
    problems: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    #: pymavlink's MAV_TYPE for the vehicle (from VER / the firmware MSG), for mode names.
    mav_type: int = 0
    #: DFReader's GPS-based time of TimeUS = 0 (s since the Unix epoch), when it found one.
    time_base_unix_s: float | None = None
    #: "index" (DFReader's index, fast) or "message by message" (after damage; text logs).
    read_by: str = "index"

    @property
    def damaged(self) -> bool:
        return bool(self.problems or self.warnings)

    def __enter__(self) -> DataflashLog:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        if self.reader is not None:
            with contextlib.suppress(Exception):
                self.reader.close()
            self.reader = None

    def read(self, types: frozenset[str] | set[str], *, sample: frozenset[str] | set[str] = frozenset(),
             at: frozenset[str] | set[str] = frozenset()) -> list[Any]:
        """Read every message of *types* in file order; of the *sample* types only the first one after
        each message of the *at* types (a high-rate stream wanted only where the state is: DFReader
        parses ~100 000 messages/s) — all of them when the log has to be read message by message."""
        r = self.reader
        with contextlib.redirect_stdout(self.sink), contextlib.redirect_stderr(self.sink):
            r.rewind()
            r.reset_counters()
            try:
                if self.read_by == "index":
                    self.messages = _read_indexed(r, set(types), set(sample), set(at))
                else:
                    self.messages = []
                    _read_all(r, set(types) | set(sample), self.messages, self.counts)
            except Exception as exc:  # a guard missed: keep what was read, say where it stopped
                self.problems.append(f"DFReader stopped at byte {r.offset}: {type(exc).__name__}: {exc}; "
                                     f"the {len(self.messages)} messages before it were used")
            _account(r, self, self.sink, self.read_by == "index")
            self.mav_type = int(getattr(r, "mav_type", 0) or 0)
        return self.messages


def _open(path: Path, text: bool) -> _Guarded:
    try:
        return (_TextReader if text else _BinaryReader)(str(path))
    except Exception as exc:
        raise LogError(f"{path}: pymavlink's DFReader cannot read it: {type(exc).__name__}: {exc}") from None


def open_dataflash(path: str | Path) -> DataflashLog:
    """Open a DataFlash log (binary or text, by content) with the guarded DFReader; a file that cannot
    be opened at all is a :class:`LogError`. Close it (or use it as a context manager)."""
    p = Path(path)
    try:
        size = p.stat().st_size
        with open(p, "rb") as fh:
            head = fh.read(64)
    except OSError as exc:
        raise LogError(f"{p}: cannot read: {exc.strerror or exc}") from None
    if size == 0:
        raise LogError(f"{p}: empty file")
    text = not head.startswith(BINARY_MAGIC)
    if text and not looks_like_text_log(head):
        raise LogError(f"{p}: not a DataFlash log (a binary one starts with an FMT message, A3 95 80; a text one "
                       "with an 'FMT,' line)")
    log = DataflashLog(p, "text" if text else "binary", size)
    with contextlib.redirect_stdout(log.sink), contextlib.redirect_stderr(log.sink):
        r = _open(p, text)
    log.reader = r
    complete = isinstance(r, _BinaryReader) and r.index_error is None and size - r.indexed()[2] < 3
    if complete:
        for t in range(256):
            if r.counts[t]:
                log.counts[r.id_to_name.get(t, f"type {t}")] += r.counts[t]
    else:
        log.read_by = "message by message"
    clock = getattr(r, "clock", None)
    base = getattr(clock, "timebase", 0) if isinstance(clock, _df.DFReaderClock_usec) else 0
    log.time_base_unix_s = float(base) if base and base > 1e9 else None
    return log


def _read_indexed(reader: Any, types: set[str], sample: set[str], at: set[str]) -> list[Any]:
    """Each wanted type from its own list of offsets in DFReader's index (no merging of types per
    message as ``recv_match`` does: 3× faster), then all in file order."""
    found: list[tuple[int, Any]] = []
    anchors: list[int] = []
    for name in types | at:
        tid = reader.name_to_id.get(name)
        if tid is None or not reader.counts[tid]:
            continue
        for ofs in reader.offsets[tid][:reader.counts[tid]]:
            reader.offset = ofs
            m = reader.recv_msg()
            if m is not None and m.fmt.name == name:
                found.append((ofs, m))
                if name in at:
                    anchors.append(ofs)
    anchors.sort()
    for name in sample:
        tid = reader.name_to_id.get(name)
        if tid is None or not reader.counts[tid]:
            continue
        offs = reader.offsets[tid][:reader.counts[tid]]
        taken = -1
        for a in anchors:
            j = bisect.bisect_right(offs, a)
            if j < len(offs) and j != taken:
                taken = j
                reader.offset = offs[j]
                m = reader.recv_msg()
                if m is not None and m.fmt.name == name:
                    found.append((offs[j], m))
    found.sort(key=lambda om: om[0])
    return [m for _, m in found]


def _read_all(reader: Any, types: set[str], out: list[Any], counts: collections.Counter[str]) -> None:
    while True:
        m = reader.recv_msg()
        if m is None:
            return
        name = m.get_type()
        counts[name] += 1
        if name in types:
            out.append(m)


def _account(reader: Any, log: DataflashLog, sink: _Sink, complete: bool) -> None:
    """The damage (module docstring) into ``log.problems`` / ``log.warnings``."""
    size = log.size_bytes
    if reader.index_error:
        log.problems.append(f"DFReader's index failed ({reader.index_error}): the log was read message by "
                            "message instead")
    if isinstance(reader, _BinaryReader):
        if complete:
            _, covered, end = reader.indexed()
            partial, stray = max(0, end - size), size - end if 0 <= size - end < 3 else 0
        else:
            covered, partial, stray = reader.parsed_bytes, 0, 0
            if not reader.index_error:
                log.problems.append(f"DFReader's index stopped at byte {reader.indexed()[2]} of {size} (a header "
                                    "with an unknown message type): the log was read message by message instead")
        skipped = size + partial - covered - stray
        if not complete and skipped > 0:
            # Message by message, a partial message at the end is among the bytes not read: say so.
            log.problems.append(f"{skipped} bytes are not in any complete message (corrupt or cut) and were "
                                "skipped; every complete message was used")
        elif skipped > 0:
            log.problems.append(f"{skipped} bytes between messages skipped (corrupt: bad bytes or unknown message "
                                "types); every complete message was used")
        if partial:
            length = reader.formats[_last_type(reader)].len
            log.warnings.append(f"partial message at the end ({length - partial} of {length} bytes): truncated — "
                                "the logger stopped mid-write or the file was cut; every complete message before "
                                "it was used")
        elif stray:
            log.warnings.append(f"{stray} stray bytes at the end (a partial message header): truncated — the "
                                "logger stopped mid-write or the file was cut; every complete message was used")
    else:
        if reader.data_len and reader.data_map[reader.data_len - 1:reader.data_len] != b"\n":
            # DFReader never parses a last line without its newline (it returns None there).
            log.warnings.append("the last line has no end (truncated — the logger stopped mid-write or the file "
                                "was cut): it was not used; every complete line before it was")
        if reader.gave_up:
            log.problems.append(f"{reader.gave_up} lines skipped by DFReader (unknown message type or too few "
                                "columns: corrupt)")
    if reader.unparsable:
        log.problems.append(f"{reader.unparsable} messages DFReader could not parse (corrupt), skipped; first: "
                            + "; ".join(reader.unparsable_examples[:3]))
    if isinstance(reader, _BinaryReader) and reader.gave_up:
        log.problems.append(f"{reader.gave_up} messages DFReader gave up on (corrupt), skipped")
    if reader.refused:
        log.problems.append(f"{len(reader.refused)} FMT messages refused (corrupt): " + "; ".join(
            reader.refused[:3]) + " — messages of such a type are skipped")
    accounted = ("bad header", "Skipped N bad bytes", "unknown msg type", "out of data")
    for kind, count in sink.kinds.items():
        if not kind.startswith(accounted):
            log.problems.append(f"DFReader: {sink.examples[kind]}" + (f" ({count} times)" if count > 1 else ""))


def _last_type(reader: _BinaryReader) -> int:
    best, best_ofs = FMT_TYPE, -1
    for t in range(256):
        c = reader.counts[t]
        if c and t in reader.formats and reader.offsets[t][c - 1] > best_ofs:
            best, best_ofs = t, reader.offsets[t][c - 1]
    return best
