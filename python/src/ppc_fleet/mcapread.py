"""Reading one MCAP file, leniently, as the Rust reader (``coordinator::record::reader``) does.

A whole file (footer and summary written) is read with the ``mcap`` package's own reader
(``mcap.reader.make_reader``, messages in file order). A file a killed recorder left, or one
cut short, is read by the lenient walker below, front to back, record by record, in file
order, with the record types of the ``mcap`` package (``mcap.records``), because the seeking
reader needs the footer and summary a killed
recorder never wrote (``get_summary`` raises ``McapError`` on such a file), and its stream
reader (``mcap.stream_reader.StreamReader``) drops a chunk cut short whole. The Rust reader
decompresses a chunk as a stream and yields every record that came out whole, so a file cut
short yields everything up to its last complete record, here too: a torn chunk's data is
decompressed as far as it goes (zstd and lz4 frames are decoded block by block) and its
whole records kept. Reading stops at the first record that does not read, and says why.
"""

from __future__ import annotations

import io
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

from mcap.data_stream import ReadDataStream
from mcap.exceptions import EndOfFile, McapError
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, Footer, McapRecord, Message, Metadata, Schema

try:  # the mcap package decompresses zstd chunks with zstandard, lz4 chunks with lz4
    import zstandard
except ImportError:  # pragma: no cover - mcap depends on it
    zstandard = None  # type: ignore[assignment]
try:
    import lz4.frame as lz4frame
except ImportError:  # pragma: no cover
    lz4frame = None  # type: ignore[assignment]

MAGIC = b"\x89MCAP0\r\n"
# what a corrupt chunk's decompression raises
_CODEC_ERRORS: tuple[type[Exception], ...] = (
    (zstandard.ZstdError,) if zstandard is not None else ()
) + ((RuntimeError,) if lz4frame is not None else ())


class RecordingError(ValueError):
    """A recording that cannot be read at all (missing, not MCAP), naming the file."""


@dataclass
class RawMessage:
    """One message as recorded: its channel's topic, schema name and encoding, times, data."""

    topic: str
    schema_name: str
    message_encoding: str
    log_time: int
    publish_time: int
    data: bytes


@dataclass
class RawFile:
    """One file as read: metadata records by name, messages in file order, and why reading
    stopped early (``None`` for a whole file)."""

    path: Path
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    messages: list[RawMessage] = field(default_factory=list)
    truncated: str | None = None


def _parse(op: int, body: bytes) -> McapRecord | None:
    """The record of opcode ``op`` with ``body`` (the types this reader keeps), else None."""
    stream = ReadDataStream(io.BytesIO(body))
    if op == Opcode.SCHEMA:
        return Schema.read(stream)
    if op == Opcode.CHANNEL:
        return Channel.read(stream)
    if op == Opcode.MESSAGE:
        return Message.read(stream, len(body))
    if op == Opcode.METADATA:
        return Metadata.read(stream)
    if op == Opcode.FOOTER:
        return Footer.read(stream)
    return None


def _decompress(chunk: Chunk) -> bytes:
    """The chunk's records, decompressed as a stream: as far as they go in a torn chunk."""
    if chunk.compression == "":
        return chunk.data
    if chunk.compression == "zstd" and zstandard is not None:
        return zstandard.ZstdDecompressor().decompressobj().decompress(chunk.data)
    if chunk.compression == "lz4" and lz4frame is not None:
        return lz4frame.LZ4FrameDecompressor().decompress(chunk.data)
    raise McapError(f"chunk compression {chunk.compression!r} is not supported")


def _split(data: bytes, whole: bool) -> Iterator[tuple[int, bytes]]:
    """(opcode, body) of each record in ``data``; a record cut short raises ``EndOfFile``
    (after the whole ones before it)."""
    pos = 0
    while pos < len(data):
        if len(data) - pos < 9:
            raise EndOfFile(f"a record header cut short after {pos} bytes")
        op, length = struct.unpack_from("<BQ", data, pos)
        if len(data) - pos - 9 < length:
            where = "a chunk's" if whole else "a torn chunk's"
            raise EndOfFile(f"{where} record of {length} bytes cut short")
        yield op, data[pos + 9 : pos + 9 + length]
        pos += 9 + length


