//! Ticks a recording holds more than once. A file should hold each (robot, kind, seq) once,
//! but older or hand-made files may hold one twice (a lockstep re-send of a state, a batch
//! naming a robot twice); readers report such ticks rather than count them silently:
//! `coordinator analyze` on stderr, `coordinator export` in `duplicates.json`.
//!
//! [`duplicates`] looks at the per-robot messages (`ppc/<fleet>/robot/<id>/{state,cmd,
//! telemetry}`, JSON, a batch as [`read_recording`](super::read_recording) split it), keyed
//! by the topic's robot and leaf and the payload's integer `seq`; a message whose payload has
//! no integer `seq` is not a tick and is ignored.

use std::collections::BTreeMap;
use std::fmt;

use protocol::keys::{self, Key, RobotLeaf};
use serde::{Deserialize, Serialize};

use super::RecordedMessage;

/// Ticks [`summary_line`] names before it says "and K more".
pub const SHOWN: usize = 5;

/// One tick a recording holds more than once. JSON: `{"robot", "kind", "seq", "copies"}`,
/// `kind` one of `"state"`, `"cmd"`, `"telemetry"`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Duplicate {
    /// The robot (the topic's `<id>`).
    pub robot: String,
    /// The channel: state, cmd or telemetry.
    #[serde(with = "leaf")]
    pub kind: RobotLeaf,
    /// The tick.
    pub seq: u64,
    /// How many messages of that channel carry that tick (≥ 2).
    pub copies: u64,
}

impl fmt::Display for Duplicate {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}: {} seq {} recorded {} times",
            self.robot,
            self.kind.as_str(),
            self.seq,
            self.copies
        )
    }
}

/// The ticks `messages` hold more than once, per robot and channel of every fleet they name
/// (a fleet's ticks counted apart from another's), sorted by robot, kind name (`cmd` <
/// `state` < `telemetry`) and seq.
pub fn duplicates(messages: &[RecordedMessage]) -> Vec<Duplicate> {
    find(messages, None)
}

/// [`duplicates`] among the per-robot messages of fleet `fleet` only (what `analyze` and
/// `export` read of a file).
pub fn duplicates_in(fleet: &str, messages: &[RecordedMessage]) -> Vec<Duplicate> {
    find(messages, Some(fleet))
}

/// The one-line warning for `dups` (`None` when there are none): the first [`SHOWN`] ticks,
/// then "and K more", then how many ticks in all, e.g.
/// `arm-0: state seq 512 recorded 2 times (1 tick recorded more than once)`.
pub fn summary_line(dups: &[Duplicate]) -> Option<String> {
    if dups.is_empty() {
        return None;
    }
    let mut parts: Vec<String> = dups.iter().take(SHOWN).map(|d| d.to_string()).collect();
    if dups.len() > SHOWN {
        parts.push(format!("and {} more", dups.len() - SHOWN));
    }
    let ticks = if dups.len() == 1 { "tick" } else { "ticks" };
    Some(format!(
        "{} ({} {ticks} recorded more than once)",
        parts.join("; "),
        dups.len()
    ))
}

/// Channel identity: (fleet, robot, leaf).
type Channel<'a> = (&'a str, &'a str, RobotLeaf);

/// The duplicates of `messages`, of fleet `only` when given.
fn find(messages: &[RecordedMessage], only: Option<&str>) -> Vec<Duplicate> {
    let mut seqs: BTreeMap<Channel<'_>, Vec<u64>> = BTreeMap::new();
    for m in messages {
        let Some(channel) = channel_of(m, only) else {
            continue;
        };
        if let Some(seq) = seq_of(&m.data) {
            seqs.entry(channel).or_default().push(seq);
        }
    }
    let mut out = Vec::new();
    for ((_, robot, leaf), mut s) in seqs {
        s.sort_unstable();
        for run in s.chunk_by(|a, b| a == b).filter(|r| r.len() > 1) {
            out.push(Duplicate {
                robot: robot.to_string(),
                kind: leaf,
                seq: run[0],
                copies: run.len() as u64,
            });
        }
    }
    out.sort_by(|a, b| {
        (a.robot.as_str(), a.kind.as_str(), a.seq).cmp(&(b.robot.as_str(), b.kind.as_str(), b.seq))
    });
    out
}

/// The per-robot channel of `m` (a JSON message on `ppc/<fleet>/robot/<id>/<leaf>`, `<id>` a
/// valid key chunk, of fleet `only` when given), as `export` classifies it.
fn channel_of<'a>(m: &'a RecordedMessage, only: Option<&'a str>) -> Option<Channel<'a>> {
    if m.message_encoding != "json" {
        return None;
    }
    let fleet = match only {
        Some(f) => f,
        None => keys::fleet_of(&m.topic)?,
    };
    match keys::parse(fleet, &m.topic)? {
        Key::Robot { id, leaf } if keys::check_chunk("robot", id).is_ok() => {
            Some((fleet, id, leaf))
        }
        _ => None,
    }
}

/// The integer `seq` of a JSON object, if it has one.
fn seq_of(data: &[u8]) -> Option<u64> {
    #[derive(Deserialize)]
    struct Seq {
        seq: u64,
    }
    serde_json::from_slice::<Seq>(data).ok().map(|s| s.seq)
}

/// [`RobotLeaf`] as its key chunk in JSON (`"state"`, `"cmd"`, `"telemetry"`).
mod leaf {
    use protocol::keys::RobotLeaf;
    use serde::{de::Error, Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(leaf: &RobotLeaf, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(leaf.as_str())
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<RobotLeaf, D::Error> {
        let s = String::deserialize(d)?;
        [RobotLeaf::State, RobotLeaf::Cmd, RobotLeaf::Telemetry]
            .into_iter()
            .find(|l| l.as_str() == s)
            .ok_or_else(|| D::Error::unknown_variant(&s, &["state", "cmd", "telemetry"]))
    }
}

#[cfg(test)]
pub(crate) mod test_files;
#[cfg(test)]
mod tests;
