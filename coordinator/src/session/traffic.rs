//! The robot traffic the monitors read: per-robot keys as received, batches decoded once into
//! their messages, one channel item per Zenoh message (a batch of 500 robots is one item, not
//! 500), stamped with its receipt; a full channel drops and counts. And the nodes' events.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

use node_runtime::node::unix_now_ns;
use protocol::{DecodeError, RejectCounter};
use tokio::sync::mpsc::{channel, Receiver};
use zenoh::handlers::{RingChannel, RingChannelHandler};
use zenoh::pubsub::Subscriber;
use zenoh::sample::Sample;

use super::error::zerr;
use super::RunError;
use crate::batch::{self, Traffic};

/// One channel item: when it was received (Unix ns) and what it carried.
pub type TrafficItem = (u64, Vec<Traffic>);

/// The node events subscriber (a ring: our own burst of closing events, which it also
/// receives, can never block the events publisher).
pub type NodeEvents = Subscriber<RingChannelHandler<Sample>>;

/// The monitors' view of the fleet's traffic, subscribed for the whole run.
pub struct TrafficFeed {
    /// The traffic, in order of receipt.
    pub rx: Receiver<TrafficItem>,
    /// Messages the channel dropped (the recorder has a queue of its own).
    pub lost: Arc<AtomicU64>,
    /// Payloads the subscribers could not decode.
    pub rejects: Arc<RejectCounter>,
    /// Events the nodes publish (a plant's joint-range events, safe stops).
    pub node_events: NodeEvents,
    _subs: Vec<Subscriber<()>>,
}

impl TrafficFeed {
    /// Subscribes: no subscriber on a loop key (it would be a second destination of every
    /// put on it): telemetry directly, states and commands from the plants' taps
    /// (`protocol::tap`).
    pub async fn subscribe(
        session: &zenoh::Session,
        keys: &protocol::FleetKeys,
        scope: crate::acl::TapScope,
    ) -> Result<TrafficFeed, RunError> {
        let (tx, rx) = channel::<TrafficItem>(1 << 16);
        let lost = Arc::new(AtomicU64::new(0));
        let offer = {
            let lost = lost.clone();
            move |items: Vec<Traffic>| {
                if tx.try_send((unix_now_ns(), items)).is_err() {
                    lost.fetch_add(1, Ordering::Relaxed);
                }
            }
        };
        let rejects = Arc::new(RejectCounter::default());
        let mut subs = Vec::new();
        for key in [keys.every_robot("telemetry"), keys.off_loop()[1].clone()] {
            let (offer, keys2, br) = (offer.clone(), keys.clone(), rejects.clone());
            let sub = session
                .declare_subscriber(key)
                .callback(move |s| {
                    let bytes = s.payload().to_bytes();
                    match batch::traffic_of(&keys2, s.key_expr().as_str(), s.encoding(), &bytes) {
                        Ok(items) if !items.is_empty() => offer(items),
                        Ok(_) => {}
                        Err((key, e)) => br.record(&key, &e),
                    }
                })
                .await
                .map_err(zerr("subscribing to robot traffic"))?;
            subs.push(sub);
        }
        subs.push(subscribe_taps(session, keys, scope, offer, rejects.clone()).await?);
        let node_events = session
            .declare_subscriber(keys.events())
            .with(RingChannel::new(1 << 12))
            .await
            .map_err(zerr("subscribing to node events"))?;
        Ok(TrafficFeed {
            rx,
            lost,
            rejects,
            node_events,
            _subs: subs,
        })
    }

    /// Messages the channel dropped so far.
    pub fn lost(&self) -> u64 {
        self.lost.load(Ordering::Relaxed)
    }
}

/// The plants' taps: every item decoded as if it had come on its own key.
async fn subscribe_taps(
    session: &zenoh::Session,
    keys: &protocol::FleetKeys,
    scope: crate::acl::TapScope,
    offer: impl Fn(Vec<Traffic>) + Send + Sync + 'static,
    br: Arc<RejectCounter>,
) -> Result<Subscriber<()>, RunError> {
    let keys2 = keys.clone();
    session
        .declare_subscriber(keys.every_tap())
        .callback(move |s| {
            let bytes = s.payload().to_bytes();
            let items = match batch::tap_items(s.encoding(), &bytes) {
                Ok(items) => items,
                Err(e) => return br.record(s.key_expr().as_str(), &e),
            };
            let mut all = Vec::new();
            for (key, enc, bytes) in items {
                if !scope.allows(s.key_expr().as_str(), &key) {
                    let e = DecodeError::Malformed(format!(
                        "the tap {} carries {key}, not its node's",
                        s.key_expr()
                    ));
                    br.record(&key, &e);
                    continue;
                }
                match batch::traffic_of(&keys2, &key, &enc, &bytes) {
                    Ok(t) => all.extend(t),
                    Err((key, e)) => br.record(&key, &e),
                }
            }
            if !all.is_empty() {
                offer(all);
            }
        })
        .await
        .map_err(zerr("subscribing to the plants' taps"))
}
