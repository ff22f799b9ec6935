//! Batch mode's messages split back into per-robot ones, so the trackers, the recorder and
//! the analysis see the same per-robot channels in either mode.

use protocol::{
    CmdBatchMsg, CmdMsg, DecodeError, FleetKeys, StateBatchMsg, StateMsg, TelemetryBatchMsg,
    TelemetryMsg, WireMessage,
};
use zenoh::bytes::Encoding;

/// One per-robot message: its key, encoding and payload.
#[derive(Debug, Clone)]
pub struct Item {
    /// `ppc/<fleet>/robot/<id>/<leaf>`.
    pub key: String,
    /// The per-robot message's encoding.
    pub encoding: Encoding,
    /// Its payload.
    pub bytes: Vec<u8>,
}

/// The per-robot messages inside the batch received on `key`, or `None` when `key` is not a
/// batch key.
pub fn split(
    keys: &FleetKeys,
    key: &str,
    encoding: &Encoding,
    bytes: &[u8],
) -> Option<Result<Vec<Item>, DecodeError>> {
    let leaf = keys.parse_batch(key)?;
    fn items<T: WireMessage>(
        keys: &FleetKeys,
        leaf: &str,
        msgs: Vec<T>,
        robot: impl Fn(&T) -> String,
    ) -> Vec<Item> {
        msgs.into_iter()
            .map(|m| Item {
                key: match leaf {
                    "state" => keys.state(&robot(&m)),
                    "cmd" => keys.cmd(&robot(&m)),
                    _ => keys.telemetry(&robot(&m)),
                },
                encoding: T::encoding(),
                bytes: m.encode(),
            })
            .collect()
    }
    Some(match leaf {
        "state" => StateBatchMsg::decode(encoding, bytes)
            .map(|b| items::<StateMsg>(keys, leaf, b.states, |m| m.robot.clone())),
        "cmd" => CmdBatchMsg::decode(encoding, bytes)
            .map(|b| items::<CmdMsg>(keys, leaf, b.cmds, |m| m.robot.clone())),
        "telemetry" => TelemetryBatchMsg::decode(encoding, bytes)
            .map(|b| items::<TelemetryMsg>(keys, leaf, b.items, |m| m.robot.clone())),
        _ => return None,
    })
}
