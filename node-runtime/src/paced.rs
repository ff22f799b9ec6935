//! Puts that no loop waits for (a controller's telemetry), made by a thread of its own every
//! [`PACE_MS`] ms instead of in the loop's callback: on the loop's CPU a put wakes Zenoh's
//! transmit thread, and a second put right after the command's delays the command (measured:
//! 18 µs of a 135 µs round trip p50). The thread sleeps between rounds, so queueing wakes
//! nothing; the queue is bounded and never blocks (a full queue drops and counts).

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender, TryRecvError, TrySendError};
use std::sync::Arc;
use std::time::{Duration, Instant};

use crate::CountedPublisher;

/// How often the queue is drained (ms).
pub const PACE_MS: u64 = 5;

/// Queue capacity (puts): 131 072, over a second of 100 robots' telemetry at 1 kHz.
const CAPACITY: usize = 1 << 17;

enum Entry {
    Put(Arc<CountedPublisher>, Vec<u8>),
    Flushed(SyncSender<()>),
}

/// The senders' end; clones share one thread, which ends when the last clone is dropped.
#[derive(Clone)]
pub struct Paced {
    tx: SyncSender<Entry>,
    dropped: Arc<AtomicU64>,
}

impl Paced {
    /// Starts the thread (named `name`).
    pub fn start(name: &str) -> std::io::Result<Paced> {
        let (tx, rx) = sync_channel(CAPACITY);
        std::thread::Builder::new()
            .name(name.into())
            .spawn(move || drain(rx))?;
        Ok(Paced {
            tx,
            dropped: Arc::default(),
        })
    }

    /// Queues a put of `bytes` on `publisher`; drops and counts it when the queue is full.
    pub fn put(&self, publisher: &Arc<CountedPublisher>, bytes: Vec<u8>) {
        if let Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) =
            self.tx.try_send(Entry::Put(publisher.clone(), bytes))
        {
            self.dropped.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// Waits (at most `timeout`) until every put queued so far was made; whether it was.
    pub fn flush(&self, timeout: Duration) -> bool {
        let (done_tx, done_rx) = sync_channel(1);
        let deadline = Instant::now() + timeout;
        let mut entry = Entry::Flushed(done_tx);
        loop {
            match self.tx.try_send(entry) {
                Ok(()) => break,
                Err(TrySendError::Full(e)) if Instant::now() < deadline => {
                    entry = e;
                    std::thread::sleep(Duration::from_millis(1));
                }
                Err(_) => return false,
            }
        }
        done_rx
            .recv_timeout(deadline.saturating_duration_since(Instant::now()))
            .is_ok()
    }

    /// Puts the full queue dropped.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }
}

fn drain(rx: Receiver<Entry>) {
    let period = Duration::from_millis(PACE_MS);
    let mut next = Instant::now() + period;
    loop {
        std::thread::sleep(next.saturating_duration_since(Instant::now()));
        next = (next + period).max(Instant::now());
        loop {
            match rx.try_recv() {
                Ok(Entry::Put(p, bytes)) => {
                    if let Err(e) = p.put(bytes) {
                        tracing::debug!(key = %p.publisher().key_expr(), "publishing: {e}");
                    }
                }
                Ok(Entry::Flushed(done)) => {
                    let _ = done.try_send(());
                }
                Err(TryRecvError::Empty) => break,
                Err(TryRecvError::Disconnected) => return,
            }
        }
    }
}
