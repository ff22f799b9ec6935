//! The MCAP recorder: a bounded queue in front of a writer thread, so the Zenoh receive path
//! only copies bytes. The thread decodes each payload, writes it as JSON on the channel of its
//! key expression, flushes a complete chunk at least every second (a SIGKILLed recorder
//! leaves a file readable up to the last flush), and splits files by size or duration (every
//! [`DEFAULT_SPLIT_DURATION`] by default: the MCAP writer keeps each chunk's index until its
//! file is finished). [`super::clocked`] drives the same writing on a caller's clock.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{
    sync_channel, Receiver, RecvTimeoutError, SyncSender, TryRecvError, TrySendError,
};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

use super::schema::Kind;

/// Chunk compression.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Compression {
    /// None.
    None,
    /// LZ4.
    Lz4,
    /// Zstandard.
    #[default]
    Zstd,
}

/// Recorder settings.
#[derive(Debug, Clone)]
pub struct RecorderOptions {
    /// Chunk compression.
    pub compression: Compression,
    /// Start a new file after this many bytes.
    pub split_size: Option<u64>,
    /// Start a new file after this long ([`DEFAULT_SPLIT_DURATION`] by default; `None`: one
    /// file, whose chunk index grows in memory for as long as the run lasts).
    pub split_duration: Option<Duration>,
    /// Queue capacity (messages); a full queue drops and counts.
    pub queue: usize,
    /// Queue capacity in payload bytes (batches of a large fleet are 100 kB each, so a
    /// message count alone does not bound memory); beyond it, offers drop and count.
    pub queue_bytes: u64,
    /// MCAP chunk size (bytes).
    pub chunk_size: u64,
    /// Metadata records written at the start of every file (name → key/value map).
    pub metadata: Vec<(String, BTreeMap<String, String>)>,
    /// Lockstep, where no deadline binds: a full queue makes an offer wait up to this long
    /// for room (holding back the sender, and through Zenoh's reliable channel the plant's
    /// tap and its tick thread) before it drops; `None` (realtime): drop at once.
    pub wait_when_full: Option<Duration>,
}

impl Default for RecorderOptions {
    fn default() -> Self {
        Self {
            compression: Compression::Zstd,
            split_size: None,
            split_duration: Some(DEFAULT_SPLIT_DURATION),
            queue: 1 << 16,
            queue_bytes: 256 << 20,
            chunk_size: 1 << 20,
            metadata: Vec::new(),
            wait_when_full: None,
        }
    }
}

/// Per-channel message counts.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct ChannelCounts {
    /// Offered by the receive path.
    pub received: u64,
    /// Written to a file.
    pub written: u64,
    /// Dropped because the queue was full.
    pub dropped: u64,
    /// Refused by the decoder (wrong encoding, malformed).
    pub rejected: u64,
    /// Published on this key by the fleet's nodes, by their own end-of-run counts (`None`
    /// for a key no node counts, or a run without counts).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub published: Option<u64>,
    /// Of the nodes' puts on this key, the re-sends, not recorded again (`None`: none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub resent: Option<u64>,
}

/// What the recorder did.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RecordStats {
    /// Files written, in order.
    pub files: Vec<PathBuf>,
    /// Counts per channel (key expression).
    pub channels: BTreeMap<String, ChannelCounts>,
    /// The check against the nodes' own counts (`None` when not made).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub completeness: Option<super::Completeness>,
}

impl RecordStats {
    /// Totals over all channels.
    pub fn total(&self) -> ChannelCounts {
        let mut t = ChannelCounts::default();
        for c in self.channels.values() {
            t.received += c.received;
            t.written += c.written;
            t.dropped += c.dropped;
            t.rejected += c.rejected;
        }
        t
    }

