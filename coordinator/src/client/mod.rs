//! # The fleet CLI `ppc` as a library
//!
//! A [`Client`] is a Zenoh session on any host that reaches the fleet, and the fleet's keys.
//! One module per command:
//!
//! * [`status`]: the coordinator's status queryable, as a table or JSON;
//! * [`top`]: a live per-robot table on ratatui, scrolled by keys;
//! * [`events`]: the run's events (the status keeps the latest; `--follow` adds live ones);
//! * [`echo`]: decoded wire messages as JSON lines, batches split per robot;
//! * [`hz`]: message rates over a window, per key and per robot;
//! * [`stop`]: asks the coordinator to end the run now.
//!
//! The `ppc` binary (`src/bin/ppc/`) parses the arguments and calls these.

pub mod echo;
pub mod events;
pub mod hz;
pub mod status;
pub mod stop;
pub mod top;

use std::time::{Duration, Instant};

use node_runtime::zenoh_args::CommonArgs;
use protocol::FleetKeys;
use zenoh::Wait;

/// What a command could not do.
#[derive(Debug, thiserror::Error)]
pub enum ClientError {
    /// The fleet name is not a key chunk.
    #[error("--fleet {fleet:?}: {message}")]
    Fleet {
        /// The name given.
        fleet: String,
        /// Why it is refused.
        message: String,
    },
    /// The Zenoh configuration or session.
    #[error("zenoh: {0}")]
    Zenoh(String),
    /// Nobody answered a query on `key` within the timeout.
    #[error("no answer on {key} within {timeout_s} s: {hint}")]
    NoAnswer {
        /// The key queried.
        key: String,
        /// The timeout (s).
        timeout_s: f64,
        /// What that may mean.
        hint: &'static str,
    },
    /// An answer that does not decode.
    #[error("{key}: {message}")]
    Decode {
        /// The key of the answer.
        key: String,
        /// What is wrong with it.
        message: String,
    },
    /// The terminal or the output.
    #[error("{what}: {source}")]
    Io {
        /// What was being done.
        what: &'static str,
        /// The error.
        source: std::io::Error,
    },
}

/// An I/O error while doing `what`.
pub fn io_err(what: &'static str) -> impl FnOnce(std::io::Error) -> ClientError {
    move |source| ClientError::Io { what, source }
}

/// A session with a fleet.
pub struct Client {
    /// The Zenoh session.
    pub session: zenoh::Session,
    /// The fleet's keys.
    pub keys: FleetKeys,
}

impl Client {
    /// Opens a session with `zenoh`'s settings to fleet `fleet`.
    pub fn open(zenoh: &CommonArgs, fleet: &str) -> Result<Client, ClientError> {
        let keys = FleetKeys::new(fleet).map_err(|e| ClientError::Fleet {
            fleet: fleet.to_string(),
            message: e.to_string(),
        })?;
        let config = zenoh
            .to_config()
            .map_err(|e| ClientError::Zenoh(e.to_string()))?;
        let session = zenoh::open(config)
            .wait()
            .map_err(|e| ClientError::Zenoh(format!("opening the session: {e}")))?;
        Ok(Client { session, keys })
    }

    /// The payload of the first reply to a query on `key` (sent again every 250 ms until
    /// `timeout`: a session just opened may not know the queryable yet).
    pub fn query(
        &self,
        key: &str,
        timeout: Duration,
        hint: &'static str,
    ) -> Result<Vec<u8>, ClientError> {
        let until = Instant::now() + timeout;
        loop {
            let left = until.saturating_duration_since(Instant::now());
            let each = left.min(Duration::from_millis(250));
            let replies = self
                .session
                .get(key)
                .timeout(each.max(Duration::from_millis(10)))
                .wait()
                .map_err(|e| ClientError::Zenoh(format!("query {key}: {e}")))?;
            while let Ok(r) = replies.recv() {
                if let Ok(s) = r.result() {
                    return Ok(s.payload().to_bytes().to_vec());
                }
            }
            if Instant::now() >= until {
                return Err(ClientError::NoAnswer {
                    key: key.to_string(),
                    timeout_s: timeout.as_secs_f64(),
                    hint,
                });
            }
        }
    }

    /// `key` as a key expression of this fleet: a full one (`ppc/...`, wildcards allowed)
    /// as it is, else relative to `ppc/<fleet>/` (`robot/scara-1/state`, `batch/*/state`).
    pub fn resolve(&self, key: &str) -> String {
        resolve_key(self.keys.fleet(), key)
    }
}

/// `key` under `ppc/<fleet>/` unless it is a full key expression already (see
/// [`Client::resolve`]).
pub fn resolve_key(fleet: &str, key: &str) -> String {
    let key = key.trim_matches('/');
    if key == protocol::keys::ROOT
        || key.starts_with(&format!("{}/", protocol::keys::ROOT))
        || key.starts_with("**")
    {
        key.to_string()
    } else {
        format!("{}/{fleet}/{key}", protocol::keys::ROOT)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_resolve_under_the_fleet_unless_full() {
        assert_eq!(
            resolve_key("demo", "robot/scara-1/state"),
            "ppc/demo/robot/scara-1/state"
        );
        assert_eq!(
            resolve_key("demo", "/batch/*/state"),
            "ppc/demo/batch/*/state"
        );
        assert_eq!(resolve_key("demo", "ppc/other/**"), "ppc/other/**");
        assert_eq!(resolve_key("demo", "**/state"), "**/state");
    }
}
