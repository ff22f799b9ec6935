//! The fleet's node processes as the coordinator sees them: their liveliness tokens, and
//! ending a run on them.

use std::collections::BTreeSet;
use std::time::{Duration, Instant};

use protocol::{FleetKeys, Role, RunMsg, WireMessage};

/// The (role, id) of every liveliness token of the fleet now (the coordinator's own too).
pub async fn alive_nodes(
    session: &zenoh::Session,
    keys: &FleetKeys,
    timeout: Duration,
) -> BTreeSet<(Role, String)> {
    let mut alive = BTreeSet::new();
    if let Ok(replies) = session
        .liveliness()
        .get(keys.every_alive())
        .with(zenoh::handlers::FifoChannel::new(1 << 16))
        .timeout(timeout)
        .await
    {
        while let Ok(r) = replies.recv_async().await {
            if let Ok(s) = r.result() {
                if let Some((role, id)) = keys.parse_alive(s.key_expr().as_str()) {
                    alive.insert((role, id.to_string()));
                }
            }
        }
    }
    alive
}

/// Ends run `run_id` on the nodes: puts `Stop`, again every 100 ms, until the fleet's plant
/// and controller tokens are gone (nodes started with `--exit-on-stop` leave), or none has
/// left for 500 ms (nodes that stay for the next run), or `cap` has passed.
///
/// The session stays open meanwhile. Putting `Stop` once and closing the session at once
/// lost it in the send queue on a loaded machine: the nodes, in other processes, never
/// heard it and never exited.
pub async fn stop_nodes(
    session: &zenoh::Session,
    keys: &FleetKeys,
    run_pub: &zenoh::pubsub::Publisher<'_>,
    run_id: u64,
    cap: Duration,
) {
    let started = Instant::now();
    let mut last: Option<(usize, Instant)> = None;
    loop {
        let _ = run_pub.put(RunMsg::Stop { run_id }.encode()).await;
        let nodes = alive_nodes(session, keys, Duration::from_millis(300))
            .await
            .into_iter()
            .filter(|(role, _)| matches!(role, Role::Plant | Role::Controller))
            .count();
        if nodes == 0 {
            return;
        }
        match last {
            Some((n, since)) if n == nodes => {
                if since.elapsed() > Duration::from_millis(500) {
                    return;
                }
            }
            _ => last = Some((nodes, Instant::now())),
        }
        if started.elapsed() > cap {
            tracing::warn!(nodes, "nodes still alive after the run's stop");
            return;
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}
