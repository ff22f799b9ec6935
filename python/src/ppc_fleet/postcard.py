"""postcard primitives, as the Rust ``postcard`` 1.x crate writes and reads them.

- ``u64`` and lengths: LEB128 varint, at most 10 bytes, the 10th at most 0x01;
- enum variant index: varint of a ``u32``, at most 5 bytes, the 5th at most 0x0f;
- ``f64``: 8 bytes little-endian (every bit pattern, NaN and -0.0 included);
- ``String``: varint length, then UTF-8; ``Vec<T>``: varint length, then the elements;
- ``Vec<u8>``: varint length, then the raw bytes; ``bool``: one byte, 0 or 1;
- ``Option<T>``: 0, or 1 then T; a map: varint length, then key, value pairs.

:class:`Reader` keeps the offset and the field being read, so that an error names both.
"""

from __future__ import annotations

import struct
from typing import Callable, TypeVar

from .errors import EncodeError, Malformed

T = TypeVar("T")

U64_MAX = (1 << 64) - 1
U32_MAX = (1 << 32) - 1
_F64 = struct.Struct("<d")


class Writer:
    """Appends postcard values to a byte buffer."""

    def __init__(self) -> None:
        self.buf = bytearray()

    def varint(self, n: int, field: str = "", limit: int = U64_MAX) -> None:
        """A LEB128 varint of ``n`` (0 ≤ n ≤ ``limit``)."""
        if isinstance(n, bool) or not isinstance(n, int) or not 0 <= n <= limit:
            raise EncodeError(f"{field}: {n!r} is not an integer in [0, {limit}]")
        while n >= 0x80:
            self.buf.append((n & 0x7F) | 0x80)
            n >>= 7
        self.buf.append(n)

    def f64(self, x: float, field: str = "") -> None:
        """8 bytes little-endian."""
        if isinstance(x, bool) or not isinstance(x, (int, float)):
            raise EncodeError(f"{field}: {x!r} is not a number")
        self.buf += _F64.pack(x)

    def string(self, s: str, field: str = "") -> None:
        """Varint length, then UTF-8."""
        if not isinstance(s, str):
            raise EncodeError(f"{field}: {s!r} is not a str")
        b = s.encode("utf-8")
        self.varint(len(b), field)
        self.buf += b

    def raw_bytes(self, b: bytes, field: str = "") -> None:
        """A ``Vec<u8>``: varint length, then the bytes."""
        if not isinstance(b, (bytes, bytearray, memoryview)):
            raise EncodeError(f"{field}: {type(b).__name__} is not bytes")
        self.varint(len(b), field)
        self.buf += b

    def boolean(self, v: bool, field: str = "") -> None:
        """One byte, 0 or 1."""
        if not isinstance(v, bool):
            raise EncodeError(f"{field}: {v!r} is not a bool")
        self.buf.append(1 if v else 0)

    def f64_vec(self, xs: list[float], field: str = "") -> None:
        """A ``Vec<f64>``: varint length, then the values."""
        self.varint(len(xs), field)
        for i, x in enumerate(xs):
            self.f64(x, f"{field}[{i}]")


class Reader:
    """Reads postcard values from ``data``, refusing truncation and invalid values.

    ``schema`` (``ppc.<Type>/v<N>``) and :attr:`field` go into every error message.
    """

    def __init__(self, data: bytes, schema: str) -> None:
        self.data = memoryview(bytes(data))
        self.pos = 0
        self.schema = schema
        self.field = ""

    def fail(self, what: str, offset: int | None = None) -> Malformed:
        """The error for ``what`` at ``offset`` (default: the current one)."""
        return Malformed(self.schema, self.field, self.pos if offset is None else offset, what)

    def take(self, n: int) -> memoryview:
        """The next ``n`` bytes."""
        left = len(self.data) - self.pos
        if n > left:
            raise self.fail(f"truncated: needs {n} bytes, {left} left")
        out = self.data[self.pos : self.pos + n]
        self.pos += n
        return out

    def _varint(self, max_bytes: int, last_max: int, what: str) -> int:
        start = self.pos
        out = 0
        for i in range(max_bytes):
            if self.pos >= len(self.data):
                raise self.fail(f"truncated {what} varint", start)
            b = self.data[self.pos]
            self.pos += 1
            out |= (b & 0x7F) << (7 * i)
            if b & 0x80 == 0:
                if i == max_bytes - 1 and b > last_max:
                    raise self.fail(f"{what} varint overflows", start)
                return out
        raise self.fail(f"{what} varint longer than {max_bytes} bytes", start)

    def u64(self) -> int:
        """A varint ``u64`` (also every length)."""
        return self._varint(10, 0x01, "u64")

    def u32(self) -> int:
        """A varint ``u32`` (an enum's variant index)."""
        return self._varint(5, 0x0F, "u32")

    def f64(self) -> float:
        """8 bytes little-endian."""
        return _F64.unpack(self.take(8))[0]

    def string(self) -> str:
        """Varint length, then UTF-8."""
        n = self.u64()
        start = self.pos
        raw = self.take(n)
        try:
            return str(raw, "utf-8")
        except UnicodeDecodeError as e:
            raise self.fail(f"invalid UTF-8 ({e.reason})", start + e.start) from None

    def raw_bytes(self) -> bytes:
        """A ``Vec<u8>``."""
        return bytes(self.take(self.u64()))

    def boolean(self) -> bool:
        """One byte, 0 or 1."""
        b = self.take(1)[0]
        if b > 1:
            raise self.fail(f"bool byte {b}, not 0 or 1", self.pos - 1)
        return b == 1

    def option(self, read: Callable[[], T]) -> T | None:
        """0 (None), or 1 then the value."""
        b = self.take(1)[0]
        if b > 1:
            raise self.fail(f"option tag {b}, not 0 or 1", self.pos - 1)
        return read() if b == 1 else None

    def f64_vec(self) -> list[float]:
        """A ``Vec<f64>``."""
        n = self.u64()
        if n * 8 > len(self.data) - self.pos:
            raise self.fail(f"truncated: {n} values need {8 * n} bytes, {len(self.data) - self.pos} left")
        return [self.f64() for _ in range(n)]

    def seq(self, read: Callable[[int], T]) -> list[T]:
        """A ``Vec<T>``: the length, then ``read(i)`` for each element."""
        n = self.u64()
        if n > len(self.data) - self.pos:  # every element takes at least one byte
            raise self.fail(f"truncated: {n} elements, {len(self.data) - self.pos} bytes left")
        return [read(i) for i in range(n)]

    def finish(self) -> None:
        """Refuses trailing bytes."""
        self.field = ""
        if self.pos != len(self.data):
            raise self.fail(f"{len(self.data) - self.pos} trailing bytes")
