//! Work that no loop waits for, done by a thread of its own every few ms instead of in the
//! loop: [`Paced`] is the bounded queue to that thread, and a [`Drain`] says what the thread
//! does with each item and at the end of each round. A controller's telemetry puts
//! ([`Puts`], every [`PACE_MS`] ms) and a plant-sim's tap go through it: on the loop's CPU a
//! put wakes Zenoh's transmit thread, and a second put right after the command's delays the
//! command (measured: 18 µs of a 135 µs round trip p50). The thread sleeps between rounds
//! rather than wait on the queue, so queueing wakes nothing; the queue never blocks (a full
//! queue drops and counts).

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender, TryRecvError, TrySendError};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crate::CountedPublisher;

/// How often a controller's telemetry queue is drained (ms).
pub const PACE_MS: u64 = 5;

/// Queue capacity of the telemetry puts: 131 072, over a second of 100 robots' telemetry at
/// 1 kHz.
const CAPACITY: usize = 1 << 17;

/// What the paced thread does with what was queued.
pub trait Drain: Send + 'static {
    /// What the queue carries.
    type Item: Send + 'static;

    /// Handles one item, in queue order.
    fn take(&mut self, item: Self::Item);

    /// The round is over (also before a flush or close is acknowledged and when the last
    /// sender is gone): send what is held.
    fn end_round(&mut self) {}
}

/// What the queue carries: items, and markers that report when everything queued before
/// them was handled.
enum Entry<T> {
    Item(T),
    Flushed(SyncSender<()>),
    /// Handle what is held and end the thread (clones of the queue may outlive it).
    Close(SyncSender<()>),
}

/// The senders' end; clones share one thread, which ends when the last clone is dropped
/// or on [`Paced::close`].
pub struct Paced<T> {
    tx: SyncSender<Entry<T>>,
    dropped: Arc<AtomicU64>,
}

impl<T> Clone for Paced<T> {
    fn clone(&self) -> Self {
        Paced {
            tx: self.tx.clone(),
            dropped: self.dropped.clone(),
        }
    }
}

impl<T: Send + 'static> Paced<T> {
    /// Starts the thread (named `name`) draining into `drain` every `period`, with a queue
    /// of `capacity` items.
    pub fn start<D: Drain<Item = T>>(
        name: &str,
        period: Duration,
        capacity: usize,
        drain: D,
    ) -> std::io::Result<(Paced<T>, JoinHandle<()>)> {
        let (tx, rx) = sync_channel(capacity);
        let h = std::thread::Builder::new()
            .name(name.into())
            .spawn(move || run(rx, drain, period))?;
        let dropped = Arc::default();
        Ok((Paced { tx, dropped }, h))
    }

    /// Queues `item`; whether it was (a full queue drops and counts it).
    pub fn send(&self, item: T) -> bool {
        match self.tx.try_send(Entry::Item(item)) {
            Ok(()) => true,
            Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) => {
                self.dropped.fetch_add(1, Ordering::Relaxed);
                false
            }
        }
    }

    /// Waits (at most `timeout`) until everything queued so far was handled; whether it was.
    pub fn flush(&self, timeout: Duration) -> bool {
        self.mark(Entry::Flushed, timeout)
    }

    /// Handles everything queued so far and ends the thread (waiting at most `timeout`);
    /// whether it did. Later sends are dropped and counted.
    pub fn close(&self, timeout: Duration) -> bool {
        self.mark(Entry::Close, timeout)
    }

    /// Items the full queue dropped.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }

    fn mark(&self, marker: fn(SyncSender<()>) -> Entry<T>, timeout: Duration) -> bool {
        let (done_tx, done_rx) = sync_channel(1);
        let deadline = Instant::now() + timeout;
        let mut entry = marker(done_tx);
        // the queue may be full: retry until the deadline rather than block the caller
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
}

/// The paced thread: every `period` it takes what queued meanwhile and hands it to `drain`.
fn run<D: Drain>(rx: Receiver<Entry<D::Item>>, mut drain: D, period: Duration) {
    let mut next = Instant::now() + period;
    loop {
        std::thread::sleep(next.saturating_duration_since(Instant::now()));
        next = (next + period).max(Instant::now());
        loop {
            match rx.try_recv() {
                Ok(Entry::Item(item)) => drain.take(item),
                Ok(Entry::Flushed(done)) => {
                    drain.end_round();
                    let _ = done.try_send(());
                }
                Ok(Entry::Close(done)) => {
                    drain.end_round();
                    let _ = done.try_send(());
                    return;
                }
                Err(TryRecvError::Empty) => break,
                Err(TryRecvError::Disconnected) => {
                    drain.end_round();
                    return;
                }
            }
        }
        drain.end_round();
    }
}

/// The [`Drain`] of puts on counted publishers (a controller's telemetry): each is made as
/// it is taken.
#[derive(Debug, Default)]
pub struct Puts;

impl Drain for Puts {
    type Item = (Arc<CountedPublisher>, Vec<u8>);

    fn take(&mut self, (p, bytes): Self::Item) {
        if let Err(e) = p.put(bytes) {
            tracing::debug!(key = %p.publisher().key_expr(), "publishing: {e}");
        }
    }
}

/// The queue of paced puts.
pub type PacedPuts = Paced<(Arc<CountedPublisher>, Vec<u8>)>;

impl PacedPuts {
    /// Starts the thread (named `name`) making the queued puts every [`PACE_MS`] ms; it ends
    /// when the last clone is dropped.
    pub fn start_puts(name: &str) -> std::io::Result<PacedPuts> {
        let period = Duration::from_millis(PACE_MS);
        Ok(Paced::start(name, period, CAPACITY, Puts)?.0)
    }

    /// Queues a put of `bytes` on `publisher`; drops and counts it when the queue is full.
    pub fn put(&self, publisher: &Arc<CountedPublisher>, bytes: Vec<u8>) {
        self.send((publisher.clone(), bytes));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Mutex;

    /// Records what it takes and how many rounds ended.
    struct Log(Arc<Mutex<(Vec<u32>, u32)>>);

    impl Drain for Log {
        type Item = u32;
        fn take(&mut self, item: u32) {
            self.0.lock().unwrap().0.push(item);
        }
        fn end_round(&mut self) {
            self.0.lock().unwrap().1 += 1;
        }
    }

    #[test]
    fn items_are_handled_in_order_flushed_closed_and_a_full_queue_drops() {
        let log = Arc::new(Mutex::new((Vec::new(), 0)));
        let period = Duration::from_millis(5);
        let (q, h) = Paced::start("test", period, 4, Log(log.clone())).unwrap();
        assert!(q.send(1) && q.send(2));
        assert!(q.flush(Duration::from_secs(2)));
        assert_eq!(log.lock().unwrap().0, [1, 2]);
        assert!(log.lock().unwrap().1 >= 1);
        let sent = (0..10).filter(|&i| q.send(10 + i)).count() as u64;
        assert_eq!(sent + q.dropped(), 10);
        assert!(q.close(Duration::from_secs(2)));
        h.join().unwrap();
        assert_eq!(log.lock().unwrap().0.len() as u64, 2 + sent);
        assert!(!q.send(99));
    }
}
