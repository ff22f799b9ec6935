//! Recorded = published: the nodes' own end-of-run counts of what they put on each key
//! ([`protocol::PublishedMsg`]) against what the recorder wrote, per key. A flight recorder
//! that lost messages says which and how many.

use serde::{Deserialize, Serialize};

use super::RecordStats;
use protocol::PublishedMsg;

/// A key on which fewer messages were written than published.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Missing {
    /// The key expression.
    pub key: String,
    /// Messages its nodes published.
    pub published: u64,
    /// Messages the recorder wrote.
    pub written: u64,
}

/// The check of one run's recording against its nodes' counts.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Completeness {
    /// The nodes that reported.
    pub nodes: Vec<String>,
    /// Robots no node reported for (their messages are not checked).
    pub unreported_robots: Vec<String>,
    /// Messages published on the reported keys.
    pub published: u64,
    /// Messages written on those keys.
    pub written: u64,
    /// Keys with fewer written than published.
    pub missing: Vec<Missing>,
}

impl Completeness {
    /// Whether every reported message was recorded and every robot was reported.
    pub fn complete(&self) -> bool {
        self.missing.is_empty() && self.unreported_robots.is_empty()
    }
}

/// Checks `stats` against the `reports` of run `run_id` (others are ignored) for `robots`;
/// fills each reported channel's `published` count.
pub fn check(
    stats: &mut RecordStats,
    reports: &[PublishedMsg],
    run_id: u64,
    robots: &[String],
) -> Completeness {
    let mut c = Completeness::default();
    let mut published = std::collections::BTreeMap::<&str, u64>::new();
    for r in reports.iter().filter(|r| r.run_id == run_id) {
        c.nodes.push(r.node.clone());
        for (k, n) in &r.keys {
            *published.entry(k.as_str()).or_default() += n;
        }
    }
    c.unreported_robots = robots
        .iter()
        .filter(|id| {
            !reports
                .iter()
                .any(|r| r.run_id == run_id && r.robots.contains(id))
        })
        .cloned()
        .collect();
    for (key, n) in published {
        let ch = stats.channels.entry(key.to_string()).or_default();
        ch.published = Some(n);
        c.published += n;
        c.written += ch.written.min(n);
        if ch.written < n {
            c.missing.push(Missing {
                key: key.to_string(),
                published: n,
                written: ch.written,
            });
        }
    }
    c
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::ChannelCounts;

    fn report(node: &str, run_id: u64, robots: &[&str], keys: &[(&str, u64)]) -> PublishedMsg {
        PublishedMsg {
            node: node.into(),
            run_id,
            robots: robots.iter().map(|r| r.to_string()).collect(),
            keys: keys.iter().map(|(k, n)| (k.to_string(), *n)).collect(),
        }
    }

    fn stats(written: &[(&str, u64)]) -> RecordStats {
        let mut s = RecordStats::default();
        for (k, n) in written {
            s.channels.insert(
                k.to_string(),
                ChannelCounts {
                    received: *n,
                    written: *n,
                    ..ChannelCounts::default()
                },
            );
        }
        s
    }

    #[test]
    fn a_key_written_short_of_its_count_is_named_and_other_runs_are_ignored() {
        let mut s = stats(&[("k/a/state", 10), ("k/a/cmd", 9)]);
        let reports = [
            report("plant-1", 5, &["a"], &[("k/a/state", 10)]),
            report(
                "controller-2",
                5,
                &["a"],
                &[("k/a/cmd", 10), ("k/a/tel", 0)],
            ),
            report("plant-1", 4, &["a"], &[("k/a/state", 99)]),
        ];
        let c = check(&mut s, &reports, 5, &["a".into(), "b".into()]);
        assert_eq!(c.nodes, ["plant-1", "controller-2"]);
        assert_eq!(c.unreported_robots, ["b"]);
        assert_eq!((c.published, c.written), (20, 19));
        assert_eq!(
            c.missing,
            [Missing {
                key: "k/a/cmd".into(),
                published: 10,
                written: 9
            }]
        );
        assert!(!c.complete());
        assert_eq!(s.channels["k/a/state"].published, Some(10));
        assert_eq!(s.channels["k/a/tel"].published, Some(0));
    }

    #[test]
    fn every_message_written_is_complete() {
        let mut s = stats(&[("k/a/state", 3)]);
        let c = check(
            &mut s,
            &[report("p", 1, &["a"], &[("k/a/state", 3)])],
            1,
            &["a".into()],
        );
        assert!(c.complete());
        assert_eq!((c.published, c.written), (3, 3));
    }
}
