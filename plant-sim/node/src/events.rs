//! The plant's events leave through a thread of their own, so a congested or cut link can
//! delay them (they are published reliably, `CongestionControl::Block`) but never the tick
//! thread that simulates the robots.

use std::sync::mpsc::{channel, Sender};
use std::thread::JoinHandle;

use protocol::{EventMsg, WireMessage};
use zenoh::pubsub::Publisher;
use zenoh::Wait;

/// Where the tick thread sends events; never blocks.
#[derive(Clone)]
pub struct EventSink(Sender<EventMsg>);

impl EventSink {
    /// Starts the publishing thread; it ends when every sink is dropped.
    pub fn start(publisher: Publisher<'static>) -> std::io::Result<(EventSink, JoinHandle<()>)> {
        let (tx, rx) = channel::<EventMsg>();
        let h = std::thread::Builder::new()
            .name("events".into())
            .spawn(move || {
                for ev in rx {
                    if let Err(e) = publisher.put(ev.encode()).wait() {
                        tracing::warn!(kind = %ev.kind, "publishing an event: {e}");
                    }
                }
            })?;
        Ok((EventSink(tx), h))
    }

    /// Queues `ev` for publication.
    pub fn send(&self, ev: EventMsg) {
        let _ = self.0.send(ev);
    }
}
