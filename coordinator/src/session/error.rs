//! Why a run failed (each variant prints the line `coordinator run` has always printed).

use node_runtime::affinity::AffinityError;
use node_runtime::zenoh_args::ConfigError;

use crate::record::RecordError;
use crate::run_summary::SummaryError;

/// A run's failure.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The run cannot go on (a bad override, a stall, nodes not alive in time, ...).
    #[error("{0}")]
    Failed(String),
    /// A file or process operation failed.
    #[error("{context}")]
    Io {
        /// What was being done.
        context: String,
        /// Why it failed.
        #[source]
        source: std::io::Error,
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
    /// Pinning this coordinator's threads failed.
    #[error(transparent)]
    Affinity(#[from] AffinityError),
    /// The recorder failed.
    #[error(transparent)]
    Record(#[from] RecordError),
    /// Writing summary.json failed.
    #[error(transparent)]
    Summary(#[from] SummaryError),
    /// Encoding the recording's metadata failed.
    #[error(transparent)]
    Json(#[from] serde_json::Error),
    /// The Foxglove view did not start.
    #[error(transparent)]
    Viz(#[from] crate::foxglove::VizError),
}

impl RunError {
    /// An I/O failure while doing `context`.
    pub fn io(context: impl Into<String>) -> impl FnOnce(std::io::Error) -> RunError {
        let context = context.into();
        move |source| RunError::Io { context, source }
    }
}

/// Maps a Zenoh error to [`RunError::Zenoh`] while doing `what`.
pub(crate) fn zerr(what: &'static str) -> impl FnOnce(zenoh::Error) -> RunError {
    move |e| RunError::Zenoh {
        what,
        message: e.to_string(),
    }
}

/// `e` and its sources, as `a: b: c` (how the binary prints errors).
pub fn chain(e: &dyn std::error::Error) -> String {
    let mut s = e.to_string();
    let mut next = e.source();
    while let Some(cause) = next {
        s += &format!(": {cause}");
        next = cause.source();
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn io_errors_print_their_context_then_the_cause() {
        let e = RunError::io("creating out")(std::io::Error::other("disk full"));
        assert_eq!(e.to_string(), "creating out");
        assert_eq!(chain(&e), "creating out: disk full");
    }
}