    /// A per-channel table (with the nodes' published counts, each message once, and their
    /// re-sends where they reported).
    pub fn table(&self) -> String {
        let dash = |n: Option<u64>| n.map_or_else(|| "-".to_string(), |n| n.to_string());
        let row = |k: &str, p: Option<u64>, r: Option<u64>, c: &ChannelCounts| {
            format!(
                "{k:<44} {:>9} {:>7} {:>9} {:>9} {:>8} {:>8}\n",
                dash(p),
                dash(r),
                c.received,
                c.written,
                c.dropped,
                c.rejected
            )
        };
        let mut s = format!(
            "{:<44} {:>9} {:>7} {:>9} {:>9} {:>8} {:>8}\n",
            "channel", "published", "resent", "received", "written", "dropped", "rejected"
        );
        for (k, c) in &self.channels {
            s += &row(k, c.published, c.resent, c);
        }
        // the published total counts the nodes' keys only (the coordinator's own are not)
        let published = self.channels.values().filter_map(|c| c.published).sum();
        let resent = self.channels.values().filter_map(|c| c.resent).sum();
        let reported = self.completeness.as_ref().map(|_| ());
        let total = self.total();
        s += &row(
            "total",
            reported.map(|_| published),
            reported.map(|_| resent),
            &total,
        );
        s
    }
}

/// Why recording failed.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// File-system error, with the path.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
    /// MCAP error, with the path.
    #[error("{path}: {source}")]
    Mcap {
        /// The file.
        path: PathBuf,
        /// The error.
        source: mcap::McapError,
    },
    /// The writer thread panicked.
    #[error("the recorder thread died")]
    Thread,
}

/// The schema of messages encoded before they reach the recorder (the 3D view's
/// `foxglove.*` messages, protobuf), and their message encoding.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EncodedSchema {
    /// Schema name (`foxglove.FrameTransforms`).
    pub name: String,
    /// Schema encoding (`protobuf`).
    pub encoding: String,
    /// Schema data (a serialized FileDescriptorSet for protobuf).
    pub data: Vec<u8>,
    /// The messages' encoding (`protobuf`).
    pub message_encoding: String,
}

/// What an item is: a wire payload of a fleet key, or a message encoded already, with its
/// schema and log time (ns).
pub(super) enum What {
    Wire(Kind),
    Encoded(Arc<EncodedSchema>, u64),
}

pub(super) struct Item {
    pub(super) what: What,
    pub(super) key: String,
    pub(super) encoding: zenoh::bytes::Encoding,
    pub(super) bytes: Vec<u8>,
    pub(super) received_ns: u64,
}

#[derive(Default)]
struct Counters {
    received: AtomicU64,
    dropped: AtomicU64,
}

/// The handle the receive path uses: cheap to clone.
#[derive(Clone)]
pub struct RecorderInput {
    tx: SyncSender<Item>,
    /// Payload bytes queued and not yet written, and the limit.
    queued_bytes: Arc<AtomicU64>,
    max_bytes: u64,
    /// How long an offer waits for room in a full queue before it drops ([`RecorderOptions`]).
    wait_when_full: Option<Duration>,
    fleet: Arc<String>,
    counters: Arc<Mutex<BTreeMap<String, Arc<Counters>>>>,
}

impl RecorderInput {
    /// Offers one received payload; never blocks (unless the recorder was started with
    /// `wait_when_full`). Unknown keys are ignored.
    pub fn offer(&self, key: &str, encoding: &zenoh::bytes::Encoding, bytes: Vec<u8>) {
        self.offer_received(key, encoding, bytes, node_runtime::node::unix_now_ns());
    }

    /// As [`offer`](Self::offer), for a payload received at Unix time `received_ns` (held
    /// before the recorder started), which becomes its publish time.
    pub fn offer_received(
        &self,
        key: &str,
        encoding: &zenoh::bytes::Encoding,
        bytes: Vec<u8>,
        received_ns: u64,
    ) {
        let Some(kind) = Kind::of_key(&self.fleet, key) else {
            return;
        };
        self.offer_item(What::Wire(kind), key, encoding, bytes, received_ns);
    }

    /// Offers one message encoded already (`schema`'s message encoding), logged at `log_time`
    /// (ns) on channel `topic`; never blocks.
    pub fn offer_encoded(
        &self,
        topic: &str,
        schema: &Arc<EncodedSchema>,
        bytes: Vec<u8>,
        log_time: u64,
    ) {
        let what = What::Encoded(schema.clone(), log_time);
        let now = node_runtime::node::unix_now_ns();
        self.offer_item(what, topic, &zenoh::bytes::Encoding::default(), bytes, now);
    }

