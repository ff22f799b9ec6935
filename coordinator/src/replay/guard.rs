//! The fleet-name rule: a replay never puts run markers on a live fleet's keys. Before it
//! declares anything it asks the fleet's liveliness tokens (`ppc/<name>/alive/**`) and its
//! status queryable (`ppc/<name>/status`); any answer means a fleet of that name is live,
//! and the replay refuses. It also refuses the recorded fleet's own name, whose nodes
//! started later would take the replayed `Start` for theirs.

use std::time::Duration;

use protocol::FleetKeys;

use super::ReplayError;

/// What answers for fleet `keys` within `timeout`: the status queryable (first, when it
/// replied) and the liveliness tokens (`plant/scara-1 alive`, …).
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
    let mut tokens = Vec::new();
    if let Ok(replies) = alive {
        while let Ok(r) = replies.recv_async().await {
            if let Ok(s) = r.result() {
                let key = s.key_expr().as_str();
                match keys.parse_alive(key) {
                    Some((role, id)) => tokens.push(format!("{}/{id} alive", role.as_str())),
                    None => tokens.push(format!("{key} alive")),
                }
            }
        }
    }
    let mut what = Vec::new();
    if let Ok(replies) = status {
        while let Ok(r) = replies.recv_async().await {
            if r.result().is_ok() && what.is_empty() {
                what.push(format!("{} answers", keys.status()));
            }
        }
    }
    tokens.sort();
    tokens.dedup();
    what.extend(tokens);
    what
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
