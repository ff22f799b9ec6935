//! What a replay serves besides the messages, so monitors and a recorder can read the
//! replayed fleet as a live one: the recorded robot configs on `ppc/<name>/config/*`, a
//! status on `ppc/<name>/status` (the live coordinator's fields — phase, run id, progress,
//! run time — and the file replayed), and a liveliness token
//! `ppc/<name>/alive/coordinator/replay-<pid>`, so a second replay under that name refuses.

use std::collections::BTreeMap;
use std::sync::{Arc, Mutex};

use protocol::{FleetKeys, Role};
use serde::Serialize;
use zenoh::query::Queryable;

use super::error::zerr;
use super::ReplayError;
use crate::session::serve::{config_queryable, status_queryable};
use crate::summary::RobotStats;

/// The replay's status answer (JSON): the live coordinator's fields, and what is replayed.
#[derive(Debug, Clone, Default, Serialize)]
pub struct ReplayStatus {
    /// The replay fleet's name.
    pub fleet: String,
    /// `waiting`, `running` or `done`.
    pub phase: String,
    /// The recorded run's id.
    pub run_id: u64,
    /// The share of the recording put so far, 0 to 1.
    pub progress: f64,
    /// The run time reached (s).
    pub t: f64,
    /// Per-robot statistics (none: a replay does not track the robots).
    pub robots: Vec<RobotStats>,
    /// The file replayed.
    pub replay: String,
    /// The speed factor (0: as fast as possible).
    pub speed: f64,
}

/// The status, shared with the queryable's callback.
#[derive(Debug, Clone, Default)]
pub struct Board(Arc<Mutex<ReplayStatus>>);

impl Board {
    /// A board in phase `waiting`.
    pub fn new(status: ReplayStatus) -> Board {
        Board(Arc::new(Mutex::new(status)))
    }

    /// Updates the status.
    pub fn with<R>(&self, f: impl FnOnce(&mut ReplayStatus) -> R) -> R {
        f(&mut self.0.lock().unwrap_or_else(|e| e.into_inner()))
    }

    /// The answer to a status query.
    pub fn answer(&self) -> Vec<u8> {
        self.with(|s| serde_json::to_vec(&*s).unwrap_or_default())
    }
}

/// The queryables and the token, held for the replay.
pub struct Served {
    _configs: Queryable<()>,
    _status: Queryable<()>,
    _token: zenoh::liveliness::LivelinessToken,
}

/// Declares the config and status queryables and the replay's liveliness token.
pub async fn serve(
    session: &zenoh::Session,
    keys: &FleetKeys,
    configs: &BTreeMap<String, Vec<u8>>,
    board: Board,
) -> Result<Served, ReplayError> {
    let configs = configs
        .iter()
        .map(|(id, j)| (id.clone(), j.clone()))
        .collect();
    let configs_q = config_queryable(session, keys, configs)
        .await
        .map_err(zerr("declaring the config queryable"))?;
    let status_q = status_queryable(session, keys, move || board.answer())
        .await
        .map_err(zerr("declaring the status queryable"))?;
    let id = format!("replay-{}", std::process::id());
    let token = session
        .liveliness()
        .declare_token(keys.alive(Role::Coordinator, &id))
        .await
        .map_err(zerr("declaring the replay's liveliness token"))?;
    Ok(Served {
        _configs: configs_q,
        _status: status_q,
        _token: token,
    })
}
