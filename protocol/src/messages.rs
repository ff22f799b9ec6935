//! Wire messages. High-rate messages (state, cmd, telemetry, reference samples, run control)
//! are postcard; low-rate, human-facing ones (robot config, events, status) are JSON. Every
//! put carries a Zenoh `Encoding` naming the type and schema version (see [`crate::codec`]).
//!
//! The postcard layout of each message is its fields in declaration order: `String` is a
//! varint length then UTF-8 bytes, `u64`/`u32` are varints, `f64` is 8 bytes little-endian,
//! `Vec<f64>` is a varint length then the values, `bool` one byte, `Option<T>` a 0/1 byte
//! then T, an enum a varint variant index then its fields (see the table in docs/wire.md).

use serde::{Deserialize, Serialize};

use crate::codec::{Format, WireMessage};

/// Plant-sim → controller, once per tick: the measured state at tick `seq` (t = seq·dt).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct StateMsg {
    /// Robot id.
    pub robot: String,
    /// Run id this tick belongs to.
    pub run_id: u64,
    /// Tick index k.
    pub seq: u64,
    /// Run time t = k·dt (s).
    pub t: f64,
    /// Configuration x.
    pub x: Vec<f64>,
    /// Velocity v.
    pub v: Vec<f64>,
    /// Ground-truth disturbance d(t) (simulation only; monitors compare it with d̄).
    pub d: Vec<f64>,
    /// The input the actuator applied over the previous period.
    pub u_applied: Vec<f64>,
    /// Periods in which the command was not there in time (realtime mode), so far.
    pub deadline_misses: u64,
    /// Input components clamped by the actuator so far.
    pub clamps: u64,
    /// Round trip of the previous tick: state k−1 published → its command received (ns),
    /// whether on time or late, if it came before state k was published; 0 otherwise. With
    /// the law in the plant's process: state k−1 built → command k−1 ready.
    pub rtt_ns: u64,
    /// Round trip of an older command that came only after the state following its own
    /// was published (a late command, so a deadline miss; the largest if several), 0 if
    /// none: late commands keep their round trips, so percentiles are not censored.
    #[serde(default)]
    pub late_rtt_ns: u64,
    /// How late the plant's tick thread woke for this tick, past t0 + k·dt (ns; 0 in
    /// lockstep). Reported apart from the round trip: a command is on time only if it is
    /// there by t0 + (k+1)·dt, however late the tick thread then wakes.
    #[serde(default)]
    pub tick_late_ns: u64,
}

impl WireMessage for StateMsg {
    const TYPE: &'static str = "State";
    const VERSION: u32 = 2;
    const FORMAT: Format = Format::Postcard;
}

impl StateMsg {
    /// Whether the state's time t, configuration x and velocity v are all finite: a state
    /// with NaN or infinite fields is refused like a malformed one.
    pub fn is_sane(&self) -> bool {
        self.t.is_finite() && self.x.iter().chain(&self.v).all(|v| v.is_finite())
    }
}

/// Controller → plant-sim: the command answering state `seq`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct CmdMsg {
    /// Robot id.
    pub robot: String,
    /// Run id.
    pub run_id: u64,
    /// The state's tick index this command answers.
    pub seq: u64,
    /// Run time of that state (s).
    pub t: f64,
    /// The command u (τ or body velocity); finite and within ū by construction.
    pub u: Vec<f64>,
}

impl WireMessage for CmdMsg {
    const TYPE: &'static str = "Cmd";
    const VERSION: u32 = 1;
    const FORMAT: Format = Format::Postcard;
}

impl CmdMsg {
    /// Whether every component of the command u is finite (a plant applies no other).
    pub fn is_sane(&self) -> bool {
        self.u.iter().all(|u| u.is_finite())
    }

    /// Whether this is a command robot `robot` can apply: its id, and [`Self::is_sane`].
    pub fn is_sane_for(&self, robot: &str) -> bool {
        self.robot == robot && self.is_sane()
    }
}

