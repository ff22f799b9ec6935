//! The tap thread (`protocol::tap`, a [`Paced`] queue): everything of this node the recorder needs and no loop
//! waits for leaves through here, gathered into one `ppc.Tap/v1` message every
//! [`TAP_PERIOD_MS`] ms on `ppc/<fleet>/tap/<node>` (the thread sleeps between rounds, so
//! handing it a message wakes nothing):
//!
//! * copies of the loop's messages — the states this node published to a separate
//!   controller and the commands that reached it — so the recorder needs no subscriber on a
//!   loop key;
//! * the states and commands of robots whose law runs in this process (also put, best
//!   effort, on their own keys for outside subscribers); their telemetry is put on its own
//!   key, reliably, from this thread, since the recorder subscribes to telemetry keys.
//!
//! The tap's publisher is below the loop's priority. In lockstep it is reliable
//! (`CongestionControl::Block`): a slow recorder delays this thread, never the tick thread,
//! and nothing is dropped on the wire. In realtime it drops under congestion
//! ([`Outbox::set_lossy`]), as the loop's own messages do: a blocking tap made the host's
//! router wait on a link that was down — the tap goes to the coordinator's host — and hold up
//! everything else this node sent through it, so a cut of a host's uplink safe-stopped the
//! robots whose loop never leaves that host (found by the soak, docs/soak.md). The recording
//! then misses what a congested link dropped, as for the loop's messages. The tick thread and the command callbacks hand items over a bounded
//! queue and never block; a full queue drops and counts, and the counts are logged at the end.
//! In lockstep, where no deadline binds, the tick thread waits for the tap instead
//! ([`Outbox::keep_up`]): a run whose laws all run in this process has nothing else pacing
//! it, and would outrun the tap and drop the recording's last seconds.

use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

use node_runtime::paced::{Drain, Paced};

use protocol::tap::{TAP_MAX_BYTES, TAP_MAX_ITEMS, TAP_PERIOD_MS};
use protocol::{TapItem, TapMsg, WireMessage};
use zenoh::pubsub::Publisher;
use zenoh::Wait;

/// Queue capacity (messages): 10 s of five robots' three messages at 1 kHz.
pub const CAPACITY: usize = 1 << 17;

/// Lockstep: items queued since the last flush past which the tick thread waits for the tap
/// ([`Outbox::keep_up`]), a quarter of the queue, so the command callbacks' copies still fit.
const LOCKSTEP_BACKLOG: usize = CAPACITY / 4;

/// Lockstep: how long the tick thread waits for the tap before it goes on (and the queue may
/// drop): a recorder that stopped reading must not hold the run forever.
const LOCKSTEP_FLUSH_TIMEOUT: Duration = Duration::from_secs(10);

/// Which message an item is (for the counts).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    State = 0,
    Cmd = 1,
    Telemetry = 2,
}

/// Where an item goes: its key and encoding, whether it is recorded through the tap, and —
/// for a message no loop carries (an in-plant law's) — the node's put counter of that key
/// and a publisher on the key itself. A copy of a loop message has neither: its loop put was
/// counted, and outside subscribers have the loop's key.
///
/// * An in-plant state or command: tapped, and put on its key best effort for outside
///   subscribers (dropping rather than holding the tap up); counted when its tap went out.
/// * An in-plant telemetry message: not tapped (the recorder subscribes to telemetry keys),
///   put on its key reliably; counted when that put was accepted.
#[derive(Debug, Clone)]
pub struct TapKey {
    pub key: Arc<str>,
    pub encoding: Arc<str>,
    pub tapped: bool,
    pub counter: Option<Arc<AtomicU64>>,
    pub also: Option<Arc<Publisher<'static>>>,
}

impl TapKey {
    /// A copy of what is published (or received) on `key`.
    pub fn copy(key: &str, encoding: &zenoh::bytes::Encoding) -> TapKey {
        TapKey {
            key: key.into(),
            encoding: encoding.to_string().into(),
            tapped: true,
            counter: None,
            also: None,
        }
    }

    /// A message no loop carries, put on the key of `publisher` and counted in `counts`
    /// under it; recorded through the tap when `tapped`, else by a subscriber of that key.
    pub fn own(publisher: Publisher<'static>, counts: &protocol::PutCounts, tapped: bool) -> Self {
        let copy = TapKey::copy(publisher.key_expr().as_str(), publisher.encoding());
        TapKey {
            tapped,
            counter: Some(counts.counter(&copy.key)),
            also: Some(Arc::new(publisher)),
            ..copy
        }
    }
}

/// One message for the tap.
pub struct Item {
    pub to: TapKey,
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
    /// (states, commands, telemetry) handed to Zenoh inside a tap.
    pub fn published(&self) -> [u64; 3] {
        [0, 1, 2].map(|i| self.published[i].load(Ordering::Relaxed))
    }

    /// Messages the full queue dropped.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }

    /// Messages whose tap Zenoh refused.
    pub fn failed(&self) -> u64 {
        self.failed.load(Ordering::Relaxed)
    }
}

/// The senders' end of the queue; never blocks.
#[derive(Clone)]
pub struct Outbox {
    paced: Paced<Item>,
    counts: Arc<Counts>,
    /// Whether taps go out on the dropping publisher (the run is realtime).
    lossy: Arc<AtomicBool>,
    /// Items queued since the last [`Outbox::keep_up`] flush.
    since_flush: Arc<AtomicUsize>,
}

