//! The fleet-name rule: a replay never puts run markers on a live fleet's keys. Before it
//! declares anything it asks the fleet's liveliness tokens (`ppc/<name>/alive/**`) and its
//! status queryable (`ppc/<name>/status`); any answer means a fleet of that name is live,
//! and the replay refuses. It also refuses the recorded fleet's own name, whose nodes
//! started later would take the replayed `Start` for theirs.

use std::time::Duration;

use protocol::FleetKeys;

use super::ReplayError;

/// What answers for fleet `keys` within `timeout`: its liveliness tokens (`plant/plant-12`,
/// …) and `status` when the status queryable replied.
pub async fn live_answers(
    session: &zenoh::Session,
    keys: &FleetKeys,
    timeout: Duration,
) -> Vec<String> {
    let (alive, status) = tokio::join!(
        session
            .liveliness()
            .get(keys.every_alive())
            .timeout(timeout),
        session.get(keys.status()).timeout(timeout)
    );
    let mut what = Vec::new();
    if let Ok(replies) = alive {
        while let Ok(r) = replies.recv_async().await {
            if let Ok(s) = r.result() {
                let key = s.key_expr().as_str();
                match keys.parse_alive(key) {
                    Some((role, id)) => what.push(format!("{}/{id} alive", role.as_str())),
                    None => what.push(format!("{key} alive")),
                }
            }
        }
    }
    if let Ok(replies) = status {
        while let Ok(r) = replies.recv_async().await {
            if r.result().is_ok() {
                what.push(format!("{} answers", keys.status()));
            }
        }
    }
    what.sort();
    what.dedup();
    what
}

/// Refuses replaying fleet `recorded` as `name` when `name` is the recorded fleet's own or a
/// fleet of that name answers within `timeout`.
pub async fn check_name(
    session: &zenoh::Session,
    recorded: &str,
    keys: &FleetKeys,
    timeout: Duration,
) -> Result<(), ReplayError> {
    if keys.fleet() == recorded {
        return Err(ReplayError::SameName {
            name: recorded.to_string(),
        });
    }
    let what = live_answers(session, keys, timeout).await;
    if what.is_empty() {
        Ok(())
    } else {
        Err(ReplayError::Live {
            fleet: keys.fleet().to_string(),
            what,
        })
    }
}
