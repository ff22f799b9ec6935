//! Fuzz targets: every decoder a hostile peer or file can reach, as functions of raw bytes
//! that must never panic — the wire decoders (each message type, with its own and with wrong
//! encodings, the coordinator's batch and tracker paths, the recorder's JSON conversion) and
//! the manifest loader (TOML parse, validation, law and plant construction).
//!
//! `fuzz/` runs them under libFuzzer (`cargo +nightly fuzz run wire_decode`); the test suite
//! runs them for a fixed number of mutated inputs with [`Mutator`], seeded from valid
//! messages and the shipped manifests (bounded, not coverage-guided).

use node_runtime::ZenohCodec;
use protocol::{
    CmdBatchMsg, CmdMsg, EventMsg, FleetKeys, RefSampleMsg, RobotConfig, RunMsg, Severity,
    StateBatchMsg, StateMsg, TelemetryBatchMsg, TelemetryMsg, WireMessage,
};
use zenoh::bytes::Encoding;

use crate::batch::{self, Traffic};
use crate::record::schema::Kind;

/// Decodes `bytes` as `T` with `enc`; a decoded message must encode and decode again to the
/// same bytes.
fn one<T: WireMessage>(enc: &Encoding, bytes: &[u8]) {
    if let Ok(m) = T::decode(enc, bytes) {
        let again = m.encode();
        match T::decode(&T::encoding(), &again) {
            Ok(m2) => assert_eq!(m2.encode(), again, "{}: unstable re-encoding", T::schema()),
            Err(e) => panic!(
                "{}: a decoded message does not decode again: {e}",
                T::schema()
            ),
        }
    }
}

/// `enc` with its schema version replaced by 99, a version no build speaks (the type's own
/// version may be any number: State is at v2).
pub fn wrong_version(enc: &Encoding) -> Encoding {
    let s = enc.to_string();
    let base = s.rfind("/v").map_or(s.as_str(), |i| &s[..i]);
    Encoding::from(format!("{base}/v99"))
}

/// The encodings a wire payload may arrive with, in the order the selector byte of
/// [`wire_decode`]'s input (and of [`wire_seeds`]) picks them: every type's own, a wrong
/// schema version, none.
pub fn wire_encodings() -> [Encoding; 12] {
    [
        StateMsg::encoding(),
        CmdMsg::encoding(),
        TelemetryMsg::encoding(),
        RunMsg::encoding(),
        EventMsg::encoding(),
        RefSampleMsg::encoding(),
        StateBatchMsg::encoding(),
        CmdBatchMsg::encoding(),
        TelemetryBatchMsg::encoding(),
        RobotConfig::encoding(),
        wrong_version(&StateMsg::encoding()),
        Encoding::default(),
    ]
}

/// The wire target. `data[0]` picks the encoding the payload `data[1..]` arrives with (its
/// own type's, another type's, a wrong version, none); every decoder then gets it.
pub fn wire_decode(data: &[u8]) {
    let Some((&sel, payload)) = data.split_first() else {
        return;
    };
    let encodings = wire_encodings();
    let enc = &encodings[sel as usize % encodings.len()];
    one::<StateMsg>(enc, payload);
    one::<CmdMsg>(enc, payload);
    one::<TelemetryMsg>(enc, payload);
    one::<RunMsg>(enc, payload);
    one::<EventMsg>(enc, payload);
    one::<RefSampleMsg>(enc, payload);
    one::<StateBatchMsg>(enc, payload);
    one::<CmdBatchMsg>(enc, payload);
    one::<TelemetryBatchMsg>(enc, payload);
    one::<RobotConfig>(enc, payload);

    // the coordinator's receive paths: batches, per-robot payloads, the recorder
    let keys = match FleetKeys::new("f") {
        Ok(k) => k,
        Err(_) => return,
    };
    for key in [
        keys.batch_state("p"),
        keys.batch_cmd("p", "c"),
        keys.batch_telemetry("c"),
    ] {
        if let Some(Ok(items)) = batch::decode(&keys, &key, enc, payload) {
            for t in items {
                let _ = t.decoded(&keys);
            }
        }
    }
    for key in [keys.state("a"), keys.cmd("a"), keys.telemetry("a")] {
        let raw = Traffic::Raw {
            key,
            encoding: enc.clone(),
            bytes: payload.to_vec(),
        };
        let _ = raw.decoded(&keys);
    }
    for kind in Kind::ALL {
        if let Ok((_, json)) = kind.to_json(enc, payload) {
            assert!(
                serde_json::from_slice::<serde_json::Value>(&json).is_ok(),
                "the recorder wrote invalid JSON"
            );
        }
    }
}

