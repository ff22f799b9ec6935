//! Recomputing a run's summary from its recording alone — the same trackers and monitors the
//! live coordinator runs, fed from the file — so files from other machines and older runs can
//! be analysed, and plotted. Ticks the file holds more than once are counted once by the
//! trackers and reported in [`Analysis::duplicates`].

use std::collections::BTreeMap;

use protocol::keys;
use protocol::{CmdMsg, EventMsg, RobotConfig, StateMsg, TelemetryMsg};

use crate::record::duplicates::duplicates_in;
use crate::record::schema::Kind;
use crate::record::{Duplicate, RecordedMessage, Recording};
use crate::series::RobotSeries;
use crate::summary::{RobotStats, RobotTracker};

/// Metadata record names written into every recording.
pub mod meta {
    /// `{name, source, manifest (TOML text), run_id, mode}`.
    pub const FLEET: &str = "ppc.fleet";
    /// `{<robot id>: RobotConfig JSON}`.
    pub const ROBOTS: &str = "ppc.robots";
    /// `{json: the feasibility report}`.
    pub const FEASIBILITY: &str = "ppc.feasibility";
}

/// Why a recording cannot be analysed.
#[derive(Debug, thiserror::Error)]
pub enum AnalyzeError {
    /// The file has no robot configs (not written by this coordinator).
    #[error("{0}: no `ppc.robots` metadata: not a recording of this fleet coordinator")]
    NoConfigs(String),
    /// A config did not parse.
    #[error("{path}: robot {robot}: config does not parse: {message}")]
    BadConfig {
        /// File.
        path: String,
        /// Robot.
        robot: String,
        /// Why.
        message: String,
    },
}

/// The result of analysing a recording.
#[derive(Debug, Clone)]
pub struct Analysis {
    /// Fleet name.
    pub fleet: String,
    /// Run id.
    pub run_id: Option<u64>,
    /// Per-robot statistics, recomputed.
    pub robots: Vec<RobotStats>,
    /// Per-robot time series for plots.
    pub series: Vec<RobotSeries>,
    /// Events the live coordinator recorded (closed intervals only).
    pub recorded_events: Vec<EventMsg>,
    /// Events the analysis found (closed intervals).
    pub events: Vec<EventMsg>,
    /// Set when the file was cut short.
    pub truncated: Option<String>,
    /// Messages that did not decode.
    pub undecodable: u64,
    /// Ticks of the fleet's per-robot channels the file holds more than once (each fed to
    /// the trackers as recorded; they count a tick once).
    pub duplicates: Vec<Duplicate>,
}

/// Analyses `rec`.
pub fn analyze(rec: &Recording) -> Result<Analysis, AnalyzeError> {
    let path = rec.path.display().to_string();
    let robots = rec
        .metadata
        .get(meta::ROBOTS)
        .ok_or_else(|| AnalyzeError::NoConfigs(path.clone()))?;
    let fleet = rec
        .metadata
        .get(meta::FLEET)
        .and_then(|m| m.get("name"))
        .cloned()
        .unwrap_or_default();
    let run_id = rec
        .metadata
        .get(meta::FLEET)
        .and_then(|m| m.get("run_id"))
        .and_then(|s| s.parse().ok());
    let mut trackers = trackers(&path, robots)?;
    let mut recorded_events = Vec::new();
    let mut undecodable = 0u64;
    for m in &rec.messages {
        let Some(key) = keys::parse(&fleet, &m.topic) else {
            continue;
        };
        let Some(kind) = Kind::of(key) else {
            continue;
        };
        let robot = key.robot().unwrap_or_default();
        let tracker = trackers.get_mut(robot);
        if feed(tracker, &mut recorded_events, kind, m, run_id).is_err() {
            undecodable += 1;
        }
    }
    let mut events = Vec::new();
    for t in trackers.values_mut() {
        t.close_monitors();
        events.extend(t.monitor.closed_events());
    }
    let series = trackers.values().filter_map(|t| t.series()).collect();
    let duplicates = duplicates_in(&fleet, &rec.messages);
    let robots = trackers.values_mut().map(|t| t.finish()).collect();
    Ok(Analysis {
        fleet,
        run_id,
        robots,
        series,
        recorded_events,
        events,
        truncated: rec.truncated.clone(),
        undecodable,
        duplicates,
    })
}

/// A tracker (keeping its series) per robot of the recording's `ppc.robots` configs.
fn trackers(
    path: &str,
    robots: &BTreeMap<String, String>,
) -> Result<BTreeMap<String, RobotTracker>, AnalyzeError> {
    let mut trackers = BTreeMap::new();
    for (id, json) in robots {
        let cfg: RobotConfig = serde_json::from_str(json).map_err(|e| AnalyzeError::BadConfig {
            path: path.to_string(),
            robot: id.clone(),
            message: e.to_string(),
        })?;
        let mut t = RobotTracker::new(&cfg).ok_or_else(|| AnalyzeError::BadConfig {
            path: path.to_string(),
            robot: id.clone(),
            message: "cannot build its law".into(),
        })?;
        t.keep_series();
        trackers.insert(id.clone(), t);
    }
    Ok(trackers)
}

/// Feeds one recorded message of type `kind` to its robot's tracker (states and commands
/// of run `run_id` only, when known), or keeps it as a recorded event; `Err` when it does
/// not decode.
fn feed(
    tracker: Option<&mut RobotTracker>,
    recorded_events: &mut Vec<EventMsg>,
    kind: Kind,
    m: &RecordedMessage,
    run_id: Option<u64>,
) -> Result<(), serde_json::Error> {
    match kind {
        Kind::State => serde_json::from_slice::<StateMsg>(&m.data).map(|s| {
            if run_id.is_none_or(|r| r == s.run_id) {
                if let Some(t) = tracker {
                    t.check_stale(m.publish_time);
                    t.on_state(&s, m.publish_time);
                }
            }
        }),
        Kind::Cmd => serde_json::from_slice::<CmdMsg>(&m.data).map(|c| {
            if run_id.is_none_or(|r| r == c.run_id) {
                if let Some(t) = tracker {
                    t.on_cmd(&c);
                }
            }
        }),
        Kind::Telemetry => serde_json::from_slice::<TelemetryMsg>(&m.data).map(|tm| {
            if let Some(t) = tracker {
                t.on_telemetry(&tm);
            }
        }),
        Kind::Event => serde_json::from_slice::<EventMsg>(&m.data).map(|e| {
            if e.t_end.is_some() && e.robot.is_some() {
                recorded_events.push(e);
            }
        }),
        // read_recording has split every batch into per-robot messages already
        Kind::RefSample | Kind::Run | Kind::StateBatch | Kind::CmdBatch | Kind::TelemetryBatch => {
            Ok(())
        }
    }
}

#[cfg(test)]
mod tests;
