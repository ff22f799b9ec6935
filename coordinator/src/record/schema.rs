//! Which message type a key carries, and its JSON Schema (derived from the Rust type with
//! schemars), so MCAP readers of any language can decode the JSON messages with no plugin.

use node_runtime::ZenohCodec;
use protocol::keys::{self, Key, RobotLeaf};
use protocol::{
    CmdBatchMsg, CmdMsg, EventMsg, RefSampleMsg, RunMsg, StateBatchMsg, StateMsg,
    TelemetryBatchMsg, TelemetryMsg, WireMessage,
};
use serde::Serialize;

/// The message types the recorder understands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Kind {
    /// `robot/<id>/state`.
    State,
    /// `robot/<id>/cmd`.
    Cmd,
    /// `robot/<id>/telemetry`.
    Telemetry,
    /// `ref/<name>`.
    RefSample,
    /// `events`.
    Event,
    /// `run`.
    Run,
    /// `batch/<plant>/state` (batch mode; recorded as sent, one MCAP message per batch, and
    /// split back into per-robot messages by the reader).
    StateBatch,
    /// `batch/<plant>/cmd/<controller>`.
    CmdBatch,
    /// `batch/<controller>/telemetry`.
    TelemetryBatch,
}

impl Kind {
    /// Every kind.
    pub const ALL: [Kind; 9] = [
        Kind::State,
        Kind::Cmd,
        Kind::Telemetry,
        Kind::RefSample,
        Kind::Event,
        Kind::Run,
        Kind::StateBatch,
        Kind::CmdBatch,
        Kind::TelemetryBatch,
    ];

    /// The type of a key of fleet `fleet`, from its shape.
    pub fn of_key(fleet: &str, key: &str) -> Option<Kind> {
        keys::parse(fleet, key).and_then(Kind::of)
    }

    /// The type a parsed key carries, if the recorder records it.
    pub fn of(key: Key) -> Option<Kind> {
        Some(match key {
            Key::Robot { leaf, .. } => match leaf {
                RobotLeaf::State => Kind::State,
                RobotLeaf::Cmd => Kind::Cmd,
                RobotLeaf::Telemetry => Kind::Telemetry,
            },
            Key::Ref(_) => Kind::RefSample,
            Key::Events => Kind::Event,
            Key::Run => Kind::Run,
            Key::BatchState(_) => Kind::StateBatch,
            Key::BatchCmd { .. } => Kind::CmdBatch,
            Key::BatchTelemetry(_) => Kind::TelemetryBatch,
            Key::Config(_) | Key::Status | Key::Alive(..) | Key::Tap(_) | Key::Published(_) => {
                return None
            }
        })
    }

    /// The per-robot leaf of a per-robot kind (or of a batch's elements).
    pub fn robot_leaf(&self) -> Option<RobotLeaf> {
        match self {
            Kind::State | Kind::StateBatch => Some(RobotLeaf::State),
            Kind::Cmd | Kind::CmdBatch => Some(RobotLeaf::Cmd),
            Kind::Telemetry | Kind::TelemetryBatch => Some(RobotLeaf::Telemetry),
            Kind::RefSample | Kind::Event | Kind::Run => None,
        }
    }

    /// The MCAP schema name (`ppc.State/v1`, …).
    pub fn schema_name(&self) -> String {
        match self {
            Kind::State => StateMsg::schema(),
            Kind::Cmd => CmdMsg::schema(),
            Kind::Telemetry => TelemetryMsg::schema(),
            Kind::RefSample => RefSampleMsg::schema(),
            Kind::Event => EventMsg::schema(),
            Kind::Run => RunMsg::schema(),
            Kind::StateBatch => StateBatchMsg::schema(),
            Kind::CmdBatch => CmdBatchMsg::schema(),
            Kind::TelemetryBatch => TelemetryBatchMsg::schema(),
        }
    }

    /// The JSON Schema of the logged JSON.
    pub fn json_schema(&self) -> serde_json::Value {
        let s = match self {
            Kind::State => schemars::schema_for!(StateMsg),
            Kind::Cmd => schemars::schema_for!(CmdMsg),
            Kind::Telemetry => schemars::schema_for!(TelemetryMsg),
            Kind::RefSample => schemars::schema_for!(RefSampleMsg),
            Kind::Event => schemars::schema_for!(EventMsg),
            Kind::Run => schemars::schema_for!(RunMsg),
            Kind::StateBatch => schemars::schema_for!(StateBatchMsg),
            Kind::CmdBatch => schemars::schema_for!(CmdBatchMsg),
            Kind::TelemetryBatch => schemars::schema_for!(TelemetryBatchMsg),
        };
        serde_json::to_value(s).unwrap_or(serde_json::Value::Null)
    }

