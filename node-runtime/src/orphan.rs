//! Nodes spawned by a coordinator must not outlive it: with `--orphan-timeout S` a node
//! shuts down once no coordinator of its fleet has held a liveliness token for S seconds.
//! The grace leaves room for a new coordinator to attach to a run in progress (a killed
//! coordinator restarted within S seconds finds its nodes still running).

use std::time::{Duration, Instant};

use crate::node::Shutdown;
use protocol::{FleetKeys, Role};

/// How often the coordinator's token is looked for.
const PROBE_EVERY: Duration = Duration::from_millis(1000);

/// Whether some coordinator of the fleet holds a liveliness token now.
async fn coordinator_alive(session: &zenoh::Session, keys: &FleetKeys) -> bool {
    let key = keys.alive(Role::Coordinator, "*");
    let Ok(replies) = session
        .liveliness()
        .get(key)
        .timeout(Duration::from_millis(500))
        .await
    else {
        return true; // the query itself failed: no evidence the coordinator is gone
    };
    while let Ok(r) = replies.recv_async().await {
        if r.result().is_ok() {
            return true;
        }
    }
    false
}

/// Spawns (on the current tokio runtime) a task that triggers `shutdown` once no
/// coordinator token was seen for `grace`.
pub fn exit_when_orphaned(
    session: zenoh::Session,
    keys: FleetKeys,
    grace: Duration,
    shutdown: Shutdown,
) {
    tokio::spawn(async move {
        let mut last_seen = Instant::now();
        loop {
            tokio::select! {
                _ = shutdown.wait() => return,
                _ = tokio::time::sleep(PROBE_EVERY) => {}
            }
            if coordinator_alive(&session, &keys).await {
                last_seen = Instant::now();
            } else if last_seen.elapsed() > grace {
                tracing::warn!(
                    fleet = keys.fleet(),
                    grace_s = grace.as_secs_f64(),
                    "no coordinator for the grace period: exiting (--orphan-timeout)"
                );
                shutdown.trigger();
                return;
            }
        }
    });
}
