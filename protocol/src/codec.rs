//! Encoding and decoding of wire messages, with the [`WireEncoding`] that names the type and
//! schema version: `application/octet-stream;ppc.<Type>/v<N>` for postcard messages and
//! `application/json;ppc.<Type>/v<N>` for JSON ones. A receiver refuses any payload whose
//! encoding is not exactly the one it expects, and counts it. (The node runtime maps a
//! [`WireEncoding`] to Zenoh's `Encoding`, which carries it on every put.)

use std::fmt;
use std::sync::atomic::{AtomicU64, Ordering};

use serde::de::DeserializeOwned;
use serde::Serialize;

/// The byte format of a message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// postcard (compact binary).
    Postcard,
    /// JSON (UTF-8).
    Json,
}

impl Format {
    /// The MIME type of the format, the part of the encoding before the schema.
    pub const fn mime(self) -> &'static str {
        match self {
            Format::Postcard => "application/octet-stream",
            Format::Json => "application/json",
        }
    }
}

/// The encoding of a message type: its byte format and schema (`ppc.<Type>/v<N>`), printed
/// `<mime>;<schema>` as Zenoh prints its `Encoding`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct WireEncoding {
    /// The byte format.
    pub format: Format,
    /// The schema, `ppc.<Type>/v<N>`.
    pub schema: String,
}

impl fmt::Display for WireEncoding {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{};{}", self.format.mime(), self.schema)
    }
}

/// The largest payload any decoder accepts (1 MiB).
pub const MAX_PAYLOAD: usize = 1 << 20;

/// A message type of the fleet protocol.
pub trait WireMessage: Serialize + DeserializeOwned {
    /// Type name in the encoding schema.
    const TYPE: &'static str;
    /// Schema version; bumped on any layout change.
    const VERSION: u32;
    /// Byte format.
    const FORMAT: Format;

    /// The schema string, `ppc.<Type>/v<N>`.
    fn schema() -> String {
        format!("ppc.{}/v{}", Self::TYPE, Self::VERSION)
    }

    /// The encoding of this type.
    fn wire_encoding() -> WireEncoding {
        WireEncoding {
            format: Self::FORMAT,
            schema: Self::schema(),
        }
    }

    /// Serialises the message.
    fn encode(&self) -> Vec<u8> {
        match Self::FORMAT {
            // Serialising plain structs of numbers, strings and vectors cannot fail.
            Format::Postcard => postcard::to_allocvec(self).unwrap_or_default(),
            Format::Json => serde_json::to_vec(self).unwrap_or_default(),
        }
    }

    /// Decodes `bytes` received with `encoding`, refusing a wrong type or version, an
    /// oversized payload, malformed bytes and trailing garbage.
    fn decode_wire(encoding: &WireEncoding, bytes: &[u8]) -> Result<Self, DecodeError> {
        let expected = Self::wire_encoding();
        if *encoding != expected {
            return Err(DecodeError::wrong_encoding(&expected, encoding));
        }
        Self::decode_payload(bytes)
    }

    /// Decodes `bytes` whose encoding the caller has already checked is this type's,
    /// refusing an oversized payload, malformed bytes and trailing garbage.
    fn decode_payload(bytes: &[u8]) -> Result<Self, DecodeError> {
        if bytes.len() > MAX_PAYLOAD {
            return Err(DecodeError::TooLarge { len: bytes.len() });
        }
        match Self::FORMAT {
            Format::Postcard => {
                let (msg, rest) = postcard::take_from_bytes::<Self>(bytes)
                    .map_err(|e| DecodeError::Malformed(e.to_string()))?;
                if !rest.is_empty() {
                    return Err(DecodeError::Malformed(format!(
                        "{} trailing bytes",
                        rest.len()
                    )));
                }
                Ok(msg)
            }
            Format::Json => {
                serde_json::from_slice(bytes).map_err(|e| DecodeError::Malformed(e.to_string()))
            }
        }
    }
}

/// Why a payload was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DecodeError {
    /// Another type or schema version.
    #[error("encoding {got:?}, expected {expected:?}")]
    WrongEncoding {
        /// What this receiver understands.
        expected: String,
        /// What arrived.
        got: String,
    },
    /// Larger than [`MAX_PAYLOAD`].
    #[error("payload of {len} bytes exceeds the limit")]
    TooLarge {
        /// Its length.
        len: usize,
    },
    /// Not a valid message of the type.
    #[error("malformed payload: {0}")]
    Malformed(String),
}

impl DecodeError {
    /// A payload of encoding `got` where `expected` was expected, both as Zenoh prints them.
    pub fn wrong_encoding(expected: &impl fmt::Display, got: &impl fmt::Display) -> Self {
        DecodeError::WrongEncoding {
            expected: expected.to_string(),
            got: got.to_string(),
        }
    }
}

/// Counts refused payloads per receiver and logs the first of each kind (then every 10 000th),
/// so a misconfigured publisher is reported without flooding the log.
#[derive(Debug, Default)]
pub struct RejectCounter {
    wrong_encoding: AtomicU64,
    malformed: AtomicU64,
    out_of_window: AtomicU64,
}