    fn offer_item(
        &self,
        what: What,
        key: &str,
        encoding: &zenoh::bytes::Encoding,
        bytes: Vec<u8>,
        received_ns: u64,
    ) {
        let c = {
            let mut m = self.counters.lock().unwrap_or_else(|e| e.into_inner());
            m.entry(key.to_string()).or_default().clone()
        };
        c.received.fetch_add(1, Ordering::Relaxed);
        let deadline = self.wait_when_full.map(|w| Instant::now() + w);
        let len = bytes.len() as u64;
        while self.queued_bytes.fetch_add(len, Ordering::Relaxed) + len > self.max_bytes {
            self.queued_bytes.fetch_sub(len, Ordering::Relaxed);
            if !wait_a_moment(deadline) {
                c.dropped.fetch_add(1, Ordering::Relaxed);
                return;
            }
        }
        let mut item = Item {
            what,
            key: key.to_string(),
            encoding: encoding.clone(),
            bytes,
            received_ns,
        };
        loop {
            match self.tx.try_send(item) {
                Ok(()) => return,
                Err(TrySendError::Full(back)) if wait_a_moment(deadline) => item = back,
                Err(TrySendError::Full(_)) | Err(TrySendError::Disconnected(_)) => {
                    self.queued_bytes.fetch_sub(len, Ordering::Relaxed);
                    c.dropped.fetch_add(1, Ordering::Relaxed);
                    return;
                }
            }
        }
    }
}

/// Sleeps a millisecond if `deadline` is set and not past: whether to try again.
fn wait_a_moment(deadline: Option<Instant>) -> bool {
    match deadline {
        Some(d) if Instant::now() < d => {
            std::thread::sleep(Duration::from_millis(1));
            true
        }
        _ => false,
    }
}

/// A running recorder.
pub struct Recorder {
    input: Option<RecorderInput>,
    thread: Option<JoinHandle<Result<WriterTotals, RecordError>>>,
}

#[derive(Default)]
pub(super) struct WriterTotals {
    pub(super) files: Vec<PathBuf>,
    pub(super) written: BTreeMap<String, u64>,
    pub(super) rejected: BTreeMap<String, u64>,
}

impl Recorder {
    /// Starts recording fleet `fleet` into `path` (split files get `.1`, `.2`, … before the
    /// extension). The file is created at once, so an unwritable path fails here.
    pub fn start(path: &Path, fleet: &str, opts: RecorderOptions) -> Result<Recorder, RecordError> {
        let (tx, rx) = sync_channel(opts.queue.max(1));
        let first = open(path, &opts, Duration::ZERO)?;
        let path = path.to_path_buf();
        let queued_bytes = Arc::new(AtomicU64::new(0));
        let max_bytes = opts.queue_bytes.max(1);
        let wait_when_full = opts.wait_when_full;
        let q = queued_bytes.clone();
        let thread = std::thread::Builder::new()
            .name("mcap-writer".into())
            .spawn(move || write_loop(path, first, rx, opts, &q))
            .map_err(|e| RecordError::Io {
                path: PathBuf::from("<thread>"),
                source: e,
            })?;
        Ok(Recorder {
            input: Some(RecorderInput {
                tx,
                queued_bytes,
                max_bytes,
                wait_when_full,
                fleet: Arc::new(fleet.to_string()),
                counters: Arc::default(),
            }),
            thread: Some(thread),
        })
    }

    /// The handle for the receive path.
    pub fn input(&self) -> RecorderInput {
        match &self.input {
            Some(i) => i.clone(),
            None => unreachable_input(),
        }
    }

    /// Drains the queue, finishes the file (summary and footer) and returns the counts.
    pub fn finish(mut self) -> Result<RecordStats, RecordError> {
        let input = self.input.take();
        let counters = input
            .as_ref()
            .map(|i| i.counters.clone())
            .unwrap_or_default();
        drop(input); // the writer thread ends when every sender is gone
        let totals = match self.thread.take() {
            Some(t) => t.join().map_err(|_| RecordError::Thread)??,
            None => WriterTotals::default(),
        };
        let mut stats = RecordStats {
            files: totals.files,
            channels: BTreeMap::new(),
            completeness: None,
        };
        for (k, c) in counters.lock().unwrap_or_else(|e| e.into_inner()).iter() {
            stats.channels.insert(
                k.clone(),
                ChannelCounts {
                    received: c.received.load(Ordering::Relaxed),
                    dropped: c.dropped.load(Ordering::Relaxed),
                    written: totals.written.get(k).copied().unwrap_or(0),
                    rejected: totals.rejected.get(k).copied().unwrap_or(0),
                    published: None,
                    resent: None,
                },
            );
        }
        Ok(stats)
    }
}