impl Outbox {
    /// Starts the tap thread publishing node `node`'s taps on `tap`; it ends when every
    /// outbox is dropped (after sending what it holds).
    /// `tap` is the reliable publisher, `lossy` the same key's dropping one.
    pub fn start(
        tap: Publisher<'static>,
        lossy: Publisher<'static>,
        node: String,
    ) -> std::io::Result<(Outbox, JoinHandle<()>)> {
        let counts = Arc::new(Counts::default());
        let period = Duration::from_millis(TAP_PERIOD_MS);
        let is_lossy = Arc::new(AtomicBool::new(false));
        let tap = Tap::new([tap, lossy], is_lossy.clone(), node, counts.clone());
        let (paced, h) = Paced::start("tap", period, CAPACITY, tap)?;
        let since_flush = Arc::default();
        Ok((
            Outbox {
                paced,
                counts,
                lossy: is_lossy,
                since_flush,
            },
            h,
        ))
    }

    /// Queues `item`; drops and counts it when the queue is full.
    pub fn send(&self, item: Item) {
        self.since_flush.fetch_add(1, Ordering::Relaxed);
        if !self.paced.send(item) {
            self.counts.dropped.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// Lockstep, once per tick on the tick thread: once a quarter of the queue was queued
    /// since the last time, waits until the tap sent it (at most 10 s), so a lockstep run
    /// goes at the tap's pace rather than drop; whether the tap kept up.
    pub fn keep_up(&self) -> bool {
        if self.since_flush.load(Ordering::Relaxed) < LOCKSTEP_BACKLOG {
            return true;
        }
        self.since_flush.store(0, Ordering::Relaxed);
        self.paced.flush(LOCKSTEP_FLUSH_TIMEOUT)
    }

    /// Waits (at most `timeout`) until everything queued so far went out; whether it did.
    pub fn flush(&self, timeout: Duration) -> bool {
        self.paced.flush(timeout)
    }

    /// Sends everything queued so far and ends the thread (waiting at most `timeout`);
    /// whether it did. Later sends are dropped and counted.
    pub fn close(&self, timeout: Duration) -> bool {
        self.paced.close(timeout)
    }

    /// Taps drop under congestion from now on (a realtime run), or are reliable (lockstep).
    pub fn set_lossy(&self, lossy: bool) {
        self.lossy.store(lossy, Ordering::Relaxed);
    }

    /// The counts, shared: they stay readable after the outbox is gone.
    pub fn counts(&self) -> Arc<Counts> {
        self.counts.clone()
    }
}

/// The tap being gathered.
struct Tap {
    /// The reliable publisher and the dropping one, on the same key.
    publishers: [Publisher<'static>; 2],
    lossy: Arc<AtomicBool>,
    node: String,
    items: Vec<Item>,
    bytes: usize,
    counts: Arc<Counts>,
}

/// Every [`TAP_PERIOD_MS`] ms the tap thread takes what queued meanwhile and sends it.
impl Drain for Tap {
    type Item = Item;

    fn take(&mut self, item: Item) {
        self.push(item);
    }

    fn end_round(&mut self) {
        self.send();
    }
}

impl Tap {
    fn new(
        publishers: [Publisher<'static>; 2],
        lossy: Arc<AtomicBool>,
        node: String,
        counts: Arc<Counts>,
    ) -> Tap {
        Tap {
            publishers,
            lossy,
            node,
            items: Vec::new(),
            bytes: 0,
            counts,
        }
    }

    fn push(&mut self, item: Item) {
        if !item.to.tapped {
            return put_direct(item, &self.counts);
        }
        if let Some(p) = &item.to.also {
            if let Err(e) = p.put(item.bytes.clone()).wait() {
                tracing::debug!(key = %p.key_expr(), "publishing: {e}");
            }
        }
        let size = item.bytes.len() + item.to.key.len() + item.to.encoding.len();
        if size > TAP_MAX_BYTES {
            // no message of ours is this large; one that is would make its tap undecodable
            self.counts.failed.fetch_add(1, Ordering::Relaxed);
            return tracing::warn!(key = %item.to.key, size, "not tapped: larger than a tap");
        }
        if self.bytes + size > TAP_MAX_BYTES {
            self.send();
        }
        self.bytes += size;
        self.items.push(item);
        if self.items.len() >= TAP_MAX_ITEMS {
            self.send();
        }
    }

    /// Publishes the items held as one tap message, counting each.
    fn send(&mut self) {
        self.bytes = 0;
        if self.items.is_empty() {
            return;
        }
        let items = std::mem::take(&mut self.items);
        let msg = TapMsg {
            node: self.node.clone(),
            items: items
                .iter()
                .map(|i| TapItem {
                    key: i.to.key.to_string(),
                    encoding: i.to.encoding.to_string(),
                    bytes: i.bytes.clone(),
                })
                .collect(),
        };
        let publisher = &self.publishers[usize::from(self.lossy.load(Ordering::Relaxed))];
        match publisher.put(msg.encode()).wait() {
            Ok(()) => {
                for i in &items {
                    self.counts.published[i.kind as usize].fetch_add(1, Ordering::Relaxed);
                    if let Some(c) = &i.to.counter {
                        c.fetch_add(1, Ordering::Relaxed);
                    }
                }
            }
            Err(e) => {
                self.counts
                    .failed
                    .fetch_add(items.len() as u64, Ordering::Relaxed);
                tracing::warn!(key = %publisher.key_expr(), "publishing the tap: {e}");
            }
        }
    }
}

/// An untapped item: put on its own key, counted when accepted.
fn put_direct(item: Item, counts: &Counts) {
    let Some(p) = &item.to.also else { return };
    match p.put(item.bytes).wait() {
        Ok(()) => {
            counts.published[item.kind as usize].fetch_add(1, Ordering::Relaxed);
            if let Some(c) = &item.to.counter {
                c.fetch_add(1, Ordering::Relaxed);
            }
        }
        Err(e) => {
            counts.failed.fetch_add(1, Ordering::Relaxed);
            tracing::warn!(key = %p.key_expr(), "publishing: {e}");
        }
    }
}
