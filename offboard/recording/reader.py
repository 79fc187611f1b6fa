"""Reading MCAP recordings, in write order, tolerating a truncated or damaged file.

The reader streams records from the start of the file and does not depend on the summary section, so a
recording cut short by a crash (no summary, a partial last chunk) reads up to its last complete
chunk. When the file does have a summary (it was closed), its Schema and Channel records are read
first, so the messages of a channel whose defining chunk is damaged are still read from the chunks
after it. Each record is read whole by its length before it is parsed, so damage inside a record
costs that record only: a chunk whose CRC or decompression fails is skipped and reported, and
reading goes on with the next record. A damaged length field ends the reading there. Everything
that went wrong is in :attr:`McapRecording.problems`; :attr:`McapRecording.truncated` says the file
did not end with a footer.

Messages come in file order, which for this project's recordings is the order of the recorder's
calls (see :mod:`offboard.recording.writer`), i.e. the order a replay must follow.
"""

from __future__ import annotations

import collections
import io
import json
import os
import struct
import zlib
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any, NamedTuple

from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import (
    Attachment,
    AttachmentIndex,
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Message,
    MessageIndex,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)

try:
    import orjson
except ImportError:  # pragma: no cover
    orjson = None
try:
    import zstandard
except ImportError:  # pragma: no cover - mcap depends on it
    zstandard = None
try:
    import lz4.frame as lz4_frame
except ImportError:  # pragma: no cover
    lz4_frame = None

MCAP_MAGIC = b"\x89MCAP0\r\n"
_READERS: dict[int, Any] = {
    Opcode.ATTACHMENT: Attachment, Opcode.ATTACHMENT_INDEX: AttachmentIndex, Opcode.CHANNEL: Channel,
    Opcode.CHUNK: Chunk, Opcode.CHUNK_INDEX: ChunkIndex, Opcode.DATA_END: DataEnd, Opcode.FOOTER: Footer,
    Opcode.HEADER: Header, Opcode.MESSAGE_INDEX: MessageIndex, Opcode.METADATA: Metadata,
    Opcode.METADATA_INDEX: MetadataIndex, Opcode.SCHEMA: Schema, Opcode.STATISTICS: Statistics,
    Opcode.SUMMARY_OFFSET: SummaryOffset,
}


class LogError(ValueError):
    """A log that cannot be used (or only partly): the message says why, for the user."""


class RecordedMessage(NamedTuple):
    topic: str
    log_time_ns: int
    publish_time_ns: int
    sequence: int
    #: The decoded JSON message (None for a channel that is not JSON-encoded, or not decoded).
    data: Any
    #: The message bytes as stored.
    raw: bytes = b""


class ChannelInfo(NamedTuple):
    topic: str
    message_encoding: str
    schema_name: str
    schema_encoding: str
    schema: bytes


#: Index and summary records: the streaming reader never needs them (they are skipped unparsed).
_SKIPPED = frozenset((Opcode.MESSAGE_INDEX, Opcode.CHUNK_INDEX, Opcode.STATISTICS, Opcode.SUMMARY_OFFSET,
                      Opcode.METADATA_INDEX, Opcode.ATTACHMENT_INDEX))
_MSG_HEAD = struct.Struct("<HIQQ")
_REC_HEAD = struct.Struct("<BQ")


class RawMessage(NamedTuple):
    channel_id: int
    sequence: int
    log_time: int
    publish_time: int
    data: bytes


def _chunk_data(chunk: Chunk) -> bytes:
    if chunk.compression == "zstd":
        if zstandard is None:
            raise ValueError("zstd compression but the zstandard module is missing")
        data = zstandard.ZstdDecompressor().decompress(chunk.data, max_output_size=chunk.uncompressed_size)
    elif chunk.compression == "lz4":
        if lz4_frame is None:
            raise ValueError("lz4 compression but the lz4 module is missing")
        data = lz4_frame.decompress(chunk.data)
    elif chunk.compression == "":
        data = chunk.data
    else:
        raise ValueError(f"unsupported chunk compression {chunk.compression!r}")
    if len(data) != chunk.uncompressed_size:
        raise ValueError(f"chunk decompressed to {len(data)} bytes, expected {chunk.uncompressed_size}")
    if chunk.uncompressed_crc and zlib.crc32(data) != chunk.uncompressed_crc:
        raise ValueError("chunk CRC mismatch")
    return bytes(data)


