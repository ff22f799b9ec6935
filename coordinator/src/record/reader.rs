//! Reading a recording back — leniently, so a file whose recorder was killed (no summary, no
//! footer, maybe a torn last record) is read up to its last complete chunk — and `recover`,
//! which rewrites such a file whole.
//!
//! Batch mode's batches are recorded as sent (one MCAP message per batch, so the recorder
//! keeps up at fleet scale); [`read_recording`] splits them back into the per-robot messages,
//! so every analysis sees the same per-robot channels in either mode.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use mcap::read::Options;
use protocol::keys::{self, RobotLeaf};

use super::schema::Kind;
use super::writer::RecordError;

/// One recorded message.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordedMessage {
    /// The channel's topic (the key expression).
    pub topic: String,
    /// The channel's schema name.
    pub schema_name: String,
    /// The channel's schema (JSON Schema text; a FileDescriptorSet on the 3D view's channels).
    pub schema: Vec<u8>,
    /// The schema's encoding (`jsonschema`; `protobuf` on the 3D view's channels).
    pub schema_encoding: String,
    /// The messages' encoding (`json`; `protobuf` on the 3D view's channels).
    pub message_encoding: String,
    /// Log time (run time, ns).
    pub log_time: u64,
    /// Publish time (receipt, Unix ns).
    pub publish_time: u64,
    /// The message (JSON on every fleet key).
    pub data: Vec<u8>,
}

/// A recording as read.
#[derive(Debug, Clone, Default)]
pub struct Recording {
    /// The file.
    pub path: PathBuf,
    /// Metadata records by name.
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    /// Messages in file order.
    pub messages: Vec<RecordedMessage>,
    /// Set when the file ended early: why reading stopped.
    pub truncated: Option<String>,
    /// Whether the file has a summary section (a cleanly finished file).
    pub has_summary: bool,
    /// Batch messages split into `messages` (0 for a recording of per-robot keys).
    pub batches: u64,
}

/// Reads `path` leniently, batches split into their per-robot messages.
pub fn read_recording(path: &Path) -> Result<Recording, RecordError> {
    let mut rec = read_as_recorded(path)?;
    let mut out = Vec::with_capacity(rec.messages.len());
    let mut schemas: BTreeMap<Kind, (String, Vec<u8>)> = BTreeMap::new();
    for m in std::mem::take(&mut rec.messages) {
        match Kind::of_schema_name(&m.schema_name).and_then(|k| k.batch_of()) {
            Some((kind, field)) => {
                rec.batches += 1;
                let (name, schema) = schemas
                    .entry(kind)
                    .or_insert_with(|| {
                        let s = serde_json::to_vec(&kind.json_schema()).unwrap_or_default();
                        (kind.schema_name(), s)
                    })
                    .clone();
                split_batch(&m, kind, field, &name, &schema, &mut out);
            }
            None => out.push(m),
        }
    }
    rec.messages = out;
    Ok(rec)
}

/// The per-robot messages of batch message `m` (elements without a robot id are skipped).
fn split_batch(
    m: &RecordedMessage,
    kind: Kind,
    field: &str,
    schema_name: &str,
    schema: &[u8],
    out: &mut Vec<RecordedMessage>,
) {
    let fleet = keys::fleet_of(&m.topic).unwrap_or_default();
    let leaf = kind.robot_leaf().unwrap_or(RobotLeaf::Telemetry);
    let Ok(serde_json::Value::Object(mut batch)) = serde_json::from_slice(&m.data) else {
        return;
    };
    let Some(serde_json::Value::Array(items)) = batch.remove(field) else {
        return;
    };
    for item in items {
        let Some(robot) = item.get("robot").and_then(|r| r.as_str()) else {
            continue;
        };
        let log_time = item
            .get("t")
            .and_then(|t| t.as_f64())
            .filter(|t| t.is_finite() && *t >= 0.0)
            .map(|t| (t * 1e9).round() as u64)
            .unwrap_or(m.log_time);
        out.push(RecordedMessage {
            topic: keys::robot_key(fleet, robot, leaf),
            schema_name: schema_name.to_string(),
            schema: schema.to_vec(),
            schema_encoding: "jsonschema".into(),
            message_encoding: "json".into(),
            log_time,
            publish_time: m.publish_time,
            data: serde_json::to_vec(&item).unwrap_or_default(),
        });
    }
}

