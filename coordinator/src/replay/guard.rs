//! The fleet-name rule: a replay never puts run markers on a live fleet's keys. Before it
//! declares anything it asks the fleet's liveliness tokens (`ppc/<name>/alive/**`) and its
//! status queryable (`ppc/<name>/status`); any answer means a fleet of that name is live,
//! and the replay refuses. It also refuses the recorded fleet's own name, whose nodes
//! started later would take the replayed `Start` for theirs.

use std::collections::BTreeSet;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use protocol::FleetKeys;
use zenoh::sample::SampleKind;

use super::error::zerr;
use super::ReplayError;

/// What answers for fleet `keys` within `window`: the status queryable (first, when it
/// replied) and the liveliness tokens (`plant/scara-1 alive`, …). It listens for the whole
/// window — a liveliness subscriber with history, and the status asked again every 300 ms —
/// because the peers of a fleet reached through one endpoint connect to this session one by
/// one (gossip), and a single query would miss those not connected yet.
pub async fn live_answers(
    session: &zenoh::Session,
    keys: &FleetKeys,
    window: Duration,
) -> Result<Vec<String>, ReplayError> {
    let tokens: Arc<Mutex<BTreeSet<String>>> = Arc::default();
    let seen = tokens.clone();
    let k = keys.clone();
    let sub = session
        .liveliness()
        .declare_subscriber(keys.every_alive())
        .history(true)
        .callback(move |s| {
            let key = s.key_expr().as_str();
            let name = match k.parse_alive(key) {
                Some((role, id)) => format!("{}/{id} alive", role.as_str()),
                None => format!("{key} alive"),
            };
            if s.kind() == SampleKind::Put {
                seen.lock().unwrap_or_else(|e| e.into_inner()).insert(name);
            }
        })
        .await
        .map_err(zerr("subscribing to the fleet's liveliness tokens"))?;
    let until = Instant::now() + window;
    let mut status = false;
    while !status && Instant::now() < until {
        let left = until.saturating_duration_since(Instant::now());
        status = status_answers(session, keys, left.min(Duration::from_millis(300))).await;
    }
    tokio::time::sleep(until.saturating_duration_since(Instant::now())).await;
    drop(sub);
    let mut what: Vec<String> = status
        .then(|| format!("{} answers", keys.status()))
        .into_iter()
        .collect();
    what.extend(
        tokens
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .iter()
            .cloned(),
    );
    Ok(what)
}

/// Whether the fleet's status queryable answers within `timeout`.
async fn status_answers(session: &zenoh::Session, keys: &FleetKeys, timeout: Duration) -> bool {
    let started = Instant::now();
    let mut answered = false;
    if let Ok(replies) = session.get(keys.status()).timeout(timeout).await {
        while let Ok(r) = replies.recv_async().await {
            answered |= r.result().is_ok();
        }
    }
    // an unanswered query may end before its timeout: do not ask again at once
    tokio::time::sleep(timeout.saturating_sub(started.elapsed())).await;
    answered
}

/// At most [`NAMED`] answers, then how many more.
fn shorten(mut what: Vec<String>) -> Vec<String> {
    if what.len() > NAMED {
        let more = what.len() - NAMED;
        what.truncate(NAMED);
        what.push(format!("and {more} more"));
    }
    what
}

/// How many answers a refusal names.
pub const NAMED: usize = 6;

/// Refuses replaying fleet `recorded` as `name` when `name` is the recorded fleet's own or a
/// fleet of that name answers within `timeout` (the whole of which it listens).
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
    let what = live_answers(session, keys, timeout).await?;
    if what.is_empty() {
        Ok(())
    } else {
        Err(ReplayError::Live {
            fleet: keys.fleet().to_string(),
            what: shorten(what),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_refusal_names_the_first_answers_and_counts_the_rest() {
        let what: Vec<String> = (0..9).map(|i| format!("plant/r{i} alive")).collect();
        let short = shorten(what);
        assert_eq!(short.len(), NAMED + 1);
        assert_eq!(short[NAMED], "and 3 more");
        assert_eq!(shorten(vec!["a".into()]), ["a"]);
    }
}
