"""The wire codec: ``encode(msg)`` → postcard bytes, ``decode(encoding, payload)`` → the
message, with the encoding checked exactly as the Rust receivers check it.

Every put carries ``application/octet-stream;ppc.<Type>/v<N>`` (postcard) or
``application/json;ppc.<Type>/v<N>`` (JSON, the events); a payload whose encoding is not
the expected one is refused with :class:`WrongEncoding`, one over ``MAX_PAYLOAD`` (1 MiB)
with :class:`TooLarge`, and a truncated one, one with trailing bytes or an invalid value
with :class:`Malformed` (docs/wire.md; ``protocol::codec``).

- :func:`encoding_of`: the encoding string of a message class;
- :func:`encode`: a postcard message's bytes;
- :func:`decode`: a payload by its encoding (any postcard type, or an Event);
- :func:`decode_as`: a payload that must be of one type (``decode_as(State, enc, b)``);
- :func:`decode_event`: a JSON ``ppc.Event/v1``;
- :func:`from_serde`: a message from the serde JSON of its Rust type (the golden fixtures).
"""

from __future__ import annotations

import json
from typing import Any

from . import messages as m
from .errors import EncodeError, Malformed, TooLarge, WrongEncoding
from .postcard import U32_MAX, Reader, Writer

MAX_PAYLOAD = 1 << 20
"""The largest payload any decoder accepts (1 MiB), as ``protocol::codec::MAX_PAYLOAD``."""

OCTET_STREAM = "application/octet-stream"
JSON = "application/json"


def encoding_of(cls: Any) -> str:
    """The Zenoh encoding of a message class or instance, e.g.
    ``application/octet-stream;ppc.RefSample/v1``."""
    mime = JSON if cls.TYPE == "Event" else OCTET_STREAM
    return f"{mime};{m.schema(cls)}"


_BY_ENCODING: dict[str, type] = {encoding_of(c): c for c in m.POSTCARD_TYPES}


def encode(msg: m.Message) -> bytes:
    """The postcard bytes of ``msg`` (the bytes the Rust ``WireMessage::encode`` writes)."""
    w = Writer()
    if isinstance(msg, (m.RunStart, m.RunStop)):
        w.varint(msg.VARIANT, "Run", U32_MAX)
    elif not hasattr(msg, "LAYOUT") or not hasattr(msg, "TYPE"):
        raise EncodeError(f"{type(msg).__name__} is not a postcard wire message")
    _write(w, msg, "")
    return bytes(w.buf)


def _write(w: Writer, msg: Any, prefix: str) -> None:
    for name, kind in msg.LAYOUT:
        f = prefix + name
        v = getattr(msg, name)
        if kind == "str":
            w.string(v, f)
        elif kind == "u64":
            w.varint(v, f)
        elif kind == "f64":
            w.f64(v, f)
        elif kind == "bool":
            w.boolean(v, f)
        elif kind == "f64s":
            w.f64_vec(list(v), f)
        elif kind == "bytes":
            w.raw_bytes(v, f)
        elif kind == "opt_str":
            w.buf.append(0 if v is None else 1)
            if v is not None:
                w.string(v, f)
        elif kind == "strs":
            w.varint(len(v), f)
            for i, s in enumerate(v):
                w.string(s, f"{f}[{i}]")
        elif kind == "map_u64":
            w.varint(len(v), f)
            for k in sorted(v, key=lambda s: s.encode("utf-8")):  # BTreeMap order
                w.string(k, f"{f} key")
                w.varint(v[k], f"{f}[{k!r}]")
        elif kind == "mode":
            if not isinstance(v, m.Mode):
                raise EncodeError(f"{f}: {v!r} is not a Mode")
            w.varint(v.value, f, U32_MAX)
        else:  # a Vec of a message class
            w.varint(len(v), f)
            for i, item in enumerate(v):
                if not isinstance(item, kind):
                    raise EncodeError(f"{f}[{i}]: {type(item).__name__} is not a {kind.__name__}")
                _write(w, item, f"{f}[{i}].")


def _read(r: Reader, cls: type, prefix: str) -> Any:
    values = {}
    for name, kind in cls.LAYOUT:
        r.field = prefix + name
        values[name] = _read_kind(r, kind, prefix + name)
    return cls(**values)


def _read_kind(r: Reader, kind: Any, f: str) -> Any:
    simple = {
        "str": r.string, "u64": r.u64, "f64": r.f64, "bool": r.boolean, "f64s": r.f64_vec,
        "bytes": r.raw_bytes,
    }
    if isinstance(kind, str) and kind in simple:
        return simple[kind]()
    if kind == "opt_str":
        return r.option(r.string)
    if kind == "strs":
        return r.seq(lambda i: _at(r, f"{f}[{i}]", r.string))
    if kind == "map_u64":
        n = r.u64()
        out: dict[str, int] = {}
        for i in range(n):
            k = _at(r, f"{f} key {i}", r.string)
            out[k] = _at(r, f"{f}[{k!r}]", r.u64)
        return out
    if kind == "mode":
        start = r.pos
        idx = r.u32()
        if idx >= len(m.Mode):
            raise r.fail(f"Mode variant {idx} (0 lockstep, 1 realtime)", start)
        return m.Mode(idx)
    return r.seq(lambda i: _read(r, kind, f"{f}[{i}]."))


