//! Step 1, serving: the coordinator's Zenoh session, every robot's config on one queryable,
//! the status queryable, the events and run publishers, and the coordinator's liveliness.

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
    _configs: Queryable<()>,
    _status: Queryable<()>,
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
        let status_q = serve_status(&session, keys, status.clone()).await?;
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
            _configs: configs,
            _status: status_q,
            _token: token,
        })
    }
}

/// Every robot's config, on one queryable for the whole fleet.
async fn serve_configs(session: &zenoh::Session, fleet: &Fleet) -> Result<Queryable<()>, RunError> {
    let keys = &fleet.keys;
    let configs: Arc<Vec<(String, Vec<u8>)>> = Arc::new(
        fleet
            .robots
            .iter()
            .map(|c| (keys.config(&c.id), c.encode()))
            .collect(),
    );
    session
        .declare_queryable(keys.every_config())
        .callback(move |query| {
            for (key, bytes) in configs.iter() {
                let matches = zenoh::key_expr::KeyExpr::try_from(key.as_str())
                    .map(|k| query.key_expr().intersects(&k))
                    .unwrap_or(false);
                if matches {
                    if let Err(e) = zenoh::Wait::wait(
                        query
                            .reply(key.clone(), bytes.clone())
                            .encoding(RobotConfig::encoding()),
                    ) {
                        tracing::warn!("config reply: {e}");
                    }
                }
            }
        })
        .await
        .map_err(zerr("declaring the config queryable"))
}

/// The status queryable, answering from `board`.
async fn serve_status(
    session: &zenoh::Session,
    keys: &FleetKeys,
    board: StatusBoard,
) -> Result<Queryable<()>, RunError> {
    session
        .declare_queryable(keys.status())
        .callback(move |query| {
            let _ = zenoh::Wait::wait(
                query
                    .reply(query.key_expr().clone(), board.answer())
                    .encoding(zenoh::bytes::Encoding::APPLICATION_JSON),
            );
        })
        .await
        .map_err(zerr("declaring the status queryable"))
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