def _records(f: io.BufferedReader) -> Iterator[McapRecord]:
    """Every record after the magic, chunks' records in place, up to the footer; a record
    cut short (a torn chunk: after its whole records) raises ``EndOfFile``."""
    while True:
        head = f.read(9)
        if len(head) < 9:
            raise EndOfFile("the file ends without a footer")
        op, length = struct.unpack("<BQ", head)
        body = f.read(length)
        whole = len(body) == length
        if op == Opcode.CHUNK:
            chunk = Chunk.read(ReadDataStream(io.BytesIO(body)))
            for inner_op, inner in _split(_decompress(chunk), whole):
                r = _parse(inner_op, inner)
                if r is not None:
                    yield r
        elif whole:
            r = _parse(op, body)
            if r is not None:
                yield r
        if not whole:
            raise EndOfFile(f"a record of {length} bytes cut short after {len(body)}")
        if op == Opcode.FOOTER:
            return  # the end magic after it is not read (the Rust reader ignores it too)


def _check_magic(path: Path) -> None:
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such recording")
    if path.is_dir():
        raise RecordingError(f"{path}: a folder without run.mcap, not a recording")
    with path.open("rb") as f:
        head = f.read(len(MAGIC))
    if head != MAGIC:
        raise RecordingError(f"{path}: not an MCAP file (it does not start with the MCAP magic)")


def read_file(path: Path) -> RawFile:
    """Reads ``path``: with the ``mcap`` reader when the file is whole, else leniently (every
    metadata record and message up to the first record that does not read whole); raises
    ``FileNotFoundError``/``RecordingError`` naming the file when it is missing or not MCAP."""
    _check_magic(path)
    whole = _read_whole(path)
    return whole if whole is not None else _read_lenient(path)


def _read_whole(path: Path) -> RawFile | None:
    """``path`` read by ``mcap.reader``'s seeking reader, or ``None`` when the file has no
    footer and summary (a file left by a killed recorder, or cut short)."""
    out = RawFile(path=path)
    with path.open("rb") as f:
        reader = make_reader(f)
        try:
            summary = reader.get_summary()
        except (McapError, struct.error, ValueError, EndOfFile):
            return None
        if summary is None:
            return None
        out.metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        for schema, channel, m in reader.iter_messages(log_time_order=False):
            out.messages.append(
                RawMessage(
                    topic=channel.topic,
                    schema_name=schema.name if schema is not None else "",
                    message_encoding=channel.message_encoding,
                    log_time=m.log_time,
                    publish_time=m.publish_time,
                    data=m.data,
                )
            )
    return out


def _read_lenient(path: Path) -> RawFile:
    """``path`` read record by record, up to the first record that does not read whole."""
    out = RawFile(path=path)
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    summary = False
    with path.open("rb") as f:
        f.read(len(MAGIC))
        try:
            for r in _records(f):
                if isinstance(r, Schema):
                    schemas[r.id] = r
                elif isinstance(r, Channel):
                    channels[r.id] = r
                elif isinstance(r, Metadata):
                    out.metadata[r.name] = dict(r.metadata)
                elif isinstance(r, Message):
                    out.messages.append(_message(path, r, channels, schemas))
                elif isinstance(r, Footer):
                    summary = r.summary_start != 0
        except (McapError, struct.error, ValueError) + _CODEC_ERRORS as e:
            out.truncated = f"{type(e).__name__}: {e}" if str(e) else type(e).__name__
    if out.truncated is None and not summary:
        out.truncated = "no summary section (the recorder did not finish)"
    return out


def _message(
    path: Path, r: Message, channels: dict[int, Channel], schemas: dict[int, Schema]
) -> RawMessage:
    ch = channels.get(r.channel_id)
    if ch is None:
        raise McapError(f"{path}: message on channel {r.channel_id}, which no record declared")
    schema = schemas.get(ch.schema_id)
    return RawMessage(
        topic=ch.topic,
        schema_name=schema.name if schema is not None else "",
        message_encoding=ch.message_encoding,
        log_time=r.log_time,
        publish_time=r.publish_time,
        data=r.data,
    )
