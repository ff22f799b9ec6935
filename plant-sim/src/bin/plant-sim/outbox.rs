//! The monitoring path of robots whose law runs in this process (`controller = "in-plant"`):
//! their states, commands and telemetry are not on any loop's critical path, so they leave
//! through a thread of their own on reliable publishers (`CongestionControl::Block`): a slow
//! subscriber (the coordinator's recorder) delays this thread, never the tick thread, and
//! nothing is dropped on the wire. The tick thread hands messages over a bounded queue and
//! never blocks; a full queue drops and counts, and the counts are logged at the end.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender, TrySendError};
use std::sync::Arc;
use std::thread::JoinHandle;

use protocol::CountedPublisher;

/// Queue capacity (messages): 10 s of five robots' three messages at 1 kHz.
pub const CAPACITY: usize = 1 << 17;

/// Which message an item is (for the counts).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    State = 0,
    Cmd = 1,
    Telemetry = 2,
}

/// One message to publish: on which publisher (an index into the outbox's publishers).
pub struct Item {
    pub publisher: usize,
    pub kind: Kind,
    pub bytes: Vec<u8>,
}

/// What the queue carries: messages, and markers that report when everything queued
/// before them went out.
enum Entry {
    Msg(Item),
    Flushed(SyncSender<()>),
}

/// What went out, per kind, and what the full queue dropped.
#[derive(Debug, Default)]
pub struct Counts {
    published: [AtomicU64; 3],
    failed: AtomicU64,
    dropped: AtomicU64,
}

impl Counts {
    /// (states, commands, telemetry) handed to Zenoh.
    pub fn published(&self) -> [u64; 3] {
        [0, 1, 2].map(|i| self.published[i].load(Ordering::Relaxed))
    }

    /// Messages the full queue dropped.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }

    /// Puts Zenoh refused.
    pub fn failed(&self) -> u64 {
        self.failed.load(Ordering::Relaxed)
    }
}

/// The tick thread's end of the queue; never blocks.
#[derive(Clone)]
pub struct Outbox {
    tx: SyncSender<Entry>,
    counts: Arc<Counts>,
}

impl Outbox {
    /// Starts the publishing thread over `publishers`; it ends when every outbox is dropped.
    pub fn start(publishers: Vec<CountedPublisher>) -> std::io::Result<(Outbox, JoinHandle<()>)> {
        let (tx, rx) = sync_channel::<Entry>(CAPACITY);
        let counts = Arc::new(Counts::default());
        let c2 = counts.clone();
        let h = std::thread::Builder::new()
            .name("outbox".into())
            .spawn(move || drain(rx, publishers, &c2))?;
        Ok((Outbox { tx, counts }, h))
    }

    /// Queues `item`; drops and counts it when the queue is full.
    pub fn send(&self, item: Item) {
        match self.tx.try_send(Entry::Msg(item)) {
            Ok(()) => {}
            Err(TrySendError::Full(_)) | Err(TrySendError::Disconnected(_)) => {
                self.counts.dropped.fetch_add(1, Ordering::Relaxed);
            }
        }
    }

    /// Waits (at most `timeout`) until everything queued so far went out; whether it did.
    pub fn flush(&self, timeout: std::time::Duration) -> bool {
        let (done_tx, done_rx) = sync_channel(1);
        let deadline = std::time::Instant::now() + timeout;
        let mut entry = Entry::Flushed(done_tx);
        // the queue may be full: retry until the deadline rather than block the caller
        loop {
            match self.tx.try_send(entry) {
                Ok(()) => break,
                Err(TrySendError::Full(e)) if std::time::Instant::now() < deadline => {
                    entry = e;
                    std::thread::sleep(std::time::Duration::from_millis(1));
                }
                Err(_) => return false,
            }
        }
        done_rx
            .recv_timeout(deadline.saturating_duration_since(std::time::Instant::now()))
            .is_ok()
    }

    /// The counts, shared: they stay readable after the outbox is gone.
    pub fn counts(&self) -> Arc<Counts> {
        self.counts.clone()
    }
}

fn drain(rx: Receiver<Entry>, publishers: Vec<CountedPublisher>, counts: &Counts) {
    for entry in rx {
        let item = match entry {
            Entry::Msg(item) => item,
            Entry::Flushed(done) => {
                let _ = done.try_send(());
                continue;
            }
        };
        let Some(p) = publishers.get(item.publisher) else {
            continue;
        };
        match p.put(item.bytes) {
            Ok(()) => {
                counts.published[item.kind as usize].fetch_add(1, Ordering::Relaxed);
            }
            Err(e) => {
                counts.failed.fetch_add(1, Ordering::Relaxed);
                tracing::warn!(key = %p.publisher().key_expr(), "publishing: {e}");
            }
        }
    }
}
