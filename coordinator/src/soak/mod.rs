//! `coordinator soak-report OUT_DIR`: the figures of a soak run (deploy/multihost/soak.sh)
//! from the folder it leaves — the manifest as run, the fault schedule, the memory samples
//! and the coordinators' recordings — and whether every recorded state is consistent
//! (docs/soak.md).
//!
//! * [`faults`]: `faults.jsonl` and which robots each fault concerns (the `[deploy]` star).
//! * [`clock`]: wall time ↔ ticks (realtime from t₀, lockstep from the receipts).
//! * [`stream`]: a run folder's MCAP files streamed message by message.
//! * [`stops`]: safe-stop events as intervals; each fault's stops, latency and resumption.
//! * [`consistency`]: every state of a robot checked in seq order (gaps, values, no
//!   command during a stop).
//! * [`memory`]: `rss.tsv`, per process life.
//! * [`report`]: the figures as one [`SoakReport`] (JSON, Markdown) and its verdict.
//! * [`build`](mod@build): [`soak_report`], the folder read in two passes (events and run markers
//!   first, then the states).

pub mod build;
pub mod clock;
pub mod consistency;
pub mod faults;
pub mod memory;
pub mod report;
pub mod stops;
pub mod stream;

#[cfg(test)]
mod tests;

use std::path::{Path, PathBuf};

pub use build::{soak_report, SoakOptions};
pub use report::SoakReport;

/// Why a soak folder could not be reported on, naming the file (and line).
#[derive(Debug, thiserror::Error)]
pub enum SoakError {
    /// A file could not be read.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// A line of a file is wrong.
    #[error("{}:{line}: {why}", path.display())]
    Line {
        /// The file.
        path: PathBuf,
        /// The line (1-based).
        line: usize,
        /// What is wrong.
        why: String,
    },
    /// The manifest did not load (the error names the file and every problem).
    #[error(transparent)]
    Manifest(#[from] protocol::manifest::ManifestError),
    /// A file is wrong as a whole (or missing what the report needs).
    #[error("{}: {why}", path.display())]
    File {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        why: String,
    },
}

impl SoakError {
    /// A problem with `path` as a whole.
    pub fn file(path: &Path, why: impl Into<String>) -> Self {
        SoakError::File {
            path: path.to_path_buf(),
            why: why.into(),
        }
    }

    /// A problem at line `line` of `path`.
    pub fn line(path: &Path, line: usize, why: impl Into<String>) -> Self {
        SoakError::Line {
            path: path.to_path_buf(),
            line,
            why: why.into(),
        }
    }
}

/// Reads `path` as text, naming it on failure.
pub(crate) fn read_text(path: &Path) -> Result<String, SoakError> {
    std::fs::read_to_string(path).map_err(|source| SoakError::Io {
        path: path.to_path_buf(),
        source,
    })
}
