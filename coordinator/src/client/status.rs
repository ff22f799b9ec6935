//! `ppc status`: the coordinator's status queryable (`ppc/<fleet>/status`, served by
//! [`crate::session::status`]), printed as a table or as the JSON it answers.

use std::time::Duration;

use super::{Client, ClientError};
use crate::session::status::Status;
use crate::tui::{text_table, RobotRow};

/// What a missing status may mean.
const HINT: &str = "no coordinator of this fleet is reachable (check --fleet/PPC_FLEET and \
                    -e/PPC_CONNECT), or the access control refused the query";

/// The status answer, as JSON bytes.
pub fn fetch_raw(client: &Client, timeout: Duration) -> Result<Vec<u8>, ClientError> {
    client.query(&client.keys.status(), timeout, HINT)
}

/// The status, decoded.
pub fn fetch(client: &Client, timeout: Duration) -> Result<Status, ClientError> {
    decode(&client.keys.status(), &fetch_raw(client, timeout)?)
}

/// A status answer received on `key`, decoded.
pub fn decode(key: &str, bytes: &[u8]) -> Result<Status, ClientError> {
    serde_json::from_slice(bytes).map_err(|e| ClientError::Decode {
        key: key.to_string(),
        message: format!("not a status: {e}"),
    })
}

/// Every robot's row in the status.
pub fn rows(s: &Status) -> Vec<RobotRow> {
    s.robots
        .iter()
        .map(|r| RobotRow::of_stats(r, s.dt, r.saturation_share))
        .collect()
}

/// The status's first line: fleet, phase, run, progress.
pub fn head(s: &Status) -> String {
    format!(
        "fleet {}  phase {}  run {}  progress {:.0} %  t = {:.2}/{:.2} s  robots {}  events {}",
        s.fleet,
        s.phase,
        s.run_id,
        100.0 * s.progress,
        s.t,
        s.duration,
        s.robots.len(),
        s.events.len() as u64 + s.events_dropped
    )
}

/// The status as text: the head line, then the per-robot table.
pub fn text(s: &Status) -> String {
    format!("{}\n{}", head(s), text_table(&rows(s)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::session::status::StatusBoard;

    #[test]
    fn the_text_says_the_phase_and_lists_every_robot() {
        let b = StatusBoard::waiting("demo");
        b.timing(0.001, 10.0);
        b.running(7);
        let fleet = crate::fleet::Fleet::default_fleet().expect("demo fleet");
        let stats: Vec<_> = fleet
            .robots
            .iter()
            .filter_map(crate::summary::RobotTracker::new)
            .map(|t| t.stats.clone())
            .collect();
        b.progress(40, 4.0, stats.clone());
        let s = decode("k", &b.answer()).expect("decodes");
        let t = text(&s);
        assert!(
            t.starts_with("fleet demo  phase running  run 7  progress 40 %"),
            "{t}"
        );
        for st in &stats {
            assert!(
                t.contains(&format!("\n{}", st.robot)),
                "{} in {t}",
                st.robot
            );
        }
        assert!(
            decode("k", b"{}").is_err(),
            "a status has a fleet and a phase"
        );
    }
}
