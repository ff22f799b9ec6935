//! A recorded JSON message back to what a live fleet puts on Zenoh: the message type's
//! encoding (`application/octet-stream;ppc.State/v2`, …) and its payload in the type's wire
//! format (postcard, or JSON for events), through the protocol's own codec.

use node_runtime::ZenohCodec;
use protocol::{
    CmdBatchMsg, CmdMsg, EventMsg, RefSampleMsg, RunMsg, StateBatchMsg, StateMsg,
    TelemetryBatchMsg, TelemetryMsg, WireMessage,
};
use serde::de::DeserializeOwned;
use zenoh::bytes::Encoding;

use crate::record::schema::Kind;

/// A message ready to put: its Zenoh encoding and payload.
#[derive(Debug, Clone, PartialEq)]
pub struct Wire {
    /// The type's encoding, as a live node puts it.
    pub encoding: Encoding,
    /// The payload in the type's wire format.
    pub bytes: Vec<u8>,
}

fn wire<T: WireMessage + DeserializeOwned>(json: &[u8]) -> Result<Wire, serde_json::Error> {
    let m: T = serde_json::from_slice(json)?;
    Ok(Wire {
        encoding: T::encoding(),
        bytes: m.encode(),
    })
}

/// Re-encodes the recorded JSON `json` of a message of type `kind`.
pub fn to_wire(kind: Kind, json: &[u8]) -> Result<Wire, serde_json::Error> {
    match kind {
        Kind::State => wire::<StateMsg>(json),
        Kind::Cmd => wire::<CmdMsg>(json),
        Kind::Telemetry => wire::<TelemetryMsg>(json),
        Kind::RefSample => wire::<RefSampleMsg>(json),
        Kind::Event => wire::<EventMsg>(json),
        Kind::Run => wire::<RunMsg>(json),
        Kind::StateBatch => wire::<StateBatchMsg>(json),
        Kind::CmdBatch => wire::<CmdBatchMsg>(json),
        Kind::TelemetryBatch => wire::<TelemetryBatchMsg>(json),
    }
}

/// The run marker a recorded `run` message holds, if it decodes.
pub fn run_marker(json: &[u8]) -> Option<RunMsg> {
    serde_json::from_slice(json).ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// What the recorder wrote (wire → JSON) comes back as the same wire bytes.
    #[test]
    fn recorded_json_re_encodes_to_the_original_wire_bytes() {
        let s = StateMsg {
            robot: "a".into(),
            run_id: 9,
            seq: 3,
            t: 0.003,
            x: vec![0.1, -1.0 / 3.0],
            v: vec![f64::MIN_POSITIVE, 2.5],
            d: vec![0.0],
            u_applied: vec![1e-300],
            deadline_misses: 1,
            clamps: 0,
            rtt_ns: 42,
            late_rtt_ns: 0,
            tick_late_ns: 7,
        };
        let run = RunMsg::Start {
            run_id: 9,
            mode: protocol::Mode::Lockstep,
            t0_unix_ns: 1,
            ticks: 10,
        };
        let cases = [
            (Kind::State, StateMsg::encoding(), s.encode()),
            (Kind::Run, RunMsg::encoding(), run.encode()),
            (
                Kind::StateBatch,
                StateBatchMsg::encoding(),
                StateBatchMsg {
                    node: "plant-1".into(),
                    states: vec![s.clone(), s],
                }
                .encode(),
            ),
        ];
        for (kind, enc, bytes) in cases {
            let (_, json) = kind.to_json(&enc, &bytes).expect("decodes");
            let w = to_wire(kind, &json).expect("re-encodes");
            assert_eq!(w.encoding, enc, "{kind:?}");
            assert_eq!(w.bytes, bytes, "{kind:?}: bit-exact");
        }
        assert!(to_wire(Kind::Cmd, b"{\"robot\":1}").is_err());
        assert_eq!(run_marker(&serde_json::to_vec(&run).unwrap()), Some(run));
    }
}