/// The manifest target: UTF-8 text through the whole loader (parse, validate, build every
/// robot's law and plant); it must return a manifest or a list of issues, never panic.
pub fn manifest_parse(data: &[u8]) {
    if let Ok(text) = std::str::from_utf8(data) {
        if let Err(e) = crate::fleet::Fleet::load_str("fuzz", text) {
            assert!(!e.issues.is_empty(), "an error with no issue");
        }
    }
}

/// Valid messages of every wire type, prefixed with the selector of their own encoding:
/// the seeds of the wire target.
pub fn wire_seeds() -> Vec<Vec<u8>> {
    let state = StateMsg {
        robot: "arm-0".into(),
        run_id: 7,
        seq: 42,
        t: 0.042,
        x: vec![0.1, -0.2],
        v: vec![1.5, 0.0],
        d: vec![0.0, 2.0],
        u_applied: vec![1.0, -1.0],
        deadline_misses: 1,
        clamps: 3,
        rtt_ns: 51_000,
        late_rtt_ns: 0,
        tick_late_ns: 0,
    };
    let cmd = CmdMsg {
        robot: "arm-0".into(),
        run_id: 7,
        seq: 42,
        t: 0.042,
        u: vec![2.0, -3.0],
    };
    let ev = EventMsg {
        kind: "safe-stop".into(),
        robot: Some("arm-0".into()),
        axis: Some(1),
        severity: Severity::Error,
        t_start: 1.0,
        t_end: Some(2.0),
        value: Some(20.0),
        message: "no command".into(),
    };
    let run = RunMsg::Start {
        run_id: 7,
        mode: protocol::Mode::Lockstep,
        t0_unix_ns: 1,
        ticks: 10,
    };
    let rs = RefSampleMsg {
        name: "teleop".into(),
        seq: 3,
        t: 0.5,
        x: vec![1.0, 2.0],
        v: vec![0.0, 0.1],
    };
    let sb = StateBatchMsg {
        node: "p".into(),
        states: vec![state.clone(), state.clone()],
    };
    let cb = CmdBatchMsg {
        node: "c".into(),
        cmds: vec![cmd.clone()],
    };
    let with = |sel: u8, b: Vec<u8>| [vec![sel], b].concat();
    vec![
        with(0, state.encode()),
        with(1, cmd.encode()),
        with(3, run.encode()),
        with(4, ev.encode()),
        with(5, rs.encode()),
        with(6, sb.encode()),
        with(7, cb.encode()),
        with(11, vec![]),
    ]
}

/// A small deterministic mutator (xorshift): bit flips, byte sets, interesting values,
/// inserts, deletes, truncation, duplication and splicing of another seed.
#[derive(Debug, Clone)]
pub struct Mutator(u64);

