//! `coordinator export`: a recording written out plainly, as the Rust reader reads it, so
//! other tools (and the Python package's tests) can compare what they read with it.
//!
//! The run is read with [`read_recording`] (lenient: a file cut short up to its last
//! complete chunk; batches split into per-robot messages), its split files `run.1.mcap`,
//! `run.2.mcap`, … ([`run_files`]) after it as one run. Into the output folder go:
//!
//! * `<robot>/state.jsonl`, `<robot>/cmd.jsonl`, `<robot>/telemetry.jsonl`: one JSON object
//!   per message, as recorded (the recorder's bytes; a batch element as the reader split
//!   it), in file order — every robot of the `ppc.robots` metadata and of the channels;
//! * `events.jsonl`, `run.jsonl`, `refs/<name>.jsonl`: the fleet's other JSON channels;
//! * `metadata.json`: the metadata records, `{record name: {key: value}}`, values as written;
//! * `duplicates.json`: the ticks the robots' channels hold more than once, a JSON array of
//!   [`Duplicate`] objects `{robot, kind, seq, copies}` sorted by robot, kind and seq (`[]`
//!   when each tick is recorded once); the `.jsonl` files keep every copy, as recorded.
//!
//! Channels that are not JSON (the 3D view's protobuf `…/viz/…`) or not keys of the fleet,
//! and messages that are not one JSON object, are skipped and counted.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};

use protocol::keys::{self, Key, RobotLeaf};

use crate::analyze::meta;
use crate::record::duplicates::duplicates_in;
use crate::record::{read_recording, Duplicate, RecordError, RecordedMessage, Recording};
use crate::replay::timeline::run_files;

/// Why a run could not be exported.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// A file of the run did not read.
    #[error(transparent)]
    Read(#[from] RecordError),
    /// The recording names no fleet (no `ppc.fleet` metadata and no fleet key).
    #[error("{}: no fleet name (no `ppc.fleet` metadata and no `ppc/<fleet>/…` channel)", path.display())]
    NoFleet {
        /// The first file.
        path: PathBuf,
    },
    /// Writing the export failed.
    #[error("writing {}: {source}", path.display())]
    Write {
        /// The file or folder.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
}

/// Messages written per channel of one robot.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct RobotCounts {
    /// `state.jsonl` lines.
    pub state: u64,
    /// `cmd.jsonl` lines.
    pub cmd: u64,
    /// `telemetry.jsonl` lines.
    pub telemetry: u64,
}

/// What an export wrote.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct ExportReport {
    /// The files read, in order.
    pub files: Vec<PathBuf>,
    /// The folder written.
    pub out: PathBuf,
    /// Lines per robot and channel.
    pub robots: BTreeMap<String, RobotCounts>,
    /// `events.jsonl` lines.
    pub events: u64,
    /// `run.jsonl` lines.
    pub run: u64,
    /// Lines per `refs/<name>.jsonl`.
    pub refs: BTreeMap<String, u64>,
    /// Batch messages split into the robots' lines.
    pub batches: u64,
    /// Messages skipped: not JSON, not a fleet key, or not one JSON object.
    pub skipped: u64,
    /// Set when a file ended early: which, and why reading stopped.
    pub truncated: Option<String>,
    /// Ticks the robots' channels hold more than once (`duplicates.json`).
    pub duplicates: Vec<Duplicate>,
}

impl ExportReport {
    /// The one line `coordinator export` prints: counts per robot and channel.
    pub fn line(&self) -> String {
        let robots: Vec<String> = self
            .robots
            .iter()
            .map(|(id, c)| {
                format!(
                    "{id} state {} cmd {} telemetry {}",
                    c.state, c.cmd, c.telemetry
                )
            })
            .collect();
        format!(
            "exported {} file(s) into {}: {}; events {}, run {}, refs {}; {} batch(es) split, {} skipped",
            self.files.len(),
            self.out.display(),
            robots.join(", "),
            self.events,
            self.run,
            self.refs.values().sum::<u64>(),
            self.batches,
            self.skipped
        )
    }
}

/// The recording of a run: `path` (a file, or a folder holding `run.mcap`) and its split
/// files read one after the other with [`read_recording`], as one [`Recording`]: the first
/// file's metadata, every file's messages in order, the first truncation (naming its file).
pub fn read_run(path: &Path) -> Result<(Vec<PathBuf>, Recording), RecordError> {
    let first = if path.is_dir() {
        path.join("run.mcap")
    } else {
        path.to_path_buf()
    };
    let files = run_files(&first);
    let mut run = Recording {
        path: first.clone(),
        ..Recording::default()
    };
    for (i, f) in files.iter().enumerate() {
        let rec = read_recording(f)?;
        if i == 0 {
            run.metadata = rec.metadata;
            run.has_summary = rec.has_summary;
        }
        run.batches += rec.batches;
        run.messages.extend(rec.messages);
        if let (None, Some(why)) = (&run.truncated, rec.truncated) {
            run.truncated = Some(format!("{}: {why}", f.display()));
        }
    }
    Ok((files, run))
}

/// Where a message goes in the export.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
enum Dest {
    Robot(String, RobotLeaf),
    Events,
    Run,
    Ref(String),
}

