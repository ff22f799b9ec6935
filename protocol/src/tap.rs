//! The recording tap: how the loop's messages reach the recorder without the recorder
//! subscribing to the loop's keys.
//!
//! A subscriber on a loop key is a second destination for every put on it: Zenoh sends the
//! state to the controller *and* to the coordinator, and the second send costs the loop
//! (measured: a passive third subscriber raises bare Zenoh's pinned round trip p50 from
//! 75–83 µs to 109–144 µs). So the coordinator subscribes to no loop key. Instead each
//! plant-sim sends a copy of every loop message it published or received (its states, the
//! commands that reached it and decoded) and the states and commands of its in-plant laws, gathered every
//! [`TAP_PERIOD_MS`] ms into one [`TapMsg`] on `ppc/<fleet>/tap/<node>`, reliable and below
//! the loop's priority, from a thread off the loop. The recorder writes each item on the
//! channel of its original key, bytes unchanged, as if it had subscribed there.

use serde::{Deserialize, Serialize};

use crate::codec::{Format, WireMessage};

/// How often a plant-sim sends its tap (ms): the delay the recorder and monitor see.
pub const TAP_PERIOD_MS: u64 = 5;

/// Most items in one tap message (more are sent in the next one at once), keeping it well
/// below [`crate::codec::MAX_PAYLOAD`].
pub const TAP_MAX_ITEMS: usize = 2048;

/// Most payload bytes in one tap message (an item would have to be larger than this alone to
/// exceed it; none is, and one that were would not be tapped).
pub const TAP_MAX_BYTES: usize = 512 * 1024;

/// One copied message: its key, its encoding (as Zenoh prints it) and its payload.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct TapItem {
    /// The key expression it was published on.
    pub key: String,
    /// Its Zenoh encoding (`application/octet-stream;ppc.State/v2`, …).
    pub encoding: String,
    /// Its payload, as published.
    pub bytes: Vec<u8>,
}

/// A plant-sim → recorder batch of copied messages, in the order they were published.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct TapMsg {
    /// The plant-sim node (`--node-id`, default `plant-<pid>`).
    pub node: String,
    /// The copies.
    pub items: Vec<TapItem>,
}

impl WireMessage for TapMsg {
    const TYPE: &'static str = "Tap";
    const VERSION: u32 = 1;
    const FORMAT: Format = Format::Postcard;
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{CmdMsg, StateBatchMsg, StateMsg};

    #[test]
    fn items_keep_key_encoding_and_bytes() {
        let encs = [
            StateMsg::wire_encoding(),
            CmdMsg::wire_encoding(),
            StateBatchMsg::wire_encoding(),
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
        let back = TapMsg::decode_wire(&TapMsg::wire_encoding(), &m.encode()).unwrap();
        assert_eq!(back, m);
        for (item, e) in back.items.iter().zip(&encs) {
            assert_eq!(item.encoding, e.to_string());
        }
        assert!(TapMsg::decode_wire(&StateMsg::wire_encoding(), &m.encode()).is_err());
    }
}