fn unreachable_input() -> RecorderInput {
    // `input` is only taken by `finish`, which consumes the recorder.
    let (tx, _rx) = sync_channel(1);
    RecorderInput {
        tx,
        queued_bytes: Arc::default(),
        max_bytes: 0,
        wait_when_full: None,
        fleet: Arc::new(String::new()),
        counters: Arc::default(),
    }
}

struct Open {
    path: PathBuf,
    writer: mcap::Writer<BufWriter<File>>,
    channels: BTreeMap<String, u16>,
    schemas: BTreeMap<Kind, u16>,
    encoded_schemas: BTreeMap<String, u16>,
    /// When the file was opened, on the writer's clock.
    opened: Duration,
    bytes: u64,
    seq: u32,
}

fn numbered(path: &Path, n: usize) -> PathBuf {
    if n == 0 {
        return path.to_path_buf();
    }
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_else(|| "run".into());
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_string())
        .unwrap_or_else(|| "mcap".into());
    path.with_file_name(format!("{stem}.{n}.{ext}"))
}

fn open(path: &Path, opts: &RecorderOptions, now: Duration) -> Result<Open, RecordError> {
    let file = File::create(path).map_err(|e| RecordError::Io {
        path: path.to_path_buf(),
        source: e,
    })?;
    let compression = match opts.compression {
        Compression::None => None,
        Compression::Lz4 => Some(mcap::Compression::Lz4),
        Compression::Zstd => Some(mcap::Compression::Zstd),
    };
    let mcap_err = |e| RecordError::Mcap {
        path: path.to_path_buf(),
        source: e,
    };
    let mut writer = mcap::WriteOptions::new()
        .compression(compression)
        .chunk_size(Some(opts.chunk_size))
        // zstd in the writer's own thread: mcap's default of one worker per physical core
        // takes CPU from the loop's threads and allocates a ~20 MiB context per file
        .compression_threads(0)
        .profile("")
        .library(concat!("ppc-fleet ", env!("CARGO_PKG_VERSION")))
        .create(BufWriter::new(file))
        .map_err(mcap_err)?;
    for (name, map) in &opts.metadata {
        writer
            .write_metadata(&mcap::records::Metadata {
                name: name.clone(),
                metadata: map.clone(),
            })
            .map_err(mcap_err)?;
    }
    writer.flush().map_err(mcap_err)?;
    Ok(Open {
        path: path.to_path_buf(),
        writer,
        channels: BTreeMap::new(),
        schemas: BTreeMap::new(),
        encoded_schemas: BTreeMap::new(),
        opened: now,
        bytes: 0,
        seq: 0,
    })
}

fn close(mut o: Open, totals: &mut WriterTotals) -> Result<(), RecordError> {
    o.writer.finish().map_err(|e| RecordError::Mcap {
        path: o.path.clone(),
        source: e,
    })?;
    totals.files.push(o.path.clone());
    Ok(())
}

/// How long the writer sleeps between drains of its queue. The recorder is off the control
/// loop's path, so it wakes at this pace and writes what queued meanwhile, rather than on
/// every message: on a small machine each wake-up of a thread that is not the loop's costs
/// the loop's own wake-ups latency (fleet-bench measures it: docs/realtime.md).
pub const WRITER_PACE: Duration = Duration::from_millis(10);

fn write_loop(
    base: PathBuf,
    first: Open,
    rx: Receiver<Item>,
    opts: RecorderOptions,
    queued_bytes: &AtomicU64,
) -> Result<WriterTotals, RecordError> {
    let mut totals = WriterTotals::default();
    let mut w = Writing::new(base, first, opts);
    let started = Instant::now();
    'run: loop {
        let mut item = match rx.recv_timeout(Duration::from_millis(200)) {
            Ok(i) => Some(i),
            Err(RecvTimeoutError::Timeout) => None,
            Err(RecvTimeoutError::Disconnected) => break,
        };
        // write what queued, then sleep a pace: one wake-up per pace, not per message
        while let Some(it) = item.take() {
            queued_bytes.fetch_sub(it.bytes.len() as u64, Ordering::Relaxed);
            w.write(it, started.elapsed(), &mut totals)?;
            item = match rx.try_recv() {
                Ok(i) => Some(i),
                Err(TryRecvError::Empty) => None,
                Err(TryRecvError::Disconnected) => break 'run,
            };
        }
        w.flush_if_due(started.elapsed())?;
        std::thread::sleep(WRITER_PACE);
    }
    w.close(&mut totals)?;
    Ok(totals)
}

