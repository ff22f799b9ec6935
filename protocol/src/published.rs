//! What a node handed to Zenoh in a run, per key: the count the coordinator checks its
//! recording against ("recorded = published"). Each loop and monitoring publisher of a
//! node counts its puts in [`PutCounts`] (the node runtime's `CountedPublisher`); when the
//! node's part of a run is over (a plant-sim's last tick, sent after everything its outbox queued; a controller's answer to the last
//! tick), it publishes one [`PublishedMsg`] on `ppc/<fleet>/published/<node>`.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

use serde::{Deserialize, Serialize};

use crate::codec::{Format, WireMessage};

/// A node → coordinator report: the messages it published in run `run_id`, per key.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct PublishedMsg {
    /// The node (`--node-id`, default `plant-<pid>`, `controller-<pid>`).
    pub node: String,
    /// The run counted.
    pub run_id: u64,
    /// The robots whose messages this node publishes.
    pub robots: Vec<String>,
    /// Messages handed to Zenoh, per key expression.
    pub keys: BTreeMap<String, u64>,
}

impl WireMessage for PublishedMsg {
    const TYPE: &'static str = "Published";
    const VERSION: u32 = 1;
    const FORMAT: Format = Format::Postcard;
}

/// Per-key put counters of one node, reset at each run's start.
#[derive(Debug, Default)]
pub struct PutCounts {
    keys: Mutex<BTreeMap<String, Arc<AtomicU64>>>,
    run: Mutex<Option<u64>>,
}

impl PutCounts {
    /// Starts counting run `run_id`: the counters go to 0 unless they already count it
    /// (so the first of a node's threads to see a new run resets, and no other).
    pub fn begin_run(&self, run_id: u64) {
        let mut run = self.run.lock().unwrap_or_else(|e| e.into_inner());
        if *run != Some(run_id) {
            *run = Some(run_id);
            self.reset();
        }
    }

    /// The counter of `key` (one per key, shared by every publisher on it).
    pub fn counter(&self, key: &str) -> Arc<AtomicU64> {
        let mut m = self.keys.lock().unwrap_or_else(|e| e.into_inner());
        m.entry(key.to_string()).or_default().clone()
    }

    /// Sets every counter to 0 (a new run).
    pub fn reset(&self) {
        let m = self.keys.lock().unwrap_or_else(|e| e.into_inner());
        m.values().for_each(|c| c.store(0, Ordering::Relaxed));
    }

    /// The report of run `run_id` for `robots`: the counters now (keys never put: 0).
    pub fn report(&self, node: &str, run_id: u64, robots: Vec<String>) -> PublishedMsg {
        let m = self.keys.lock().unwrap_or_else(|e| e.into_inner());
        PublishedMsg {
            node: node.to_string(),
            run_id,
            robots,
            keys: m
                .iter()
                .map(|(k, c)| (k.clone(), c.load(Ordering::Relaxed)))
                .collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counters_are_per_key_shared_and_reset_per_run() {
        let c = PutCounts::default();
        let a = c.counter("ppc/f/robot/a/state");
        let a2 = c.counter("ppc/f/robot/a/state");
        let b = c.counter("ppc/f/robot/b/state");
        a.fetch_add(2, Ordering::Relaxed);
        a2.fetch_add(1, Ordering::Relaxed);
        b.fetch_add(5, Ordering::Relaxed);
        let r = c.report("plant-1", 7, vec!["a".into(), "b".into()]);
        assert_eq!(r.keys["ppc/f/robot/a/state"], 3);
        assert_eq!(r.keys["ppc/f/robot/b/state"], 5);
        assert_eq!(r.run_id, 7);
        let back = PublishedMsg::decode_wire(&PublishedMsg::wire_encoding(), &r.encode()).unwrap();
        assert_eq!(back, r);
        c.reset();
        assert!(c
            .report("plant-1", 8, vec![])
            .keys
            .values()
            .all(|n| *n == 0));
        c.begin_run(9);
        a.fetch_add(4, Ordering::Relaxed);
        c.begin_run(9); // the same run again: no reset
        assert_eq!(
            c.report("plant-1", 9, vec![]).keys["ppc/f/robot/a/state"],
            4
        );
        c.begin_run(10);
        assert_eq!(
            c.report("plant-1", 10, vec![]).keys["ppc/f/robot/a/state"],
            0
        );
    }
}