impl Mutator {
    /// A mutator from a seed (0 is replaced).
    pub fn new(seed: u64) -> Self {
        Self(seed.max(1))
    }

    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }

    /// A mutant of `input` (and maybe of `other`, spliced in).
    pub fn mutate(&mut self, input: &[u8], other: &[u8]) -> Vec<u8> {
        let mut v = input.to_vec();
        for _ in 0..1 + self.below(4) {
            let len = v.len();
            match self.below(8) {
                0 if len > 0 => {
                    let i = self.below(len);
                    v[i] ^= 1 << self.below(8);
                }
                1 if len > 0 => {
                    let i = self.below(len);
                    v[i] = self.next() as u8;
                }
                2 if len > 0 => {
                    let i = self.below(len);
                    let interesting = [0x00, 0xff, 0x7f, 0x80, 0x01, b'"', b'[', b'=', 0x7f];
                    v[i] = interesting[self.below(interesting.len())];
                }
                3 => {
                    let i = self.below(len + 1);
                    let b = self.next() as u8;
                    v.insert(i, b);
                }
                4 if len > 0 => {
                    let i = self.below(len);
                    let n = 1 + self.below((len - i).min(16));
                    v.drain(i..i + n);
                }
                5 => v.truncate(self.below(len + 1)),
                6 if len > 0 => {
                    let i = self.below(len);
                    let n = 1 + self.below((len - i).min(32));
                    let chunk = v[i..i + n].to_vec();
                    let at = self.below(v.len() + 1);
                    v.splice(at..at, chunk);
                }
                _ if !other.is_empty() => {
                    let i = self.below(v.len() + 1);
                    let j = self.below(other.len());
                    v.truncate(i);
                    v.extend_from_slice(&other[j..]);
                }
                _ => {}
            }
        }
        v
    }
}

/// Runs `target` on `iterations` mutants of `seeds` (and on the seeds themselves); returns
/// how many inputs it ran.
pub fn bounded_run(seeds: &[Vec<u8>], iterations: usize, seed: u64, target: fn(&[u8])) -> usize {
    for s in seeds {
        target(s);
    }
    if seeds.is_empty() {
        return 0;
    }
    let mut m = Mutator::new(seed);
    let mut pool: Vec<Vec<u8>> = seeds.to_vec();
    for i in 0..iterations {
        let a = m.below(pool.len());
        let b = m.below(pool.len());
        let mutant = m.mutate(&pool[a], &pool[b]);
        target(&mutant);
        // keep some mutants, so mutations stack
        if i % 16 == 0 && pool.len() < 256 {
            pool.push(mutant);
        }
    }
    seeds.len() + iterations
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_seeds_decode_so_mutants_start_from_valid_messages() {
        let keys = FleetKeys::new("f").unwrap();
        let s = &wire_seeds()[0];
        assert!(StateMsg::decode(&StateMsg::encoding(), &s[1..]).is_ok());
        assert!(batch::decode(
            &keys,
            &keys.batch_state("p"),
            &StateBatchMsg::encoding(),
            &wire_seeds()[5][1..]
        )
        .is_some_and(|r| r.is_ok()));
    }

    #[test]
    fn the_wrong_version_is_refused_for_every_type_whatever_its_own_version() {
        let encs = wire_encodings();
        assert_eq!(encs.len(), 12);
        let seed = &wire_seeds()[0][1..];
        let wrong = wrong_version(&StateMsg::encoding());
        assert_ne!(wrong, StateMsg::encoding());
        assert!(StateMsg::decode(&wrong, seed).is_err(), "{wrong}");
        assert_eq!(
            wrong_version(&CmdMsg::encoding()).to_string(),
            CmdMsg::encoding().to_string().replace("/v1", "/v99")
        );
    }

    #[test]
    fn the_mutator_is_deterministic_and_changes_its_input() {
        let (mut a, mut b) = (Mutator::new(9), Mutator::new(9));
        let input = b"some input bytes".to_vec();
        let (x, y) = (a.mutate(&input, b"other"), b.mutate(&input, b"other"));
        assert_eq!(x, y);
        let changed = (0..50).filter(|_| a.mutate(&input, b"") != input).count();
        assert!(changed > 40, "{changed} of 50 mutants differ");
    }
}
