//! What a replay puts, and when: a recording (its split files `run.1.mcap`, `run.2.mcap`, …
//! read after it as one run) turned into wire messages on the replay fleet's keys, ordered by
//! log time (the run time each message carries). A run marker carries no run time, so `Start`
//! goes first and every `Stop` last. Channels that are not fleet keys (a Foxglove channel
//! such as `…/viz/…`), commands unless asked for, and messages that do not decode are skipped
//! and counted per topic.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use node_runtime::ZenohCodec;
use protocol::keys::{self, ROOT};
use protocol::{RobotConfig, RunMsg, WireMessage};

use super::wire::{run_marker, to_wire, Wire};
use super::ReplayError;
use crate::analyze::meta;
use crate::record::reader::read_as_recorded;
use crate::record::schema::Kind;
use crate::record::Recording;

/// One message to put.
#[derive(Debug, Clone, PartialEq)]
pub struct Outgoing {
    /// The key on the replay fleet.
    pub key: String,
    /// Its type.
    pub kind: Kind,
    /// When, in run time (ns).
    pub at_ns: u64,
    /// Encoding and payload.
    pub wire: Wire,
}

/// Why a recorded message is not put.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Skip {
    /// The topic is not a key of the recorded fleet (e.g. a Foxglove 3D channel).
    NotAFleetKey,
    /// A command, and commands were not asked for (`--commands`).
    Command,
    /// The recorded JSON does not decode as its key's type.
    Undecodable,
}

/// A recording ready to replay.
#[derive(Debug, Clone, Default)]
pub struct Timeline {
    /// The files read, in order.
    pub files: Vec<PathBuf>,
    /// The recorded fleet's name.
    pub recorded_fleet: String,
    /// The run id (metadata, else the first `Start`).
    pub run_id: u64,
    /// Every robot's recorded config (JSON), by id.
    pub configs: BTreeMap<String, Vec<u8>>,
    /// The messages, in the order they are put.
    pub messages: Vec<Outgoing>,
    /// Skipped messages, per topic and reason.
    pub skipped: BTreeMap<(String, Skip), u64>,
    /// Set when a file ended early.
    pub truncated: Option<String>,
    /// Whether the recording held a `Start` and no `Stop`, and the replay adds the `Stop`.
    pub added_stop: bool,
}

impl Timeline {
    /// The run time of the last message (ns).
    pub fn end_ns(&self) -> u64 {
        self.messages.last().map_or(0, |m| m.at_ns)
    }
}

/// `path`, then `stem.1.ext`, `stem.2.ext`, … while they exist beside it.
pub fn run_files(path: &Path) -> Vec<PathBuf> {
    let mut files = vec![path.to_path_buf()];
    let stem = path.file_stem().map(|s| s.to_string_lossy().to_string());
    let ext = path.extension().map(|s| s.to_string_lossy().to_string());
    let (Some(stem), Some(ext)) = (stem, ext) else {
        return files;
    };
    for n in 1.. {
        let p = path.with_file_name(format!("{stem}.{n}.{ext}"));
        if !p.exists() {
            break;
        }
        files.push(p);
    }
    files
}

/// Reads `path` and its split files, every message as recorded (batches whole).
pub fn read_run(path: &Path) -> Result<Vec<Recording>, ReplayError> {
    let mut recs = Vec::new();
    for f in run_files(path) {
        recs.push(read_as_recorded(&f)?);
    }
    Ok(recs)
}

/// The recorded fleet's name of `recs` (one run's files).
pub fn fleet_of(recs: &[Recording]) -> Result<String, ReplayError> {
    let path = recs.first().map(|r| r.path.clone()).unwrap_or_default();
    recs.first()
        .and_then(recorded_fleet)
        .ok_or(ReplayError::NoFleet { path })
}

/// The recorded fleet's name: the metadata's, else the fleet of the first fleet topic.
fn recorded_fleet(first: &Recording) -> Option<String> {
    let named = first.metadata.get(meta::FLEET).and_then(|m| m.get("name"));
    named.cloned().or_else(|| {
        first
            .messages
            .iter()
            .find_map(|m| keys::fleet_of(&m.topic).map(str::to_string))
    })
}