/// How often the writer ends its chunk and flushes the file (a SIGKILLed recorder leaves a
/// file readable up to the last flush); every flush is one more chunk index in the summary.
pub const FLUSH_EVERY: Duration = Duration::from_millis(500);

/// The default `split_duration` of a recording ([`RecorderOptions::default`], `coordinator
/// run --split-duration`): the MCAP writer keeps every chunk's index until its file is
/// finished, so one file of a long run grows the recorder's memory without bound
/// (docs/fleet-scale.md, "Recorder memory"); a new file every so often bounds it.
pub const DEFAULT_SPLIT_DURATION: Duration = Duration::from_secs(120);

/// The file being written and what splitting needs. Its clock (`now`, the time since the
/// recorder started) is given by the caller: the writer thread's wall clock, or a simulated
/// one ([`super::clocked::ClockedWriter`]).
pub(super) struct Writing {
    base: PathBuf,
    cur: Open,
    file_no: usize,
    opts: RecorderOptions,
    last_flush: Duration,
}

impl Writing {
    fn new(base: PathBuf, first: Open, opts: RecorderOptions) -> Writing {
        let last_flush = first.opened;
        Writing {
            base,
            cur: first,
            file_no: 0,
            opts,
            last_flush,
        }
    }

    /// Opens the first file of a recording into `path`.
    pub(super) fn create(
        path: &Path,
        opts: RecorderOptions,
        now: Duration,
    ) -> Result<Writing, RecordError> {
        let first = open(path, &opts, now)?;
        Ok(Writing::new(path.to_path_buf(), first, opts))
    }

    /// Ends the chunk and flushes the file if [`FLUSH_EVERY`] has passed since the last.
    pub(super) fn flush_if_due(&mut self, now: Duration) -> Result<(), RecordError> {
        if now.saturating_sub(self.last_flush) < FLUSH_EVERY {
            return Ok(());
        }
        let cur = &mut self.cur;
        cur.writer.flush().map_err(|e| cur.err(e))?;
        self.last_flush = now;
        Ok(())
    }

    /// Finishes the current file (summary and footer).
    pub(super) fn close(self, totals: &mut WriterTotals) -> Result<(), RecordError> {
        close(self.cur, totals)
    }

    /// Writes one item at `now`, opening the next split file first when the current one is
    /// full (by size) or old enough (by duration).
    pub(super) fn write(
        &mut self,
        it: Item,
        now: Duration,
        totals: &mut WriterTotals,
    ) -> Result<(), RecordError> {
        let opts = &self.opts;
        let split = opts.split_size.is_some_and(|s| self.cur.bytes >= s)
            || opts
                .split_duration
                .is_some_and(|d| now.saturating_sub(self.cur.opened) >= d);
        if split {
            self.file_no += 1;
            let next = open(&numbered(&self.base, self.file_no), opts, now)?;
            close(std::mem::replace(&mut self.cur, next), totals)?;
        }
        let kind = match &it.what {
            What::Wire(kind) => *kind,
            What::Encoded(schema, log_time) => {
                let (schema, log_time) = (schema.clone(), *log_time);
                return self.write_encoded(it, &schema, log_time, totals);
            }
        };
        let cur = &mut self.cur;
        match kind.to_json(&it.encoding, &it.bytes) {
            Ok((t, json)) => {
                let schema = cur.schema(kind)?;
                let channel = cur.channel(&it.key, schema, "json")?;
                // log time = the message's run time; publish time = receipt
                let log_time = t
                    .filter(|t| t.is_finite() && *t >= 0.0)
                    .map(|t| (t * 1e9).round() as u64)
                    .unwrap_or(0);
                cur.message(channel, log_time, it.received_ns, &json)?;
                *totals.written.entry(it.key).or_default() += 1;
            }
            Err(e) => {
                tracing::debug!(key = %it.key, "recorder refused payload: {e}");
                *totals.rejected.entry(it.key).or_default() += 1;
            }
        }
        Ok(())
    }

