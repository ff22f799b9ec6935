//! Per-robot run statistics, computed by the coordinator from what the plants report (state)
//! and what the controllers send (commands), never from the controllers' own telemetry:
//! a shadow copy of the robot's law re-evaluates e_x, ρ_x, e_v, ρ_v from the state and the
//! reference the coordinator evaluates itself.

//!
//! * [`RobotStats`]: what a run reports per robot (in `summary.json`);
//! * [`RobotTracker`] (`tracker`): accumulates them, state by state;
//! * [`Percentiles`] (`percentiles`): round-trip percentiles;
//! * [`QLevel`] (`q_level`): the time the error first enters |e_i| ≤ q_i on every axis;
//! * [`table`] (`table`): the table `coordinator run` prints.

use serde::{Deserialize, Serialize};

/// The statistics of one robot over the ticks the coordinator saw.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RobotStats {
    /// Robot id.
    pub robot: String,
    /// States seen.
    pub ticks_seen: u64,
    /// First and last tick seen.
    pub first_seq: Option<u64>,
    /// Last tick seen.
    pub last_seq: Option<u64>,
    /// RMS of e_x per axis.
    pub rms_e_x: Vec<f64>,
    /// max |e_x|/ρ_x over ticks and axes.
    pub worst_ex_ratio: f64,
    /// max |e_v|/ρ_v (0 for single-stage laws).
    pub worst_ev_ratio: f64,
    /// max |u|/ū over the commands seen.
    pub worst_u_ratio: f64,
    /// Ticks with |e_x| ≥ ρ_x on some axis.
    pub ticks_outside_x: u64,
    /// Ticks with |e_v| ≥ ρ_v on some axis.
    pub ticks_outside_v: u64,
    /// Time outside the x funnel (s).
    pub time_outside_x: f64,
    /// Time outside the v funnel (s).
    pub time_outside_v: f64,
    /// Share of commands with some |u_i| ≥ 0.999 ū_i.
    pub saturation_share: f64,
    /// Deadline misses reported by the plant.
    pub deadline_misses: u64,
    /// Actuator clamps reported by the plant.
    pub clamps: u64,
    /// State→command round trip p50 (µs), realtime and lockstep.
    pub rtt_p50_us: Option<f64>,
    /// p99 (µs).
    pub rtt_p99_us: Option<f64>,
    /// max (µs).
    pub rtt_max_us: Option<f64>,
    /// Commands that came only after the state following their own was published (each a
    /// deadline miss; their round trips are in the percentiles above).
    #[serde(default)]
    pub late_cmds: u64,
    /// How late the plant's tick thread woke, p99 over the run (µs; realtime).
    #[serde(default)]
    pub tick_late_p99_us: Option<f64>,
    /// max (µs).
    #[serde(default)]
    pub tick_late_max_us: Option<f64>,
    /// Where the robot's law ran (`separate` or `in-plant`).
    #[serde(default)]
    pub controller: protocol::manifest::ControllerPlacement,
    /// Commands seen.
    pub cmds_seen: u64,
    /// The last tick a command was seen for.
    pub last_cmd_seq: Option<u64>,
    /// Telemetry messages seen.
    pub telemetry_seen: u64,
    /// Monitor intervals (events) by kind.
    pub events: std::collections::BTreeMap<String, u64>,
    /// When |e_x,i| ≤ q_x,i first held on every axis, and from when it held to the end.
    #[serde(default)]
    pub q_level_x: QLevel,
    /// The same for e_v against q_v (laws with a velocity stage; `None` otherwise).
    #[serde(default)]
    pub q_level_v: Option<QLevel>,
}

/// A deadline-miss interval ends this many ticks after the last miss (so a run missing
/// every few ticks reports one interval, not one per miss).
pub const DEADLINE_HOLD_TICKS: u64 = 100;

/// Points kept per robot for the plots; beyond it the series is thinned by two.
pub const MAX_SERIES: usize = 40_000;

mod percentiles;
pub mod q_level;
mod table;
mod tracker;

pub use percentiles::Percentiles;
pub use q_level::QLevel;
pub use table::table;
pub use tracker::RobotTracker;