/// Controller telemetry: the law's internals for tick `seq`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct TelemetryMsg {
    /// Robot id.
    pub robot: String,
    /// Run id.
    pub run_id: u64,
    /// Tick index.
    pub seq: u64,
    /// Run time (s).
    pub t: f64,
    /// x_ref(t).
    pub x_ref: Vec<f64>,
    /// ẋ_ref(t).
    pub v_ref: Vec<f64>,
    /// e_x.
    pub e_x: Vec<f64>,
    /// ρ_x(t).
    pub rho_x: Vec<f64>,
    /// e_v (empty for single-stage laws).
    pub e_v: Vec<f64>,
    /// ρ_v(t) (empty for single-stage laws).
    pub rho_v: Vec<f64>,
    /// v_r.
    pub v_r: Vec<f64>,
    /// The command sent.
    pub u: Vec<f64>,
    /// Why the command was zeroed, if it was.
    pub fault: Option<String>,
    /// The streamed reference went silent and is being held.
    pub ref_stale: bool,
    /// Wall time of the law step (ns).
    pub compute_ns: u64,
}

impl WireMessage for TelemetryMsg {
    const TYPE: &'static str = "Telemetry";
    const VERSION: u32 = 1;
    const FORMAT: Format = Format::Postcard;
}

/// A sample of a streamed reference, published by any client on `ppc/<fleet>/ref/<name>`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct RefSampleMsg {
    /// Reference name.
    pub name: String,
    /// Sample counter.
    pub seq: u64,
    /// Run time the sample is for (s).
    pub t: f64,
    /// Position x_ref.
    pub x: Vec<f64>,
    /// Velocity ẋ_ref.
    pub v: Vec<f64>,
}

impl WireMessage for RefSampleMsg {
    const TYPE: &'static str = "RefSample";
    const VERSION: u32 = 1;
    const FORMAT: Format = Format::Postcard;
}

/// Time mode of a run.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default, schemars::JsonSchema,
)]
#[serde(rename_all = "kebab-case")]
pub enum Mode {
    /// Plant-sim waits for the command of tick k before it integrates: deterministic.
    #[default]
    Lockstep,
    /// Plant-sim ticks at dt on the wall clock with zero-order hold on the latest command.
    Realtime,
}

/// Coordinator → all nodes on `ppc/<fleet>/run`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub enum RunMsg {
    /// Start run `run_id`: every robot's t = 0 is at wall time `t0_unix_ns` (realtime) or
    /// at once (lockstep).
    Start {
        /// Run id (unique per run of a fleet).
        run_id: u64,
        /// Time mode.
        mode: Mode,
        /// Wall-clock instant of t = 0, ns since the Unix epoch.
        t0_unix_ns: u64,
        /// Number of ticks to run.
        ticks: u64,
    },
    /// Stop run `run_id`; nodes started with `--exit-on-stop` exit.
    Stop {
        /// Run id.
        run_id: u64,
    },
}

impl WireMessage for RunMsg {
    const TYPE: &'static str = "Run";
    const VERSION: u32 = 1;
    const FORMAT: Format = Format::Postcard;
}

/// Severity of an event.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "kebab-case")]
pub enum Severity {
    /// Informational.
    Info,
    /// Degraded: a guarantee no longer holds.
    Warning,
    /// A violation.
    Error,
}

/// Plant-sim → controllers, once per tick in batch mode: the states of every robot the plant
/// node `node` hosts, on `ppc/<fleet>/batch/<node>/state`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct StateBatchMsg {
    /// The plant node's id.
    pub node: String,
    /// The states, one per hosted robot (all of the same run and tick).
    pub states: Vec<StateMsg>,
}

impl WireMessage for StateBatchMsg {
    const TYPE: &'static str = "StateBatch";
    const VERSION: u32 = 2;
    const FORMAT: Format = Format::Postcard;
}

