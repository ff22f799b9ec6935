//! The wire encodings as Zenoh's `Encoding`: [`ZenohCodec`] gives every
//! [`WireMessage`] its `Encoding` and a decoder taking the one a sample arrived with;
//! [`Decoder`] holds a type's `Encoding`, built once, for the subscriptions on the loop (a
//! comparison per sample, no allocation); [`TapItemEncoding`] reads a tap item's encoding.

use std::marker::PhantomData;

use protocol::codec::{DecodeError, Format, WireMessage};
use protocol::TapItem;
use zenoh::bytes::Encoding;

/// The Zenoh `Encoding` of a wire format and schema: `<mime>;<schema>`.
pub fn zenoh_encoding(format: Format, schema: String) -> Encoding {
    match format {
        Format::Postcard => Encoding::APPLICATION_OCTET_STREAM.with_schema(schema),
        Format::Json => Encoding::APPLICATION_JSON.with_schema(schema),
    }
}

/// A wire message over Zenoh: its `Encoding`, and decoding with the one a sample carried.
pub trait ZenohCodec: WireMessage {
    /// The Zenoh encoding of this type (built on each call; see [`Decoder`] for the loop).
    fn encoding() -> Encoding {
        zenoh_encoding(Self::FORMAT, Self::schema())
    }

    /// Decodes `bytes` received with `encoding`, refusing a wrong type or version, an
    /// oversized payload, malformed bytes and trailing garbage.
    fn decode(encoding: &Encoding, bytes: &[u8]) -> Result<Self, DecodeError> {
        Decoder::<Self>::new().decode(encoding, bytes)
    }
}

impl<T: WireMessage> ZenohCodec for T {}

/// The decoder of one message type, holding its `Encoding` so that checking a sample's is
/// one comparison.
#[derive(Debug, Clone)]
pub struct Decoder<T> {
    encoding: Encoding,
    _type: PhantomData<fn() -> T>,
}

impl<T: WireMessage> Default for Decoder<T> {
    fn default() -> Self {
        Self::new()
    }
}

impl<T: WireMessage> Decoder<T> {
    /// The decoder of `T`.
    pub fn new() -> Self {
        Self {
            encoding: T::encoding(),
            _type: PhantomData,
        }
    }

    /// `T`'s encoding.
    pub fn encoding(&self) -> &Encoding {
        &self.encoding
    }

    /// Decodes `bytes` received with `encoding`, as [`ZenohCodec::decode`].
    pub fn decode(&self, encoding: &Encoding, bytes: &[u8]) -> Result<T, DecodeError> {
        if *encoding != self.encoding {
            return Err(DecodeError::wrong_encoding(&self.encoding, encoding));
        }
        T::decode_payload(bytes)
    }
}

/// A tap item's encoding as Zenoh's type.
pub trait TapItemEncoding {
    /// The item's encoding, parsed as Zenoh parses a printed `Encoding`.
    fn zenoh_encoding(&self) -> Encoding;
}

impl TapItemEncoding for TapItem {
    fn zenoh_encoding(&self) -> Encoding {
        Encoding::from(self.encoding.as_str())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use protocol::{CmdMsg, StateBatchMsg, StateMsg, TapMsg};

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
    fn zenoh_encoding_prints_as_the_wire_encoding_and_refuses_others() {
        assert_eq!(
            StateMsg::encoding().to_string(),
            "application/octet-stream;ppc.State/v2"
        );
        assert_eq!(
            StateMsg::encoding().to_string(),
            StateMsg::wire_encoding().to_string()
        );
        let bytes = state().encode();
        let back = StateMsg::decode(&StateMsg::encoding(), &bytes).unwrap();
        assert_eq!(back, state());
        let e = StateMsg::decode(&CmdMsg::encoding(), &bytes).unwrap_err();
        assert!(matches!(e, DecodeError::WrongEncoding { .. }));
        let v1 = Encoding::APPLICATION_OCTET_STREAM.with_schema("ppc.State/v1");
        assert_eq!(
            StateMsg::decode(&v1, &bytes),
            Err(DecodeError::WrongEncoding {
                expected: "application/octet-stream;ppc.State/v2".into(),
                got: "application/octet-stream;ppc.State/v1".into(),
            })
        );
        let d = Decoder::<StateMsg>::new();
        assert_eq!(d.encoding(), &StateMsg::encoding());
        assert_eq!(d.decode(&StateMsg::encoding(), &bytes).unwrap(), state());
        assert!(matches!(
            d.decode(&StateMsg::encoding(), &bytes[..bytes.len() - 3]),
            Err(DecodeError::Malformed(_))
        ));
        assert_eq!(
            d.decode(&v1, &bytes).unwrap_err(),
            StateMsg::decode(&v1, &bytes).unwrap_err()
        );
    }

    #[test]
    fn tap_items_keep_their_zenoh_encoding() {
        let encs = [
            StateMsg::encoding(),
            CmdMsg::encoding(),
            StateBatchMsg::encoding(),
        ];
        let m = TapMsg {
            node: "plant-1".into(),
            items: encs
                .iter()
                .enumerate()
                .map(|(i, e)| TapItem {
                    key: format!("ppc/f/robot/r{i}/state"),
                    encoding: e.to_string(),
                    bytes: vec![i as u8; 3 + i],
                })
                .collect(),
        };
        let back = TapMsg::decode(&TapMsg::encoding(), &m.encode()).unwrap();
        assert_eq!(back, m);
        for (item, e) in back.items.iter().zip(&encs) {
            assert_eq!(&item.zenoh_encoding(), e, "{}", item.encoding);
        }
        assert!(TapMsg::decode(&StateMsg::encoding(), &m.encode()).is_err());
    }
}