impl RejectCounter {
    /// Records a refusal on `key`.
    pub fn record(&self, key: &str, err: &DecodeError) {
        let c = match err {
            DecodeError::WrongEncoding { .. } => &self.wrong_encoding,
            _ => &self.malformed,
        };
        let n = c.fetch_add(1, Ordering::Relaxed);
        if n == 0 || (n + 1).is_multiple_of(10_000) {
            tracing::warn!(key, count = n + 1, "refused payload: {err}");
        }
    }

    /// Records a well-formed message on `key` refused for its sequence number: `seq` lies
    /// outside what the receiver accepts now (`window`, e.g. `≤ 41 (the newest state
    /// published)`). A forged far-future number is refused so, instead of blocking the
    /// real stream until it is passed.
    pub fn record_out_of_window(&self, key: &str, seq: u64, window: &dyn fmt::Display) {
        let n = self.out_of_window.fetch_add(1, Ordering::Relaxed);
        if n == 0 || (n + 1).is_multiple_of(10_000) {
            tracing::warn!(
                key,
                count = n + 1,
                "refused sequence number {seq}: accepting {window}"
            );
        }
    }

    /// Well-formed messages refused for a sequence number outside the receiver's window.
    pub fn out_of_window(&self) -> u64 {
        self.out_of_window.load(Ordering::Relaxed)
    }

    /// Payloads refused for their encoding.
    pub fn wrong_encoding(&self) -> u64 {
        self.wrong_encoding.load(Ordering::Relaxed)
    }

    /// Payloads refused as malformed, truncated or oversized.
    pub fn malformed(&self) -> u64 {
        self.malformed.load(Ordering::Relaxed)
    }

    /// All refused payloads.
    pub fn total(&self) -> u64 {
        self.wrong_encoding() + self.malformed() + self.out_of_window()
    }

    /// Logs the totals once, at shutdown, when anything was refused.
    pub fn report(&self) {
        if self.total() > 0 {
            tracing::warn!(
                wrong_encoding = self.wrong_encoding(),
                malformed = self.malformed(),
                out_of_window = self.out_of_window(),
                "refused payloads"
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::messages::{CmdMsg, EventMsg, Severity, StateMsg};

    fn state() -> StateMsg {
        StateMsg {
            robot: "scara-1".into(),
            run_id: 7,
            seq: 42,
            t: 0.042,
            x: vec![0.1, -0.2],
            v: vec![1.5, f64::MIN_POSITIVE],
            d: vec![0.0, 2.0],
            u_applied: vec![1.0, -1.0],
            deadline_misses: 0,
            clamps: 3,
            rtt_ns: 51_000,
            late_rtt_ns: 0,
            tick_late_ns: 0,
        }
    }

    #[test]
    fn round_trip_is_bit_exact() {
        let s = state();
        let back = StateMsg::decode_wire(&StateMsg::wire_encoding(), &s.encode()).unwrap();
        assert_eq!(back, s);
        assert_eq!(back.v[1].to_bits(), f64::MIN_POSITIVE.to_bits());
    }

    #[test]
    fn postcard_layout_is_as_documented() {
        let c = CmdMsg {
            robot: "a".into(),
            run_id: 1,
            seq: 300,
            t: 0.5,
            u: vec![1.0],
        };
        let b = c.encode();
        // "a": len 1 + 'a'; run_id 1; seq 300 = varint ac 02; t = 0.5 LE; u: len 1 + 1.0 LE
        let mut expect = vec![1, b'a', 1, 0xac, 0x02];
        expect.extend_from_slice(&0.5f64.to_le_bytes());
        expect.push(1);
        expect.extend_from_slice(&1.0f64.to_le_bytes());
        assert_eq!(b, expect);
    }

    #[test]
    fn refuses_wrong_type_version_truncation_and_garbage() {
        let bytes = state().encode();
        let e = StateMsg::decode_wire(&CmdMsg::wire_encoding(), &bytes).unwrap_err();
        assert!(matches!(e, DecodeError::WrongEncoding { .. }));
        let v1 = WireEncoding {
            format: Format::Postcard,
            schema: "ppc.State/v1".into(),
        };
        assert!(matches!(
            StateMsg::decode_wire(&v1, &bytes),
            Err(DecodeError::WrongEncoding { .. })
        ));
        assert!(matches!(
            StateMsg::decode_wire(&StateMsg::wire_encoding(), &bytes[..bytes.len() - 3]),
            Err(DecodeError::Malformed(_))
        ));
        let mut extra = bytes.clone();
        extra.push(0);
        assert!(matches!(
            StateMsg::decode_wire(&StateMsg::wire_encoding(), &extra),
            Err(DecodeError::Malformed(_))
        ));
        let huge = vec![0u8; MAX_PAYLOAD + 1];
        assert!(matches!(
            StateMsg::decode_wire(&StateMsg::wire_encoding(), &huge),
            Err(DecodeError::TooLarge { .. })
        ));
        let ev = EventMsg {
            kind: "x".into(),
            robot: None,
            axis: None,
            severity: Severity::Info,
            t_start: 0.0,
            t_end: None,
            value: None,
            message: String::new(),
        };
        assert!(EventMsg::decode_wire(&EventMsg::wire_encoding(), &ev.encode()).is_ok());
        assert_eq!(
            StateMsg::wire_encoding().to_string(),
            "application/octet-stream;ppc.State/v2"
        );
    }
}
