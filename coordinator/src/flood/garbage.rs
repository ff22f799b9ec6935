//! The `garbage` phase's payloads: mutants of valid messages of every wire type (the fuzz
//! targets' seeds and mutator, [`crate::fuzzing`]), each with the encoding its selector byte
//! picks — its own type's, another type's, a wrong schema version or none — put in turn on
//! the fleet's loop keys: every robot's state, command and telemetry keys, every node's
//! batch keys (wildcard puts, delivered to every matching subscriber) and the events key.
//! Run control is left out on purpose: a mutant can be a well-formed `Start`, which is
//! forged run control (the access control's job, docs/reliability-security.md), not garbage.

use protocol::FleetKeys;
use zenoh::bytes::Encoding;

use crate::fuzzing::{wire_encodings, wire_seeds, Mutator};

/// The keys the garbage goes to, for `robots` of the fleet.
pub fn garbage_keys(keys: &FleetKeys, robots: &[String]) -> Vec<String> {
    let mut out: Vec<String> = robots
        .iter()
        .flat_map(|r| [keys.state(r), keys.cmd(r), keys.telemetry(r)])
        .collect();
    out.push(keys.batch_states());
    out.push(keys.batch_cmd("*", "*"));
    out.push(keys.batch_telemetry("*"));
    out.push(keys.events());
    out
}

/// An endless, deterministic stream of (key, encoding, payload) puts.
#[derive(Debug, Clone)]
pub struct Garbage {
    keys: Vec<String>,
    seeds: Vec<Vec<u8>>,
    encodings: [Encoding; 12],
    mutator: Mutator,
    n: usize,
}

impl Garbage {
    /// Garbage for `keys` (at least one), replayable from `seed`.
    pub fn new(keys: Vec<String>, seed: u64) -> Self {
        Self {
            keys,
            seeds: wire_seeds(),
            encodings: wire_encodings(),
            mutator: Mutator::new(seed),
            n: 0,
        }
    }

    /// The next put: keys in turn, each with a mutant of the next seed.
    pub fn next_put(&mut self) -> Option<(&str, Encoding, Vec<u8>)> {
        let key = self.keys.get(self.n % self.keys.len().max(1))?;
        let seed = &self.seeds[self.n % self.seeds.len()];
        let other = &self.seeds[(self.n / self.seeds.len()) % self.seeds.len()];
        self.n += 1;
        let data = self.mutator.mutate(seed, other);
        let (sel, payload) = data.split_first().map_or((0, &[][..]), |(s, p)| (*s, p));
        let enc = self.encodings[sel as usize % self.encodings.len()].clone();
        Some((key.as_str(), enc, payload.to_vec()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn keys() -> Vec<String> {
        let k = FleetKeys::new("soak").expect("fleet name");
        garbage_keys(&k, &["scara-1".into(), "omni-1".into()])
    }

    #[test]
    fn the_keys_are_the_robots_loop_keys_batches_and_events_never_run_control() {
        let k = keys();
        assert_eq!(k.len(), 2 * 3 + 4);
        assert!(
            k.contains(&"ppc/soak/robot/scara-1/cmd".to_string()),
            "{k:?}"
        );
        assert!(k.contains(&"ppc/soak/batch/*/state".to_string()), "{k:?}");
        assert!(k.contains(&"ppc/soak/batch/*/cmd/*".to_string()), "{k:?}");
        assert!(!k.iter().any(|k| k.ends_with("/run")), "{k:?}");
    }

    #[test]
    fn every_key_gets_garbage_in_turn_with_every_encoding_replayably() {
        let keys = keys();
        let (mut g, mut h) = (Garbage::new(keys.clone(), 7), Garbage::new(keys.clone(), 7));
        let mut encodings = std::collections::BTreeSet::new();
        for i in 0..1200 {
            let (key, enc, bytes) = g.next_put().expect("a put");
            assert_eq!(key, keys[i % keys.len()]);
            encodings.insert(enc.to_string());
            let (_, enc2, bytes2) = h.next_put().expect("a put");
            assert_eq!(
                (enc, bytes),
                (enc2, bytes2),
                "put {i} replays from the seed"
            );
        }
        assert_eq!(encodings.len(), 12, "every encoding is used: {encodings:?}");
    }
}