impl Dest {
    fn of(fleet: &str, m: &RecordedMessage) -> Option<Dest> {
        if m.message_encoding != "json" {
            return None;
        }
        let chunk = |s: &str| keys::check_chunk("key", s).is_ok();
        Some(match keys::parse(fleet, &m.topic)? {
            Key::Robot { id, leaf } if chunk(id) => Dest::Robot(id.to_string(), leaf),
            Key::Events => Dest::Events,
            Key::Run => Dest::Run,
            Key::Ref(name) if chunk(name) => Dest::Ref(name.to_string()),
            _ => return None,
        })
    }

    fn file(&self, out: &Path) -> PathBuf {
        match self {
            Dest::Robot(id, leaf) => out.join(id).join(format!("{}.jsonl", leaf.as_str())),
            Dest::Events => out.join("events.jsonl"),
            Dest::Run => out.join("run.jsonl"),
            Dest::Ref(name) => out.join("refs").join(format!("{name}.jsonl")),
        }
    }
}

/// The recorded fleet: the `ppc.fleet` metadata's name, else the fleet of the first fleet key.
fn fleet_of(rec: &Recording) -> Option<String> {
    let named = rec.metadata.get(meta::FLEET).and_then(|m| m.get("name"));
    named.cloned().or_else(|| {
        rec.messages
            .iter()
            .find_map(|m| keys::fleet_of(&m.topic).map(str::to_string))
    })
}

/// One JSON line of message `data`: the bytes as recorded when they are one compact JSON
/// object, re-serialized (values kept: shortest round-trip floats) when they span lines;
/// `None` when they are not one JSON object.
fn json_line(data: &[u8]) -> Option<Vec<u8>> {
    let obj: serde_json::Map<String, serde_json::Value> = serde_json::from_slice(data).ok()?;
    if data.contains(&b'\n') || data.contains(&b'\r') {
        return serde_json::to_vec(&obj).ok();
    }
    Some(data.to_vec())
}

/// Exports the run at `path` (see the module docs) into the folder `out`.
pub fn export(path: &Path, out: &Path) -> Result<ExportReport, ExportError> {
    let (files, rec) = read_run(path)?;
    let fleet = fleet_of(&rec).ok_or_else(|| ExportError::NoFleet {
        path: rec.path.clone(),
    })?;
    let mut report = ExportReport {
        files,
        out: out.to_path_buf(),
        batches: rec.batches,
        truncated: rec.truncated.clone(),
        duplicates: duplicates_in(&fleet, &rec.messages),
        ..ExportReport::default()
    };
    let mut lines: BTreeMap<Dest, Vec<u8>> = BTreeMap::new();
    let leaves = [RobotLeaf::State, RobotLeaf::Cmd, RobotLeaf::Telemetry];
    let configured = rec.metadata.get(meta::ROBOTS).into_iter().flatten();
    for id in configured
        .map(|(id, _)| id)
        .filter(|id| keys::check_chunk("robot", id).is_ok())
    {
        for leaf in leaves {
            lines.entry(Dest::Robot(id.clone(), leaf)).or_default();
        }
    }
    for m in &rec.messages {
        let (Some(dest), Some(line)) = (Dest::of(&fleet, m), json_line(&m.data)) else {
            report.skipped += 1;
            continue;
        };
        if let Dest::Robot(id, _) = &dest {
            for leaf in leaves {
                lines.entry(Dest::Robot(id.clone(), leaf)).or_default();
            }
        }
        let buf = lines.entry(dest.clone()).or_default();
        buf.extend_from_slice(&line);
        buf.push(b'\n');
        count(&mut report, &dest);
    }
    write_all(out, &rec, &lines)?;
    write_json(&out.join("duplicates.json"), &report.duplicates)?;
    Ok(report)
}

/// Counts one line written to `dest`.
fn count(report: &mut ExportReport, dest: &Dest) {
    match dest {
        Dest::Robot(id, leaf) => {
            let c = report.robots.entry(id.clone()).or_default();
            match leaf {
                RobotLeaf::State => c.state += 1,
                RobotLeaf::Cmd => c.cmd += 1,
                RobotLeaf::Telemetry => c.telemetry += 1,
            }
        }
        Dest::Events => report.events += 1,
        Dest::Run => report.run += 1,
        Dest::Ref(name) => *report.refs.entry(name.clone()).or_default() += 1,
    }
}

/// Writes every robot's and channel's lines, `events.jsonl` (empty when there were none) and
/// `metadata.json`.
fn write_all(
    out: &Path,
    rec: &Recording,
    lines: &BTreeMap<Dest, Vec<u8>>,
) -> Result<(), ExportError> {
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| ExportError::Write { path, source }
    };
    std::fs::create_dir_all(out).map_err(io(out))?;
    if !lines.contains_key(&Dest::Events) {
        let f = Dest::Events.file(out);
        std::fs::write(&f, b"").map_err(io(&f))?;
    }
    for (dest, bytes) in lines {
        let f = dest.file(out);
        if let Some(dir) = f.parent() {
            std::fs::create_dir_all(dir).map_err(io(dir))?;
        }
        let mut w = std::fs::File::create(&f).map_err(io(&f))?;
        w.write_all(bytes).map_err(io(&f))?;
    }
    write_json(&out.join("metadata.json"), &rec.metadata)
}

/// Writes `value` as pretty JSON into the file `f`.
fn write_json<T: serde::Serialize>(f: &Path, value: &T) -> Result<(), ExportError> {
    let err = |source| ExportError::Write {
        path: f.to_path_buf(),
        source,
    };
    let text = serde_json::to_vec_pretty(value).map_err(|e| err(e.into()))?;
    std::fs::write(f, text).map_err(err)
}

#[cfg(test)]
mod tests;
