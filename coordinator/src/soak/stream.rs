//! A coordinator's `--out` folder streamed message by message (`run.mcap`, then its split
//! files `run.1.mcap`, …), never a whole run in memory: each file is read leniently (a
//! killed recorder's torn last chunk ends that file, noted), and only the State /
//! StateBatch (split into its states), Event and run-marker channels are decoded.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use mcap::read::Options;
use protocol::{EventMsg, RunMsg, StateBatchMsg, StateMsg};
use serde::Serialize;

use super::SoakError;
use crate::record::schema::Kind;
use crate::replay::timeline::run_files;

/// One decoded message, with its receipt at the coordinator (Unix ns, the MCAP publish time).
#[derive(Debug)]
pub enum Item {
    /// A robot's state (a batch's states one by one).
    State(StateMsg),
    /// A state message not decoded (the pass asked for no states).
    StateSkipped,
    /// An event.
    Event(EventMsg),
    /// A run marker.
    Run(RunMsg),
}

/// What reading one file found.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct FileRead {
    /// The file.
    pub path: PathBuf,
    /// MCAP messages read.
    pub messages: u64,
    /// Messages on the decoded channels whose JSON did not decode.
    pub undecodable: u64,
    /// Why reading stopped early, if it did (a torn file).
    pub truncated: Option<String>,
}

/// The files of the run in folder `dir` (empty when it holds no `run.mcap`).
pub fn files_of(dir: &Path) -> Vec<PathBuf> {
    let first = dir.join("run.mcap");
    if !first.exists() {
        return Vec::new();
    }
    run_files(&first)
}

/// Streams every file of `files` in order into `f`; states decoded only when `states`.
pub fn stream_files(
    files: &[PathBuf],
    states: bool,
    f: &mut dyn FnMut(Item, u64),
) -> Result<Vec<FileRead>, SoakError> {
    files.iter().map(|p| stream_file(p, states, f)).collect()
}

fn stream_file(
    path: &Path,
    states: bool,
    f: &mut dyn FnMut(Item, u64),
) -> Result<FileRead, SoakError> {
    let bytes = std::fs::read(path).map_err(|source| SoakError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let mut read = FileRead {
        path: path.to_path_buf(),
        ..FileRead::default()
    };
    let stream = mcap::MessageStream::new_with_options(&bytes, Options::IgnoreEndMagic.into())
        .map_err(|e| SoakError::file(path, format!("not an MCAP file: {e}")))?;
    let mut kinds: HashMap<u16, Option<Kind>> = HashMap::new();
    for m in stream {
        let m = match m {
            Ok(m) => m,
            Err(e) => {
                read.truncated = Some(e.to_string());
                break;
            }
        };
        read.messages += 1;
        let kind = *kinds.entry(m.channel.id).or_insert_with(|| {
            m.channel
                .schema
                .as_ref()
                .and_then(|s| Kind::of_schema_name(&s.name))
        });
        let Some(kind) = kind else { continue };
        if !decode(kind, &m.data, states, m.publish_time, f) {
            read.undecodable += 1;
        }
    }
    Ok(read)
}

/// Decodes one message of `kind` into `f`; `false` when its JSON did not decode.
fn decode(kind: Kind, data: &[u8], states: bool, at: u64, f: &mut dyn FnMut(Item, u64)) -> bool {
    match kind {
        Kind::State | Kind::StateBatch if !states => {
            f(Item::StateSkipped, at);
            true
        }
        Kind::State => serde_json::from_slice::<StateMsg>(data)
            .map(|s| f(Item::State(s), at))
            .is_ok(),
        Kind::StateBatch => serde_json::from_slice::<StateBatchMsg>(data)
            .map(|b| b.states.into_iter().for_each(|s| f(Item::State(s), at)))
            .is_ok(),
        Kind::Event => serde_json::from_slice::<EventMsg>(data)
            .map(|e| f(Item::Event(e), at))
            .is_ok(),
        Kind::Run => serde_json::from_slice::<RunMsg>(data)
            .map(|r| f(Item::Run(r), at))
            .is_ok(),
        _ => true,
    }
}