/// Plans the replay of `recs` (one run, in file order) on fleet `to`.
pub fn plan(recs: &[Recording], to: &str, commands: bool) -> Result<Timeline, ReplayError> {
    let fleet = fleet_of(recs)?;
    let empty = Recording::default();
    let first = recs.first().unwrap_or(&empty);
    let mut tl = Timeline {
        files: recs.iter().map(|r| r.path.clone()).collect(),
        configs: configs(first)?,
        truncated: recs.iter().find_map(|r| r.truncated.clone()),
        ..Timeline::default()
    };
    let mut ranked = Vec::new();
    for m in recs.iter().flat_map(|r| &r.messages) {
        let kind = keys::parse(&fleet, &m.topic).and_then(Kind::of);
        let Some(kind) = kind else {
            *tl.skipped
                .entry((m.topic.clone(), Skip::NotAFleetKey))
                .or_default() += 1;
            continue;
        };
        if !commands && matches!(kind, Kind::Cmd | Kind::CmdBatch) {
            *tl.skipped
                .entry((m.topic.clone(), Skip::Command))
                .or_default() += 1;
            continue;
        }
        let Ok(wire) = to_wire(kind, &m.data) else {
            *tl.skipped
                .entry((m.topic.clone(), Skip::Undecodable))
                .or_default() += 1;
            continue;
        };
        // run markers carry no run time: Start first, every Stop last
        let rank = match (kind, run_marker(&m.data)) {
            (Kind::Run, Some(RunMsg::Start { run_id, .. })) => {
                tl.run_id = if tl.run_id == 0 { run_id } else { tl.run_id };
                0
            }
            (Kind::Run, _) => 2,
            _ => 1,
        };
        let at_ns = if rank == 1 { m.log_time } else { 0 };
        let key = rewrite(&fleet, to, &m.topic);
        ranked.push((
            rank,
            Outgoing {
                key,
                kind,
                at_ns,
                wire,
            },
        ));
    }
    let meta_run = first
        .metadata
        .get(meta::FLEET)
        .and_then(|m| m.get("run_id"));
    if let Some(id) = meta_run.and_then(|s| s.parse().ok()) {
        tl.run_id = id;
    }
    let started = ranked.iter().any(|(rank, _)| *rank == 0);
    if started && !ranked.iter().any(|(rank, _)| *rank == 2) {
        ranked.push((2, stop(to, tl.run_id)));
        tl.added_stop = true;
    }
    let end = ranked.iter().map(|(_, o)| o.at_ns).max().unwrap_or(0);
    for (rank, o) in &mut ranked {
        if *rank == 2 {
            o.at_ns = end;
        }
    }
    ranked.sort_by_key(|(rank, o)| (o.at_ns, *rank));
    tl.messages = ranked.into_iter().map(|(_, o)| o).collect();
    tl.recorded_fleet = fleet;
    Ok(tl)
}

/// The `Stop` of run `run_id` on fleet `to` (a `coordinator run` recording ends before its
/// coordinator puts the Stop, so the file holds the Start only).
fn stop(to: &str, run_id: u64) -> Outgoing {
    Outgoing {
        key: format!("{ROOT}/{to}/run"),
        kind: Kind::Run,
        at_ns: 0,
        wire: Wire {
            encoding: RunMsg::encoding(),
            bytes: RunMsg::Stop { run_id }.encode(),
        },
    }
}

/// `ppc/<from>/rest` → `ppc/<to>/rest` (a key of fleet `from`, as `plan` checked).
fn rewrite(from: &str, to: &str, key: &str) -> String {
    let rest = key.strip_prefix(&format!("{ROOT}/{from}/")).unwrap_or(key);
    format!("{ROOT}/{to}/{rest}")
}