def _chunk_records(data: bytes, keep: Any) -> list[Any]:
    """The records of one (decompressed, CRC-checked) chunk; messages whose channel *keep* rejects
    are skipped without being parsed."""
    out: list[Any] = []
    i, n = 0, len(data)
    unpack_rec, unpack_msg = _REC_HEAD.unpack_from, _MSG_HEAD.unpack_from
    while i < n:
        if i + 9 > n:
            raise ValueError("partial record at the end of a chunk")
        op, ln = unpack_rec(data, i)
        start, end = i + 9, i + 9 + ln
        if end > n:
            raise ValueError("record runs past the end of its chunk")
        if op == Opcode.MESSAGE:
            cid, seq, log, pub = unpack_msg(data, start)
            if keep(cid):
                out.append(RawMessage(cid, seq, log, pub, data[start + 22:end]))
        elif op in (Opcode.SCHEMA, Opcode.CHANNEL):
            out.append(_parse(op, data[start:end]))
        i = end
    return out


def _parse(opcode: int, body: bytes) -> Any:
    stream = ReadDataStream(io.BytesIO(body))
    if opcode == Opcode.MESSAGE:
        return Message.read(stream, len(body))
    cls = _READERS.get(opcode)
    return cls.read(stream) if cls is not None else None


class McapRecording:
    """One MCAP file. Cheap to create; :meth:`messages` streams the file (again) on each call."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        try:
            size = os.path.getsize(self.path)
        except OSError as exc:
            raise LogError(f"{self.path}: cannot read: {exc.strerror or exc}") from None
        if size == 0:
            raise LogError(f"{self.path}: empty file")
        with open(self.path, "rb") as fh:
            if fh.read(8) != MCAP_MAGIC:
                raise LogError(f"{self.path}: not an MCAP file (bad magic)")
        self.size = size
        self.truncated = False
        self.problems: list[str] = []
        self.header: Header | None = None
        self.metadata: dict[str, dict[str, str]] = {}
        self.attachments: dict[str, bytes] = {}
        self.channels: dict[int, ChannelInfo] = {}
        self._schemas: dict[int, Schema] = {}
        self.counts: collections.Counter[str] = collections.Counter()
        self._header_read = False
        self._summary_read = False

    # -- records ----------------------------------------------------------------------------------
    def _records(self, emit_chunks: bool = False, keep: Any = None, report: bool = True) -> Iterator[Any]:
        """Records in file order (messages inside chunks as :class:`RawMessage`, only those whose
        channel id *keep* accepts); problems are collected (a full pass, *report*: in
        :attr:`problems` and :attr:`truncated`), never raised."""
        keep = keep or (lambda cid: True)
        problems: list[str] = []
        if report:
            self.problems = problems
            self.truncated = False

        def problem(text: str, trunc: bool = False) -> None:
            problems.append(text)
            if trunc and report:
                self.truncated = True

        footer = False
        with open(self.path, "rb") as fh:
            fh.read(8)
            offset = 8
            while True:
                head = fh.read(9)
                if len(head) < 9:
                    if head or not footer:
                        problem(f"file ends at byte {offset + len(head)} without a footer (truncated)",
                                trunc=True)
                    break
                opcode = head[0]
                length = int.from_bytes(head[1:], "little")
                if length > self.size - offset - 9:
                    problem(f"record at byte {offset} (opcode {opcode:#x}) claims {length} bytes, "
                                  f"past the end of the file (truncated or damaged)", trunc=True)
                    break
                start, offset = offset, offset + 9 + length
                if opcode in _SKIPPED:
                    fh.seek(length, os.SEEK_CUR)
                    continue
                body = fh.read(length)
                try:
                    record = _parse(opcode, body)
                except Exception as exc:
                    problem(f"record at byte {start} (opcode {opcode:#x}) unreadable: {type(exc).__name__}")
                    continue
                if record is None:
                    continue
                if isinstance(record, Chunk) and not emit_chunks:
                    try:
                        inner = _chunk_records(_chunk_data(record), keep)
                    except Exception as exc:
                        problem(f"chunk at byte {start} skipped: {type(exc).__name__}: {exc}"[:200])
                        continue
                    yield from inner
                    continue
                if isinstance(record, Footer):
                    footer = True
                    tail = fh.read(8)
                    if tail != MCAP_MAGIC:
                        problem("footer not followed by the closing magic (truncated)", trunc=True)
                    break
                yield record

    def _problem(self, text: str, truncated: bool = False) -> None:
        self.problems.append(text)
        if truncated:
            self.truncated = True

    def _note(self, record: Any) -> None:
        if isinstance(record, Schema):
            self._schemas[record.id] = record
        elif isinstance(record, Channel):
            sc = self._schemas.get(record.schema_id)
            self.channels[record.id] = ChannelInfo(record.topic, record.message_encoding,
                                                   sc.name if sc else "", sc.encoding if sc else "",
                                                   sc.data if sc else b"")
        elif isinstance(record, Metadata):
            self.metadata[record.name] = dict(record.metadata)
        elif isinstance(record, Attachment):
            self.attachments[record.name] = bytes(record.data)
        elif isinstance(record, Header):
            self.header = record

    def _summary_channels(self) -> None:
        """Schemas and channels from the summary section of a closed file (the ``mcap`` library's
        seeking reader finds it through the footer); a file without one, or a damaged one, just
        leaves it unused (streaming still works)."""
        if self._summary_read:
            return
        self._summary_read = True
        try:
            with open(self.path, "rb") as fh:
                summary = make_reader(fh).get_summary()
        except Exception:  # no footer (truncated), a damaged summary: the streaming pass is the truth
            return
        if summary is None:
            return
        for sid, sc in summary.schemas.items():
            self._schemas.setdefault(sid, sc)
        for cid, ch in summary.channels.items():
            if cid not in self.channels:
                self._note(ch)

    # -- public -----------------------------------------------------------------------------------
    def read_header(self) -> None:
        """Metadata and attachments written before the first chunk (this project writes them there)."""
        if self._header_read:
            return
        for rec in self._records(emit_chunks=True, report=False):
            if isinstance(rec, Chunk | Message | DataEnd):
                break
            self._note(rec)
        self._header_read = True

    def config(self) -> dict[str, Any] | None:
        """The resolved configuration recorded with the flight (attachment ``config.json``)."""
        self.read_header()
        raw = self.attachments.get("config.json")
        if raw is None and "config" in self.metadata:
            raw = self.metadata["config"].get("json", "").encode()
        if raw is None:
            return None
        try:
            data = json.loads(raw)
        except ValueError:
            self._problem("config.json attachment is not valid JSON")
            return None
        return data if isinstance(data, dict) else None

    def messages(self, topics: Iterable[str] | None = None,
                 decode: Iterable[str] | None = None) -> Iterator[RecordedMessage]:
        """Messages (of *topics*, or all) in file order, JSON-decoded (only those of *decode*, if
        given; the others have ``data=None``); damage is skipped and noted in :attr:`problems`."""
        wanted = set(topics) if topics is not None else None
        to_decode = set(decode) if decode is not None else None
        self.counts.clear()
        loads = orjson.loads if orjson is not None else json.loads
        keep_cache: dict[int, bool] = {}
        self._summary_channels()

        def keep(cid: int) -> bool:
            k = keep_cache.get(cid)
            if k is None:
                ch = self.channels.get(cid)
                if ch is None:
                    return True  # reported below
                k = keep_cache[cid] = wanted is None or ch.topic in wanted
            return k

        # Per channel id, what the checks below decide for each of its messages: (topic, JSON-decode?),
        # or None for a channel not wanted. Cleared whenever a record other than a message is noted
        # (a Channel record may define or redefine one).
        seen: dict[int, tuple[str, bool] | None] = {}
        counts = self.counts
        for rec in self._records(keep=keep if wanted is not None else None):
            if type(rec) is RawMessage or isinstance(rec, Message):
                cid = rec.channel_id
                how = seen.get(cid)
                if how is None:
                    if cid in seen:
                        continue  # a channel not wanted
                    ch = self.channels.get(cid)
                    if ch is None:
                        self._problem(f"message on unknown channel {cid}")
                        continue
                    how = seen[cid] = None if wanted is not None and ch.topic not in wanted else \
                        (ch.topic, ch.message_encoding == "json" and (to_decode is None or ch.topic in to_decode))
                    if how is None:
                        continue
                topic, as_json = how
                counts[topic] += 1
                data = None
                if as_json:
                    try:
                        data = loads(rec.data)
                    except ValueError:  # orjson.JSONDecodeError is a ValueError too
                        self._problem(f"{topic}: a message is not valid JSON")
                        continue
                yield RecordedMessage(topic, rec.log_time, rec.publish_time, rec.sequence, data, rec.data)
            else:
                self._note(rec)
                seen.clear()

    def schema_of(self, topic: str) -> dict[str, Any] | None:
        for ch in self.channels.values():
            if ch.topic == topic and ch.schema_encoding == "jsonschema":
                return json.loads(ch.schema)
        return None

    def summary_line(self) -> str:
        return "; ".join(self.problems[:3]) + (f" (+{len(self.problems) - 3} more)" if len(self.problems) > 3 else "")