/// Reads `path` leniently, every message as recorded (batches whole).
pub fn read_as_recorded(path: &Path) -> Result<Recording, RecordError> {
    let bytes = std::fs::read(path).map_err(|e| RecordError::Io {
        path: path.to_path_buf(),
        source: e,
    })?;
    let mut rec = Recording {
        path: path.to_path_buf(),
        ..Recording::default()
    };
    rec.has_summary = matches!(mcap::Summary::read(&bytes), Ok(Some(_)));
    let lenient = Options::IgnoreEndMagic.into();
    match mcap::read::LinearReader::new_with_options(&bytes, lenient) {
        Ok(reader) => {
            for r in reader {
                match r {
                    Ok(mcap::records::Record::Metadata(m)) => {
                        rec.metadata.insert(m.name, m.metadata);
                    }
                    Ok(_) => {}
                    Err(e) => {
                        rec.truncated.get_or_insert(e.to_string());
                        break;
                    }
                }
            }
        }
        Err(e) => {
            return Err(RecordError::Mcap {
                path: path.to_path_buf(),
                source: e,
            })
        }
    }
    match mcap::MessageStream::new_with_options(&bytes, lenient) {
        Ok(stream) => {
            for m in stream {
                match m {
                    Ok(m) => rec.messages.push(RecordedMessage {
                        topic: m.channel.topic.clone(),
                        schema_name: m
                            .channel
                            .schema
                            .as_ref()
                            .map(|s| s.name.clone())
                            .unwrap_or_default(),
                        schema: m
                            .channel
                            .schema
                            .as_ref()
                            .map(|s| s.data.to_vec())
                            .unwrap_or_default(),
                        schema_encoding: m
                            .channel
                            .schema
                            .as_ref()
                            .map(|s| s.encoding.clone())
                            .unwrap_or_default(),
                        message_encoding: m.channel.message_encoding.clone(),
                        log_time: m.log_time,
                        publish_time: m.publish_time,
                        data: m.data.to_vec(),
                    }),
                    Err(e) => {
                        rec.truncated.get_or_insert(e.to_string());
                        break;
                    }
                }
            }
        }
        Err(e) => {
            return Err(RecordError::Mcap {
                path: path.to_path_buf(),
                source: e,
            })
        }
    }
    if !rec.has_summary && rec.truncated.is_none() {
        rec.truncated = Some("no summary section (the recorder did not finish)".into());
    }
    Ok(rec)
}

/// Rewrites `src` (e.g. left by a killed recorder) into `dst` with every readable message,
/// its metadata, and a proper summary. Returns the number of messages kept.
pub fn recover(src: &Path, dst: &Path) -> Result<usize, RecordError> {
    let rec = read_as_recorded(src)?;
    let file = std::fs::File::create(dst).map_err(|e| RecordError::Io {
        path: dst.to_path_buf(),
        source: e,
    })?;
    let err = |e| RecordError::Mcap {
        path: dst.to_path_buf(),
        source: e,
    };
    let mut w = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .profile("")
        .library(concat!(
            "ppc-fleet ",
            env!("CARGO_PKG_VERSION"),
            " (recovered)"
        ))
        .create(std::io::BufWriter::new(file))
        .map_err(err)?;
    for (name, map) in &rec.metadata {
        w.write_metadata(&mcap::records::Metadata {
            name: name.clone(),
            metadata: map.clone(),
        })
        .map_err(err)?;
    }
    let mut schemas: BTreeMap<String, u16> = BTreeMap::new();
    let mut channels: BTreeMap<String, u16> = BTreeMap::new();
    for (i, m) in rec.messages.iter().enumerate() {
        let sid = match schemas.get(&m.schema_name) {
            Some(id) => *id,
            None => {
                let id = w
                    .add_schema(&m.schema_name, &m.schema_encoding, &m.schema)
                    .map_err(err)?;
                schemas.insert(m.schema_name.clone(), id);
                id
            }
        };
        let cid = match channels.get(&m.topic) {
            Some(id) => *id,
            None => {
                let id = w
                    .add_channel(sid, &m.topic, &m.message_encoding, &BTreeMap::new())
                    .map_err(err)?;
                channels.insert(m.topic.clone(), id);
                id
            }
        };
        w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: cid,
                sequence: i as u32,
                log_time: m.log_time,
                publish_time: m.publish_time,
            },
            &m.data,
        )
        .map_err(err)?;
    }
    w.finish().map_err(err)?;
    Ok(rec.messages.len())
}
