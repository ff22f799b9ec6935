//! Recorded = published: the nodes' own end-of-run counts of what they put on each key
//! ([`protocol::PublishedMsg`]) against what the recorder wrote, per key. A re-send (a
//! lockstep plant's repeated state, a controller's cached answer to it) is a transport event,
//! not a tick: the nodes count it apart and the recording holds each message once, so a key
//! is complete when exactly `puts − re-sends` were written. Fewer is a loss (the flight
//! recorder says which key and how many); more is a tick recorded twice or a message no node
//! says it published (a forged one), and fails the check as well.

use serde::{Deserialize, Serialize};

use super::RecordStats;
use protocol::PublishedMsg;

/// A key whose written count is not what its nodes published.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Missing {
    /// The key expression.
    pub key: String,
    /// Messages its nodes published once (their puts less their re-sends): what the
    /// recording should hold.
    pub published: u64,
    /// Of its nodes' puts, the re-sends (not recorded again).
    #[serde(default)]
    pub resent: u64,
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
    /// Messages published once on the reported keys (re-sends not counted).
    pub published: u64,
    /// Re-sends on those keys.
    #[serde(default)]
    pub resent: u64,
    /// Messages written on those keys (at most `published` per key).
    pub written: u64,
    /// Keys with fewer written than published.
    pub missing: Vec<Missing>,
    /// Keys with more written than published: a message recorded twice, or one no node
    /// published.
    #[serde(default)]
    pub surplus: Vec<Missing>,
}

impl Completeness {
    /// Whether every reported message was recorded once, nothing else was on those keys, and
    /// every robot was reported.
    pub fn complete(&self) -> bool {
        self.missing.is_empty() && self.surplus.is_empty() && self.unreported_robots.is_empty()
    }
}

/// Checks `stats` against the `reports` of run `run_id` (others are ignored) for `robots`;
/// fills each reported channel's `published` and `resent` counts.
pub fn check(
    stats: &mut RecordStats,
    reports: &[PublishedMsg],
    run_id: u64,
    robots: &[String],
) -> Completeness {
    let mut c = Completeness::default();
    let mut published = std::collections::BTreeMap::<&str, (u64, u64)>::new();
    for r in reports.iter().filter(|r| r.run_id == run_id) {
        c.nodes.push(r.node.clone());
        for k in r.keys.keys() {
            let e = published.entry(k.as_str()).or_default();
            e.0 += r.expected(k);
            e.1 += r.resent.get(k).copied().unwrap_or(0);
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
    for (key, (n, resent)) in published {
        let ch = stats.channels.entry(key.to_string()).or_default();
        ch.published = Some(n);
        ch.resent = (resent > 0).then_some(resent);
        c.published += n;
        c.resent += resent;
        c.written += ch.written.min(n);
        let row = Missing {
            key: key.to_string(),
            published: n,
            resent,
            written: ch.written,
        };
        match ch.written.cmp(&n) {
            std::cmp::Ordering::Less => c.missing.push(row),
            std::cmp::Ordering::Greater => c.surplus.push(row),
            std::cmp::Ordering::Equal => {}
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
            resent: Default::default(),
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
                resent: 0,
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

    #[test]
    fn re_sends_are_expected_once_and_a_tick_written_twice_fails() {
        let mut r = report("p", 1, &["a"], &[("k/a/state", 1002), ("k/a/cmd", 1001)]);
        r.resent.insert("k/a/state".into(), 1);
        // each tick once: complete, the re-send counted
        let mut s = stats(&[("k/a/state", 1001), ("k/a/cmd", 1001)]);
        let c = check(&mut s, std::slice::from_ref(&r), 1, &["a".into()]);
        assert!(c.complete(), "{c:?}");
        assert_eq!((c.published, c.resent, c.written), (2002, 1, 2002));
        assert_eq!(s.channels["k/a/state"].resent, Some(1));
        assert_eq!(s.channels["k/a/cmd"].resent, None);
        // the re-send recorded as a second message: a surplus, not complete
        let mut s = stats(&[("k/a/state", 1002), ("k/a/cmd", 1001)]);
        let c = check(&mut s, std::slice::from_ref(&r), 1, &["a".into()]);
        assert!(!c.complete());
        assert!(c.missing.is_empty());
        assert_eq!(
            c.surplus,
            [Missing {
                key: "k/a/state".into(),
                published: 1001,
                resent: 1,
                written: 1002
            }]
        );
    }
}
