//! Step 1, serving: the coordinator's Zenoh session, every robot's config on one queryable,
//! the status queryable, the stop queryable (`ppc stop`), the events and run publishers, and
//! the coordinator's liveliness.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use node_runtime::zenoh_args::CommonArgs;
use node_runtime::ZenohCodec;
use protocol::{EventMsg, FleetKeys, RobotConfig, Role, RunMsg, WireMessage};
use zenoh::pubsub::Publisher;
use zenoh::qos::CongestionControl;
use zenoh::query::Queryable;

use super::error::zerr;
use super::spawn::free_port;
use super::status::StatusBoard;
use super::{RunError, RunOptions};
use crate::fleet::Fleet;

/// The coordinator's side of the fleet, open for the whole run.
pub struct Served {
    /// The Zenoh session.
    pub session: zenoh::Session,
    /// The Zenoh settings the session was opened with (endpoints chosen for spawned nodes).
    pub zenoh: CommonArgs,
    /// Where the run's events go.
    pub events: Publisher<'static>,
    /// Where `Start` and `Stop` go.
    pub run_pub: Publisher<'static>,
    /// What the status queryable answers.
    pub status: StatusBoard,
    /// Set when a stop request was accepted (`ppc stop`).
    pub stop: StopRequest,
    _configs: Queryable<()>,
    _status: Queryable<()>,
    _stop: Queryable<()>,
    _token: zenoh::liveliness::LivelinessToken,
}

/// The Zenoh settings: when spawning locally with no endpoints given, a peer on loopback
/// with multicast off.
pub fn zenoh_args(opts: &RunOptions) -> Result<CommonArgs, RunError> {
    let mut z = opts.zenoh.clone();
    if !opts.no_spawn && z.listen.is_empty() && z.connect.is_empty() && z.config.is_none() {
        z.listen = vec![format!("tcp/127.0.0.1:{}", free_port()?)];
        z.no_multicast_scouting = true;
    }
    Ok(z)
}

impl Served {
    /// Opens the session and declares what the coordinator serves.
    pub async fn open(opts: &RunOptions, fleet: &Fleet) -> Result<Served, RunError> {
        let zenoh = zenoh_args(opts)?;
        let session = zenoh::open(zenoh.to_config()?)
            .await
            .map_err(zerr("opening the Zenoh session"))?;
        let keys = &fleet.keys;
        let configs = serve_configs(&session, fleet).await?;
        let status = StatusBoard::waiting(fleet.name());
        status.timing(fleet.manifest.run.dt, fleet.manifest.run.duration);
        let status_q = serve_status(&session, keys, status.clone()).await?;
        let stop = StopRequest::default();
        let stop_q = serve_stop(&session, keys, status.clone(), stop.clone()).await?;
        let events = block_publisher(&session, keys.events(), EventMsg::encoding())
            .await
            .map_err(zerr("declaring the events publisher"))?;
        let run_pub = block_publisher(&session, keys.run(), RunMsg::encoding())
            .await
            .map_err(zerr("declaring the run publisher"))?;
        let token = session
            .liveliness()
            .declare_token(keys.alive(Role::Coordinator, &format!("c{}", std::process::id())))
            .await
            .map_err(zerr("liveliness token"))?;
        Ok(Served {
            session,
            zenoh,
            events,
            run_pub,
            status,
            stop,
            _configs: configs,
            _status: status_q,
            _stop: stop_q,
            _token: token,
        })
    }
}

/// Every robot's config, on one queryable for the whole fleet.
async fn serve_configs(session: &zenoh::Session, fleet: &Fleet) -> Result<Queryable<()>, RunError> {
    let configs = fleet.robots.iter().map(|c| (c.id.clone(), c.encode()));
    config_queryable(session, &fleet.keys, configs.collect())
        .await
        .map_err(zerr("declaring the config queryable"))
}

/// `ppc/<fleet>/config/*` answering each of `configs` (robot id → encoded `RobotConfig`)
/// whose key the query intersects; a live run's and a replay's.
pub(crate) async fn config_queryable(
    session: &zenoh::Session,
    keys: &FleetKeys,
    configs: Vec<(String, Vec<u8>)>,
) -> zenoh::Result<Queryable<()>> {
    let configs: Arc<Vec<(String, Vec<u8>)>> = Arc::new(
        configs
            .into_iter()
            .map(|(id, bytes)| (keys.config(&id), bytes))
            .collect(),
    );
    session
        .declare_queryable(keys.every_config())
        .callback(move |query| {
            for (key, bytes) in configs.iter() {
                let matches = zenoh::key_expr::KeyExpr::try_from(key.as_str())
                    .is_ok_and(|k| query.key_expr().intersects(&k));
                if matches {
                    let reply = query.reply(key.clone(), bytes.clone());
                    if let Err(e) = zenoh::Wait::wait(reply.encoding(RobotConfig::encoding())) {
                        tracing::warn!("config reply: {e}");
                    }
                }
            }
        })
        .await
}

