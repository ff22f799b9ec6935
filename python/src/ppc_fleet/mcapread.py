"""Reading one MCAP file leniently, as the Rust reader (``coordinator::record::reader``) does.

The file is read front to back with ``mcap.stream_reader.StreamReader`` — in file order, not
log-time order — rather than with ``mcap.reader.make_reader``: its seeking reader needs the
footer and summary a killed recorder never wrote (``get_summary`` raises ``McapError`` on
such a file). Reading stops at the first record that does not read whole (a chunk cut
short), so a truncated file yields everything up to its last complete chunk and says why it
stopped.
"""

from __future__ import annotations

import io
import struct
from dataclasses import dataclass, field
from pathlib import Path

from mcap.exceptions import EndOfFile, McapError
from mcap.records import Channel, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

try:  # the mcap package decompresses zstd chunks with zstandard
    from zstandard import ZstdError
except ImportError:  # pragma: no cover - mcap depends on it
    ZstdError = McapError  # type: ignore[misc,assignment]

MAGIC = b"\x89MCAP0\r\n"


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


class _Whole:
    """A file whose ``read(n)`` returns n bytes or raises ``EndOfFile``: the mcap stream
    reader takes a short read for a whole record otherwise (and fails later, obscurely)."""

    def __init__(self, f: io.BufferedReader) -> None:
        self._f = f

    def read(self, n: int = -1) -> bytes:
        data = self._f.read(n)
        if n > 0 and len(data) < n:
            raise EndOfFile(f"{n} bytes wanted, {len(data)} left")
        return data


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
    """Reads ``path`` leniently: every metadata record and message up to the first record
    that does not read whole; raises ``FileNotFoundError``/``RecordingError`` naming the
    file when it is missing or not MCAP."""
    _check_magic(path)
    out = RawFile(path=path)
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    footer = summary = False
    with path.open("rb") as f:
        try:
            for r in StreamReader(_Whole(f)).records:
                if isinstance(r, Schema):
                    schemas[r.id] = r
                elif isinstance(r, Channel):
                    channels[r.id] = r
                elif isinstance(r, Metadata):
                    out.metadata[r.name] = dict(r.metadata)
                elif isinstance(r, Message):
                    out.messages.append(_message(path, r, channels, schemas))
                elif isinstance(r, Footer):
                    footer, summary = True, r.summary_start != 0
        except (McapError, struct.error, ValueError, ZstdError) as e:
            if not footer:  # past the footer only the end magic is left (the Rust reader
                # ignores it too)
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