/// The recorded configs, each checked to parse as a robot config (served as recorded).
fn configs(rec: &Recording) -> Result<BTreeMap<String, Vec<u8>>, ReplayError> {
    let mut out = BTreeMap::new();
    for (id, json) in rec.metadata.get(meta::ROBOTS).into_iter().flatten() {
        RobotConfig::decode_payload(json.as_bytes()).map_err(|e| ReplayError::BadConfig {
            path: rec.path.clone(),
            robot: id.clone(),
            message: e.to_string(),
        })?;
        out.insert(id.clone(), json.as_bytes().to_vec());
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::RecordedMessage;

    fn msg(topic: &str, log_time: u64, data: serde_json::Value) -> RecordedMessage {
        RecordedMessage {
            topic: topic.into(),
            schema_name: String::new(),
            schema: Vec::new(),
            schema_encoding: "jsonschema".into(),
            message_encoding: "json".into(),
            log_time,
            publish_time: 0,
            data: serde_json::to_vec(&data).unwrap(),
        }
    }

    fn state(t: f64) -> serde_json::Value {
        serde_json::json!({"robot": "a", "run_id": 5, "seq": (t * 1e3) as u64, "t": t,
            "x": [0.0], "v": [0.0], "d": [], "u_applied": [], "deadline_misses": 0,
            "clamps": 0, "rtt_ns": 0})
    }

    fn run_marker_of(o: &Outgoing) -> Option<RunMsg> {
        RunMsg::decode(&o.wire.encoding, &o.wire.bytes).ok()
    }

    #[test]
    fn keys_are_rewritten_run_markers_frame_the_run_and_others_are_skipped() {
        let start = serde_json::json!({"Start": {"run_id": 5, "mode": "lockstep", "t0_unix_ns": 1, "ticks": 3}});
        let stop = serde_json::json!({"Stop": {"run_id": 5}});
        let cmd = serde_json::json!({"robot": "a", "run_id": 5, "seq": 1, "t": 0.001, "u": [1.0]});
        let rec = Recording {
            messages: vec![
                msg("ppc/f/robot/a/state", 2_000_000, state(0.002)),
                msg("ppc/f/run", 0, start),
                msg("ppc/f/robot/a/state", 1_000_000, state(0.001)),
                msg("ppc/f/robot/a/cmd", 1_000_000, cmd),
                msg("ppc/f/viz/a/tf", 1_000_000, serde_json::json!({})),
                msg(
                    "ppc/f/robot/a/telemetry",
                    1_000_000,
                    serde_json::json!({"robot": 1}),
                ),
                msg("ppc/f/run", 0, stop),
            ],
            ..Recording::default()
        };
        let tl = plan(std::slice::from_ref(&rec), "f-replay", false).unwrap();
        let order: Vec<(&str, u64)> = tl
            .messages
            .iter()
            .map(|m| (m.key.as_str(), m.at_ns))
            .collect();
        assert_eq!(
            order,
            [
                ("ppc/f-replay/run", 0),
                ("ppc/f-replay/robot/a/state", 1_000_000),
                ("ppc/f-replay/robot/a/state", 2_000_000),
                ("ppc/f-replay/run", 2_000_000),
            ]
        );
        assert_eq!((tl.recorded_fleet.as_str(), tl.run_id), ("f", 5));
        let skipped: Vec<(&str, Skip)> = tl.skipped.keys().map(|(k, s)| (k.as_str(), *s)).collect();
        assert_eq!(
            skipped,
            [
                ("ppc/f/robot/a/cmd", Skip::Command),
                ("ppc/f/robot/a/telemetry", Skip::Undecodable),
                ("ppc/f/viz/a/tf", Skip::NotAFleetKey),
            ]
        );
        assert!(!tl.added_stop);
        let mut no_stop = rec.clone();
        no_stop.messages.pop();
        let tl = plan(&[no_stop], "h", false).unwrap();
        let last = tl.messages.last().unwrap();
        assert!(tl.added_stop);
        assert_eq!((last.key.as_str(), last.at_ns), ("ppc/h/run", 2_000_000));
        assert_eq!(run_marker_of(last), Some(RunMsg::Stop { run_id: 5 }));
        let with_cmds = plan(&[rec], "g", true).unwrap();
        assert!(with_cmds
            .messages
            .iter()
            .any(|m| m.key == "ppc/g/robot/a/cmd"));
    }

    #[test]
    fn split_files_follow_the_first() {
        let dir = std::env::temp_dir().join(format!("ppc-replay-split-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        for f in ["run.mcap", "run.1.mcap", "run.2.mcap", "run.4.mcap"] {
            std::fs::write(dir.join(f), b"").unwrap();
        }
        let names: Vec<String> = run_files(&dir.join("run.mcap"))
            .iter()
            .map(|p| p.file_name().unwrap().to_string_lossy().to_string())
            .collect();
        assert_eq!(names, ["run.mcap", "run.1.mcap", "run.2.mcap"]);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