    /// Decodes a wire payload of this type into (run time in s if it has one, JSON bytes).
    pub fn to_json(
        &self,
        encoding: &zenoh::bytes::Encoding,
        bytes: &[u8],
    ) -> Result<(Option<f64>, Vec<u8>), protocol::DecodeError> {
        fn j<T: Serialize>(t: Option<f64>, m: &T) -> (Option<f64>, Vec<u8>) {
            (t, serde_json::to_vec(m).unwrap_or_default())
        }
        Ok(match self {
            Kind::State => {
                let m = StateMsg::decode(encoding, bytes)?;
                j(Some(m.t), &m)
            }
            Kind::Cmd => {
                let m = CmdMsg::decode(encoding, bytes)?;
                j(Some(m.t), &m)
            }
            Kind::Telemetry => {
                let m = TelemetryMsg::decode(encoding, bytes)?;
                j(Some(m.t), &m)
            }
            Kind::RefSample => {
                let m = RefSampleMsg::decode(encoding, bytes)?;
                j(Some(m.t), &m)
            }
            Kind::Event => {
                let m = EventMsg::decode(encoding, bytes)?;
                j(Some(m.t_end.unwrap_or(m.t_start)), &m)
            }
            Kind::Run => {
                let m = RunMsg::decode(encoding, bytes)?;
                j(None, &m)
            }
            Kind::StateBatch => {
                let m = StateBatchMsg::decode(encoding, bytes)?;
                j(m.states.first().map(|s| s.t), &m)
            }
            Kind::CmdBatch => {
                let m = CmdBatchMsg::decode(encoding, bytes)?;
                j(m.cmds.first().map(|c| c.t), &m)
            }
            Kind::TelemetryBatch => {
                let m = TelemetryBatchMsg::decode(encoding, bytes)?;
                j(m.items.first().map(|t| t.t), &m)
            }
        })
    }

    /// For a batch kind: the per-robot kind of its elements and the JSON field holding them.
    pub fn batch_of(&self) -> Option<(Kind, &'static str)> {
        match self {
            Kind::StateBatch => Some((Kind::State, "states")),
            Kind::CmdBatch => Some((Kind::Cmd, "cmds")),
            Kind::TelemetryBatch => Some((Kind::Telemetry, "items")),
            _ => None,
        }
    }

    /// The kind named by an MCAP schema name (`ppc.StateBatch/v1` → `StateBatch`).
    pub fn of_schema_name(name: &str) -> Option<Kind> {
        Kind::ALL.into_iter().find(|k| k.schema_name() == name)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_map_to_types_and_schemas_name_the_logged_fields() {
        assert_eq!(Kind::of_key("f", "ppc/f/robot/a/state"), Some(Kind::State));
        assert_eq!(Kind::of_key("f", "ppc/f/ref/teleop"), Some(Kind::RefSample));
        assert_eq!(Kind::of_key("f", "ppc/g/robot/a/state"), None);
        assert_eq!(Kind::of_key("f", "ppc/f/config/a"), None);
        assert_eq!(
            Kind::of_key("f", "ppc/f/batch/p/state"),
            Some(Kind::StateBatch)
        );
        assert_eq!(
            Kind::of_key("f", "ppc/f/batch/p/cmd/c"),
            Some(Kind::CmdBatch)
        );
        assert_eq!(
            Kind::of_key("f", "ppc/f/batch/c/telemetry"),
            Some(Kind::TelemetryBatch)
        );
        assert_eq!(Kind::of_key("f", "ppc/f/batch/p/cmd"), None);
        assert_eq!(
            Kind::of_schema_name(&Kind::CmdBatch.schema_name()),
            Some(Kind::CmdBatch)
        );
        let s = Kind::State.json_schema();
        for f in ["robot", "seq", "t", "x", "v"] {
            assert!(s["properties"][f].is_object(), "{f} in {s}");
        }
        let t = Kind::Telemetry.json_schema();
        for f in ["robot", "seq", "t", "e_x", "rho_x", "e_v", "rho_v", "v_r"] {
            assert!(t["properties"][f].is_object(), "{f} in {t}");
        }
        assert!(Kind::Cmd.json_schema()["properties"]["u"].is_object());
    }
}
