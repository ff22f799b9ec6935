//! `summary.json`, what `coordinator run` leaves beside its recording, as a type: the run
//! writes it with [`RunSummary::write`], and tools (`fleet-bench`, the integration tests)
//! read it back with [`RunSummary::read`] instead of indexing untyped JSON.

use std::path::{Path, PathBuf};

use node_runtime::node::ProcessUsage;
use protocol::{EventMsg, Mode};
use serde::{Deserialize, Serialize};

use crate::feasibility::RobotFeasibility;
use crate::record::RecordStats;
use crate::summary::{Percentiles, RobotStats};
use crate::verdict::RobotVerdict;

/// A finished (or interrupted) run, as `summary.json` holds it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunSummary {
    /// The fleet's name.
    pub fleet: String,
    /// The run's id (its start, Unix ns).
    pub run_id: u64,
    /// Lockstep or realtime.
    pub mode: Mode,
    /// Ticks of the run (seq 0..ticks).
    pub ticks: u64,
    /// Control period (s).
    pub dt: f64,
    /// Whether this coordinator attached to a run already in progress.
    pub attached: bool,
    /// Per-robot statistics, as the live monitors computed them.
    pub robots: Vec<RobotStats>,
    /// The feasibility report of every robot.
    pub feasibility: Vec<RobotFeasibility>,
    /// Payloads the coordinator refused (wrong encoding, malformed, non-finite).
    pub rejected_payloads: u64,
    /// Wall time from the run start to the last robot's last tick (s).
    pub wall_time_s: f64,
    /// Robot steps per wall second (robots × ticks / wall time).
    pub robot_steps_per_s: f64,
    /// Round trips of every robot pooled.
    pub fleet_rtt: Option<Percentiles>,
    /// The recorder's counts, when recording.
    pub recording: Option<RecordStats>,
    /// The monitor intervals of the run: each robot's first
    /// [`crate::monitor::MAX_CLOSED_KEPT`] (all are recorded and counted per robot).
    pub events: Vec<EventMsg>,
    /// Intervals beyond those listed in `events` (recorded and counted, not listed).
    pub events_not_listed: u64,
    /// The coordinator's CPU time and peak memory at the end of the run.
    pub coordinator_usage: Option<ProcessUsage>,
    /// Robot messages the coordinator's tracker channel lost (it was full).
    pub tracker_lost: u64,
    /// Each robot's verdict.
    pub verdicts: Vec<RobotVerdict>,
}

/// Why `summary.json` could not be written or read, and which file.
#[derive(Debug, thiserror::Error)]
pub enum SummaryError {
    /// Reading or writing the file failed.
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The file is not a run summary (or not this version's).
    #[error("{}: not a run summary: {source}", path.display())]
    Json {
        path: PathBuf,
        #[source]
        source: serde_json::Error,
    },
}

impl RunSummary {
    /// The file name in a run's output directory.
    pub const FILE: &'static str = "summary.json";

    /// The robot `id`'s statistics.
    pub fn robot(&self, id: &str) -> Option<&RobotStats> {
        self.robots.iter().find(|r| r.robot == id)
    }

    /// Writes `dir/summary.json` (pretty JSON); returns its path.
    pub fn write(&self, dir: &Path) -> Result<PathBuf, SummaryError> {
        let path = dir.join(Self::FILE);
        let bytes = serde_json::to_vec_pretty(self).map_err(|source| SummaryError::Json {
            path: path.clone(),
            source,
        })?;
        std::fs::write(&path, bytes).map_err(|source| SummaryError::Io {
            path: path.clone(),
            source,
        })?;
        Ok(path)
    }

    /// Reads `dir/summary.json`.
    pub fn read(dir: &Path) -> Result<RunSummary, SummaryError> {
        let path = dir.join(Self::FILE);
        let text = std::fs::read_to_string(&path).map_err(|source| SummaryError::Io {
            path: path.clone(),
            source,
        })?;
        serde_json::from_str(&text).map_err(|source| SummaryError::Json { path, source })
    }
}