/// Controller → plant node, in batch mode: the commands answering one state batch for the
/// robots this controller hosts, on `ppc/<fleet>/batch/<plant-node>/cmd/<controller-node>`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct CmdBatchMsg {
    /// The controller node's id.
    pub node: String,
    /// The commands.
    pub cmds: Vec<CmdMsg>,
}

impl WireMessage for CmdBatchMsg {
    const TYPE: &'static str = "CmdBatch";
    const VERSION: u32 = 1;
    const FORMAT: Format = Format::Postcard;
}

/// Controller telemetry in batch mode, on `ppc/<fleet>/batch/<controller-node>/telemetry`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct TelemetryBatchMsg {
    /// The controller node's id.
    pub node: String,
    /// One entry per robot due for telemetry at this tick.
    pub items: Vec<TelemetryMsg>,
}

impl WireMessage for TelemetryBatchMsg {
    const TYPE: &'static str = "TelemetryBatch";
    const VERSION: u32 = 1;
    const FORMAT: Format = Format::Postcard;
}

/// The event kind a plant publishes when a joint leaves its position range (an open
/// interval) and when it comes back (the closed one). Joints are never clipped.
pub const JOINT_RANGE_EVENT: &str = "joint-range";

/// The event kind a plant publishes when its command watchdog puts a robot into its safe
/// stop (an open interval) and when newer commands end it (the closed one).
pub const SAFE_STOP_EVENT: &str = "safe-stop";

/// A feasibility or runtime flag, JSON on `ppc/<fleet>/events`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct EventMsg {
    /// What kind of event, e.g. `infeasible`, `funnel-x`, `reference-stale`.
    pub kind: String,
    /// The robot it concerns, if any.
    pub robot: Option<String>,
    /// The axis, if any.
    pub axis: Option<usize>,
    /// Severity.
    pub severity: Severity,
    /// Run time the condition started (s).
    pub t_start: f64,
    /// Run time it ended (s); `None` while it lasts.
    pub t_end: Option<f64>,
    /// The worst value seen (e.g. max |e|/ρ), if it has one.
    pub value: Option<f64>,
    /// Human-readable description.
    pub message: String,
}

impl WireMessage for EventMsg {
    const TYPE: &'static str = "Event";
    const VERSION: u32 = 1;
    const FORMAT: Format = Format::Json;
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state(t: f64, x: f64, v: f64) -> StateMsg {
        StateMsg {
            robot: "a".into(),
            run_id: 1,
            seq: 0,
            t,
            x: vec![0.0, x],
            v: vec![v, 0.0],
            d: vec![f64::NAN; 2],
            u_applied: vec![f64::NAN; 2],
            deadline_misses: 0,
            clamps: 0,
            rtt_ns: 0,
            late_rtt_ns: 0,
            tick_late_ns: 0,
        }
    }

    #[test]
    fn a_state_is_sane_when_its_t_x_and_v_are_finite() {
        assert!(state(0.1, 1.0, -1.0).is_sane());
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            assert!(!state(bad, 1.0, 1.0).is_sane());
            assert!(!state(0.1, bad, 1.0).is_sane());
            assert!(!state(0.1, 1.0, bad).is_sane());
        }
    }

    #[test]
    fn a_command_is_sane_for_its_own_robot_with_a_finite_u() {
        let cmd = |u: f64| CmdMsg {
            robot: "a".into(),
            run_id: 1,
            seq: 0,
            t: 0.0,
            u: vec![0.5, u],
        };
        assert!(cmd(-0.25).is_sane() && cmd(-0.25).is_sane_for("a"));
        assert!(!cmd(-0.25).is_sane_for("b"));
        for bad in [f64::NAN, f64::INFINITY] {
            assert!(!cmd(bad).is_sane());
            assert!(!cmd(bad).is_sane_for("a"));
        }
    }
}
