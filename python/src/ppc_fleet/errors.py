"""Why a payload was refused: the exception classes of the wire codec.

Every message names what is wrong and where: the schema (``ppc.<Type>/v<N>``), the field
(``states[1].x[0]``) and the byte offset, as the Rust decoder refuses the same payloads
(``protocol::codec::DecodeError``).
"""


class DecodeError(ValueError):
    """A payload that is not a message of the expected type (base of the three below)."""


class WrongEncoding(DecodeError):
    """The payload's encoding is another type, another schema version or another format."""

    def __init__(self, expected: str, got: str) -> None:
        super().__init__(f"encoding {got!r}, expected {expected!r}")
        self.expected = expected
        self.got = got


class TooLarge(DecodeError):
    """The payload exceeds ``MAX_PAYLOAD`` (1 MiB), the limit of every decoder."""

    def __init__(self, schema: str, length: int, limit: int) -> None:
        super().__init__(f"{schema}: payload of {length} bytes exceeds the limit of {limit}")
        self.length = length


class Malformed(DecodeError):
    """Truncated, trailing garbage, or an invalid value (varint, bool, option, enum, UTF-8)."""

    def __init__(self, schema: str, field: str, offset: int, what: str) -> None:
        where = f" field {field}" if field else ""
        super().__init__(f"{schema}:{where} at byte {offset}: {what}")
        self.schema = schema
        self.field = field
        self.offset = offset


class EncodeError(ValueError):
    """A value that the wire layout cannot carry (a negative or too large u64, a wrong type)."""
