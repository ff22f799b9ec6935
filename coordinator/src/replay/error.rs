//! Why a replay or a recording of another coordinator's fleet failed, naming the file, the
//! fleet, the robot or the key at fault.

use std::path::PathBuf;

use node_runtime::zenoh_args::ConfigError;

use crate::record::RecordError;
use crate::run_summary::SummaryError;
use crate::session::plots::PlotsError;

/// A replay's or a fleet recording's failure.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// The recording did not read.
    #[error(transparent)]
    Read(#[from] RecordError),
    /// No fleet name in the file's metadata nor in any topic.
    #[error("{}: no fleet name (no `ppc.fleet` metadata and no `ppc/<fleet>/…` topic)", path.display())]
    NoFleet {
        /// The file.
        path: PathBuf,
    },
    /// A recorded robot config does not parse.
    #[error("{}: robot {robot}: recorded config does not parse: {message}", path.display())]
    BadConfig {
        /// The file.
        path: PathBuf,
        /// The robot.
        robot: String,
        /// Why.
        message: String,
    },
    /// The fleet name cannot be a key chunk.
    #[error("fleet name {name:?}: {message}")]
    BadName {
        /// The name.
        name: String,
        /// Why.
        message: String,
    },
    /// A replay under the recorded fleet's own name.
    #[error("refusing to replay under the recorded fleet's own name {name:?}: its nodes, started later, would take the replayed run markers for their own; replay under a name of its own (default {name}-replay, or --fleet NAME)")]
    SameName {
        /// The recorded fleet's name.
        name: String,
    },
    /// Something of a fleet of that name is alive: its run markers are not ours to put.
    #[error("refusing to replay on fleet {fleet:?}: it is live ({}); replay under another name (--fleet NAME)", what.join(", "))]
    Live {
        /// The fleet name.
        fleet: String,
        /// What answered: liveliness tokens, the status queryable.
        what: Vec<String>,
    },
    /// A Zenoh operation failed.
    #[error("{what}: {message}")]
    Zenoh {
        /// What was being done.
        what: &'static str,
        /// Zenoh's error.
        message: String,
    },
    /// The Zenoh flags do not make a configuration.
    #[error(transparent)]
    ZenohConfig(#[from] ConfigError),
    /// A file or folder operation failed.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The recorded fleet sent no config, so its file could not be analysed.
    #[error("fleet {fleet:?}: no robot config answered on ppc/{fleet}/config/* within {secs} s")]
    NoConfigs {
        /// The fleet.
        fleet: String,
        /// How long it waited.
        secs: f64,
    },
    /// Writing summary.json failed.
    #[error(transparent)]
    Summary(#[from] SummaryError),
    /// Analysing the written file failed.
    #[error(transparent)]
    Analyze(#[from] PlotsError),
    /// Encoding metadata failed.
    #[error(transparent)]
    Json(#[from] serde_json::Error),
}

/// Maps a Zenoh error to [`ReplayError::Zenoh`] while doing `what`.
pub(crate) fn zerr(what: &'static str) -> impl FnOnce(zenoh::Error) -> ReplayError {
    move |e| ReplayError::Zenoh {
        what,
        message: e.to_string(),
    }
}
