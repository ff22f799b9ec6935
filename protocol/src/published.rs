//! What a node handed to Zenoh in a run, per key: the count the coordinator checks its
//! recording against ("recorded = published"). Each loop and monitoring publisher of a
//! node counts its puts in [`PutCounts`] (the node runtime's `CountedPublisher`), and among
//! them its re-sends: a put that repeats a message already put (a lockstep plant's re-send of
//! an unanswered state, a controller's cached answer to one). A re-send is a transport event,
//! not a new tick: the recording holds each (robot, kind, seq) once, so a key's recording is
//! complete when it holds `keys − resent` messages, no fewer and no more. When the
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
    /// Messages handed to Zenoh, per key expression (re-sends included).
    pub keys: BTreeMap<String, u64>,
    /// Of those, the re-sends per key expression (absent: none): puts that repeat a message
    /// already put, never recorded again.
    pub resent: BTreeMap<String, u64>,
}

impl PublishedMsg {
    /// The messages of `key` its recording should hold: each put once, re-sends not again.
    pub fn expected(&self, key: &str) -> u64 {
        let puts = self.keys.get(key).copied().unwrap_or(0);
        puts.saturating_sub(self.resent.get(key).copied().unwrap_or(0))
    }
}

impl WireMessage for PublishedMsg {
    const TYPE: &'static str = "Published";
    /// v2: `resent`.
    const VERSION: u32 = 2;
    const FORMAT: Format = Format::Postcard;
}

/// Per-key put and re-send counters of one node, reset at each run's start.
#[derive(Debug, Default)]
pub struct PutCounts {
    keys: Mutex<BTreeMap<String, Arc<AtomicU64>>>,
    resent: Mutex<BTreeMap<String, Arc<AtomicU64>>>,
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

    /// The put counter of `key` (one per key, shared by every publisher on it).
    pub fn counter(&self, key: &str) -> Arc<AtomicU64> {
        let mut m = self.keys.lock().unwrap_or_else(|e| e.into_inner());
        m.entry(key.to_string()).or_default().clone()
    }

    /// The re-send counter of `key` (a re-send also counts as a put on [`Self::counter`]).
    pub fn resent_counter(&self, key: &str) -> Arc<AtomicU64> {
        let mut m = self.resent.lock().unwrap_or_else(|e| e.into_inner());
        m.entry(key.to_string()).or_default().clone()
    }

    /// Sets every counter to 0 (a new run).
    pub fn reset(&self) {
        for map in [&self.keys, &self.resent] {
            let m = map.lock().unwrap_or_else(|e| e.into_inner());
            m.values().for_each(|c| c.store(0, Ordering::Relaxed));
        }
    }

    /// The report of run `run_id` for `robots`: the counters now (keys never put: 0; keys
    /// never re-sent are left out of `resent`).
    pub fn report(&self, node: &str, run_id: u64, robots: Vec<String>) -> PublishedMsg {
        let read = |map: &Mutex<BTreeMap<String, Arc<AtomicU64>>>| {
            let m = map.lock().unwrap_or_else(|e| e.into_inner());
            m.iter()
                .map(|(k, c)| (k.clone(), c.load(Ordering::Relaxed)))
                .collect::<BTreeMap<_, _>>()
        };
        let mut resent = read(&self.resent);
        resent.retain(|_, n| *n > 0);
        PublishedMsg {
            node: node.to_string(),
            run_id,
            robots,
            keys: read(&self.keys),
            resent,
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
        c.resent_counter("ppc/f/robot/b/state")
            .fetch_add(2, Ordering::Relaxed);
        let r = c.report("plant-1", 7, vec!["a".into(), "b".into()]);
        assert_eq!(r.keys["ppc/f/robot/a/state"], 3);
        assert_eq!(r.keys["ppc/f/robot/b/state"], 5);
        assert_eq!(r.resent.len(), 1, "keys never re-sent are left out");
        assert_eq!(r.expected("ppc/f/robot/b/state"), 3, "each tick once");
        assert_eq!(r.expected("ppc/f/robot/a/state"), 3);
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
