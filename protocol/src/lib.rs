//! # ppc-protocol: what the fleet's processes say to each other
//!
//! ## Layout
//!
//! * [`keys`]: every key expression, built in one place.
//! * [`messages`]: the wire messages (state, cmd, telemetry, reference samples, run control,
//!   events) with their documented layout.
//! * [`codec`]: postcard/JSON encoding with a [`codec::WireEncoding`] naming type and version;
//!   decoders that refuse a wrong type, version, size or malformed bytes.
//! * [`manifest`]: the fleet manifest (TOML), its validation, and the resolved per-robot config.
//! * [`task_path`], [`joint_sinusoid`]: the parametric references a manifest names.
//! * [`disturbance`]: the disturbance scenarios a manifest names (evaluated by `plant-sim`).
//! * [`plant_params`]: physical parameters of the simulated plants.
//! * [`baseline_params`]: the parameters of the baseline laws (PID, classic, MPC).
//! * [`published`]: per-key put counters and the report a node sends at the end of a run,
//!   which the coordinator checks its recording against.
//! * [`tap`]: the copies of the loop's messages a plant-sim sends the recorder, so that no
//!   recorder subscribes to a loop key.
//! * [`error`]: [`FieldError`], the one field-naming error of the workspace.
//!
//! No Zenoh, async runtime or CLI here: what node processes share (sessions, shutdown,
//! config fetch, pacing, tracing, CPU placement) is the `ppc-node-runtime` crate.

pub mod baseline_params;
pub mod codec;
pub mod disturbance;
pub mod error;
pub mod joint_sinusoid;
pub mod keys;
pub mod manifest;
pub mod messages;
pub mod plant_params;
pub mod published;
pub mod tap;
pub mod task_path;

pub use baseline_params::{ClassicParams, MpcParams, PidParams};
pub use codec::{DecodeError, Format, RejectCounter, WireEncoding, WireMessage};
pub use disturbance::Disturbance;
pub use error::FieldError;
pub use joint_sinusoid::JointSinusoid;
pub use keys::{FleetKeys, Key, RobotLeaf, Role};
pub use manifest::{LawKind, Manifest, RobotConfig, RobotKind};
pub use messages::{
    CmdBatchMsg, CmdMsg, EventMsg, Mode, RefSampleMsg, RunMsg, Severity, StateBatchMsg, StateMsg,
    TelemetryBatchMsg, TelemetryMsg, JOINT_RANGE_EVENT, SAFE_STOP_EVENT,
};
pub use plant_params::{
    OmniDynamicParams, OmniParams, PandaArm, PandaParams, PayloadChange, PlantParams, Scara2Params,
    UrdfParams,
};
pub use published::{PublishedMsg, PutCounts};
pub use tap::{TapItem, TapMsg};
pub use task_path::TaskPath;

use serde::{Deserialize, Serialize};

/// Which of the two IK solutions of a two-link arm to follow.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Elbow {
    /// θ2 > 0.
    #[default]
    Up,
    /// θ2 < 0.
    Down,
}