    /// Writes a message encoded already on its channel, with its own schema.
    fn write_encoded(
        &mut self,
        it: Item,
        schema: &EncodedSchema,
        log_time: u64,
        totals: &mut WriterTotals,
    ) -> Result<(), RecordError> {
        let cur = &mut self.cur;
        let sid = match cur.encoded_schemas.get(&schema.name) {
            Some(id) => *id,
            None => {
                let id = cur
                    .writer
                    .add_schema(&schema.name, &schema.encoding, &schema.data)
                    .map_err(|e| cur.err(e))?;
                cur.encoded_schemas.insert(schema.name.clone(), id);
                id
            }
        };
        let channel = cur.channel(&it.key, sid, &schema.message_encoding)?;
        cur.message(channel, log_time, it.received_ns, &it.bytes)?;
        *totals.written.entry(it.key).or_default() += 1;
        Ok(())
    }
}

impl Open {
    fn err(&self, e: mcap::McapError) -> RecordError {
        RecordError::Mcap {
            path: self.path.clone(),
            source: e,
        }
    }

    /// The id of `kind`'s JSON schema, added the first time.
    fn schema(&mut self, kind: Kind) -> Result<u16, RecordError> {
        if let Some(id) = self.schemas.get(&kind) {
            return Ok(*id);
        }
        let schema = serde_json::to_vec(&kind.json_schema()).unwrap_or_default();
        let id = self
            .writer
            .add_schema(&kind.schema_name(), "jsonschema", &schema)
            .map_err(|e| self.err(e))?;
        self.schemas.insert(kind, id);
        Ok(id)
    }

    /// The id of `key`'s channel, added with `schema` and `encoding` the first time.
    fn channel(&mut self, key: &str, schema: u16, encoding: &str) -> Result<u16, RecordError> {
        if let Some(id) = self.channels.get(key) {
            return Ok(*id);
        }
        let id = self
            .writer
            .add_channel(schema, key, encoding, &BTreeMap::new())
            .map_err(|e| self.err(e))?;
        self.channels.insert(key.to_string(), id);
        Ok(id)
    }

    /// Writes one message on `channel`.
    fn message(
        &mut self,
        channel: u16,
        log_time: u64,
        publish_time: u64,
        data: &[u8],
    ) -> Result<(), RecordError> {
        self.seq = self.seq.wrapping_add(1);
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: self.seq,
            log_time,
            publish_time,
        };
        self.writer
            .write_to_known_channel(&header, data)
            .map_err(|e| self.err(e))?;
        self.bytes += data.len() as u64 + 40;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use node_runtime::ZenohCodec;
    use protocol::{StateMsg, WireMessage};

    fn state(n: usize) -> Vec<u8> {
        StateMsg {
            robot: "a".into(),
            run_id: 1,
            seq: 0,
            t: 0.0,
            x: vec![0.5; n],
            v: vec![0.0; n],
            d: vec![],
            u_applied: vec![],
            deadline_misses: 0,
            clamps: 0,
            rtt_ns: 0,
            late_rtt_ns: 0,
            tick_late_ns: 0,
        }
        .encode()
    }

    #[test]
    fn the_queue_is_bounded_in_bytes_and_what_it_refuses_is_counted_as_dropped() {
        let dir = std::env::temp_dir().join(format!("ppc-qbytes-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (small, big) = (state(2), state(200));
        assert!(small.len() < 100 && big.len() > 1000);
        let rec = Recorder::start(
            &dir.join("q.mcap"),
            "f",
            RecorderOptions {
                queue_bytes: 1000,
                ..RecorderOptions::default()
            },
        )
        .unwrap();
        let input = rec.input();
        let key = "ppc/f/robot/a/state";
        input.offer(key, &StateMsg::encoding(), big);
        input.offer(key, &StateMsg::encoding(), small);
        drop(input); // the writer ends when every input is gone
        let stats = rec.finish().unwrap();
        let c = &stats.channels[key];
        assert_eq!((c.received, c.written, c.dropped), (2, 1, 1), "{c:?}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