/// The status queryable, answering from `board`.
async fn serve_status(
    session: &zenoh::Session,
    keys: &FleetKeys,
    board: StatusBoard,
) -> Result<Queryable<()>, RunError> {
    status_queryable(session, keys, move || board.answer())
        .await
        .map_err(zerr("declaring the status queryable"))
}

/// `ppc/<fleet>/status` answering `answer()` as JSON; a live run's and a replay's.
pub(crate) async fn status_queryable(
    session: &zenoh::Session,
    keys: &FleetKeys,
    answer: impl Fn() -> Vec<u8> + Send + Sync + 'static,
) -> zenoh::Result<Queryable<()>> {
    session
        .declare_queryable(keys.status())
        .callback(move |query| {
            let reply = query.reply(query.key_expr().clone(), answer());
            let _ = zenoh::Wait::wait(reply.encoding(zenoh::bytes::Encoding::APPLICATION_JSON));
        })
        .await
}

/// A request to end the run now, as if its duration were over: set by the stop queryable,
/// read by the watch loop.
#[derive(Debug, Clone, Default)]
pub struct StopRequest(Arc<AtomicBool>);

impl StopRequest {
    /// Asks the run to end.
    pub fn request(&self) {
        self.0.store(true, Ordering::SeqCst);
    }

    /// Whether the run was asked to end.
    pub fn requested(&self) -> bool {
        self.0.load(Ordering::SeqCst)
    }
}

/// The answer to a stop request (JSON): accepted while a run is in progress.
pub fn stop_answer(board: &StatusBoard, stop: &StopRequest) -> serde_json::Value {
    let phase = board.phase();
    let (run_id, t) = board.run_and_t();
    let accepted = phase == "running";
    if accepted {
        stop.request();
    }
    serde_json::json!({
        "accepted": accepted,
        "run_id": run_id,
        "t": t,
        "phase": phase,
        "message": if accepted {
            format!("run {run_id} ends now, at t = {t:.3} s: summary and verdict follow")
        } else {
            format!("no run in progress (phase {phase}): nothing to stop")
        },
    })
}

/// The stop queryable: accepts the request while a run is in progress and says so.
async fn serve_stop(
    session: &zenoh::Session,
    keys: &FleetKeys,
    board: StatusBoard,
    stop: StopRequest,
) -> Result<Queryable<()>, RunError> {
    session
        .declare_queryable(keys.control_stop())
        .callback(move |query| {
            let answer = stop_answer(&board, &stop);
            if answer["accepted"] == true {
                tracing::info!("stop requested over Zenoh: {}", answer["message"]);
            }
            let _ = zenoh::Wait::wait(
                query
                    .reply(query.key_expr().clone(), answer.to_string())
                    .encoding(zenoh::bytes::Encoding::APPLICATION_JSON),
            );
        })
        .await
        .map_err(zerr("declaring the stop queryable"))
}

/// A publisher on `key` that blocks rather than drops.
async fn block_publisher(
    session: &zenoh::Session,
    key: String,
    encoding: zenoh::bytes::Encoding,
) -> zenoh::Result<Publisher<'static>> {
    session
        .declare_publisher(key)
        .encoding(encoding)
        .congestion_control(CongestionControl::Block)
        .await
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stop_is_accepted_only_while_a_run_is_in_progress() {
        let board = StatusBoard::waiting("demo");
        let stop = StopRequest::default();
        let a = stop_answer(&board, &stop);
        assert_eq!(a["accepted"], false, "{a}");
        assert!(!stop.requested(), "nothing to stop while waiting");
        board.running(9);
        let a = stop_answer(&board, &stop);
        assert_eq!(
            (a["accepted"].as_bool(), a["run_id"].as_u64()),
            (Some(true), Some(9))
        );
        assert!(stop.requested());
        board.done();
        assert_eq!(
            stop_answer(&board, &StopRequest::default())["accepted"],
            false
        );
    }
}
