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

use zenoh::pubsub::Publisher;
use zenoh::Wait;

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
    tx: SyncSender<Item>,
    counts: Arc<Counts>,
}

impl Outbox {
    /// Starts the publishing thread over `publishers`; it ends when every outbox is dropped.
    pub fn start(publishers: Vec<Publisher<'static>>) -> std::io::Result<(Outbox, JoinHandle<()>)> {
        let (tx, rx) = sync_channel::<Item>(CAPACITY);
        let counts = Arc::new(Counts::default());
        let c2 = counts.clone();
        let h = std::thread::Builder::new()
            .name("outbox".into())
            .spawn(move || drain(rx, publishers, &c2))?;
        Ok((Outbox { tx, counts }, h))
    }

    /// Queues `item`; drops and counts it when the queue is full.
    pub fn send(&self, item: Item) {
        match self.tx.try_send(item) {
            Ok(()) => {}
            Err(TrySendError::Full(_)) | Err(TrySendError::Disconnected(_)) => {
                self.counts.dropped.fetch_add(1, Ordering::Relaxed);
            }
        }
    }

    /// The counts, shared: they stay readable after the outbox is gone.
    pub fn counts(&self) -> Arc<Counts> {
        self.counts.clone()
    }
}

fn drain(rx: Receiver<Item>, publishers: Vec<Publisher<'static>>, counts: &Counts) {
    for item in rx {
        let Some(p) = publishers.get(item.publisher) else {
            continue;
        };
        match p.put(item.bytes).wait() {
            Ok(()) => {
                counts.published[item.kind as usize].fetch_add(1, Ordering::Relaxed);
            }
            Err(e) => {
                counts.failed.fetch_add(1, Ordering::Relaxed);
                tracing::warn!(key = %p.key_expr(), "publishing: {e}");
            }
        }
    }
}