def _at(r: Reader, f: str, read: Any) -> Any:
    r.field = f
    return read()


def _check_size(schema: str, payload: bytes) -> None:
    if len(payload) > MAX_PAYLOAD:
        raise TooLarge(schema, len(payload), MAX_PAYLOAD)


def decode_as(cls: type, encoding: str, payload: bytes) -> Any:
    """``payload`` received with ``encoding``, which must be exactly ``encoding_of(cls)``
    (``RunStart`` or ``RunStop`` stand for the Run enum: either variant is returned)."""
    expected = encoding_of(cls)
    if str(encoding) != expected:
        raise WrongEncoding(expected, str(encoding))
    if cls is m.Event:
        return decode_event(encoding, payload)
    return _decode_postcard(cls, bytes(payload))


def decode(encoding: str, payload: bytes) -> Any:
    """``payload`` by its ``encoding``: any postcard message type of the fleet, or an Event."""
    enc = str(encoding)
    if enc == encoding_of(m.Event):
        return decode_event(enc, payload)
    cls = _BY_ENCODING.get(enc)
    if cls is None:
        known = ", ".join(sorted(_BY_ENCODING)) + ", " + encoding_of(m.Event)
        raise WrongEncoding(f"one of {known}", enc)
    return _decode_postcard(cls, bytes(payload))


def _decode_postcard(cls: type, payload: bytes) -> Any:
    schema = m.schema(cls)
    _check_size(schema, payload)
    r = Reader(payload, schema)
    if cls in m.RUN_VARIANTS:
        r.field = "variant"
        idx = r.u32()
        if idx >= len(m.RUN_VARIANTS):
            raise r.fail(f"Run variant {idx} (0 Start, 1 Stop)", 0)
        msg = _read(r, m.RUN_VARIANTS[idx], "")
    else:
        msg = _read(r, cls, "")
    r.finish()
    return msg


def decode_event(encoding: str, payload: bytes) -> m.Event:
    """A JSON ``ppc.Event/v1`` received with ``encoding``."""
    expected = encoding_of(m.Event)
    if str(encoding) != expected:
        raise WrongEncoding(expected, str(encoding))
    schema = m.schema(m.Event)
    _check_size(schema, payload)
    try:
        obj = json.loads(bytes(payload).decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise Malformed(schema, "", getattr(e, "pos", getattr(e, "start", 0)), f"not JSON: {e}") from None
    return event_from_json(obj)


def event_from_json(obj: Any) -> m.Event:
    """An Event from its JSON object (as the status answer's ``events`` hold them)."""
    schema = m.schema(m.Event)

    def get(name: str, types: tuple, optional: bool = False) -> Any:
        v = obj.get(name) if isinstance(obj, dict) else None
        if v is None and optional:
            return None
        if isinstance(v, bool) or not isinstance(v, types):
            raise Malformed(schema, name, 0, f"{v!r} is not {' or '.join(t.__name__ for t in types)}")
        return v

    if not isinstance(obj, dict):
        raise Malformed(schema, "", 0, f"{type(obj).__name__} is not a JSON object")
    try:
        severity = m.Severity(get("severity", (str,)))
    except ValueError:
        raise Malformed(schema, "severity", 0, f"{obj['severity']!r} is not info, warning or error") from None
    num = (int, float)
    return m.Event(
        kind=get("kind", (str,)),
        robot=get("robot", (str,), True),
        axis=get("axis", (int,), True),
        severity=severity,
        t_start=float(get("t_start", num)),
        t_end=_opt_float(get("t_end", num, True)),
        value=_opt_float(get("value", num, True)),
        message=get("message", (str,)),
    )


def _opt_float(v: Any) -> float | None:
    return None if v is None else float(v)


def from_serde(type_name: str, value: Any) -> Any:
    """The message of schema type ``type_name`` from the serde JSON of its Rust type (Run
    externally tagged: ``{"Start": {...}}``; ``Vec<u8>`` a list of numbers; Mode by name)."""
    if type_name == "Event":
        return event_from_json(value)
    if type_name == "Run":
        (variant, fields), = value.items()
        cls = {"Start": m.RunStart, "Stop": m.RunStop}[variant]
        return _from_serde(cls, fields)
    cls = next(c for c in m.POSTCARD_TYPES if c.TYPE == type_name)
    return _from_serde(cls, value)


def _from_serde(cls: type, obj: dict) -> Any:
    values = {}
    for name, kind in cls.LAYOUT:
        v = obj[name]
        if kind == "mode":
            v = next(x for x in m.Mode if x.serde_name == v)
        elif kind == "bytes":
            v = bytes(v)
        elif kind == "f64":
            v = float(v)
        elif kind == "f64s":
            v = [float(x) for x in v]
        elif not isinstance(kind, str):
            v = [_from_serde(kind, x) for x in v]
        values[name] = v
    return cls(**values)

