//! Typed subscriptions: each sample is decoded as one message type (its `Encoding` built
//! once, [`Decoder`]) and handed on with what the subscriber stamped on arrival; a payload
//! that does not decode, and a message the handler refuses ([`Received::refuse`], per
//! message or per item of a batch), is counted in the node's [`RejectCounter`]. The
//! subscriptions on the loop (states, commands, their batches) and the streamed references
//! go through here.

use std::sync::Arc;

use protocol::{DecodeError, RejectCounter, WireMessage};
use zenoh::pubsub::Subscriber;
use zenoh::sample::Sample;
use zenoh::Session;

use crate::codec::Decoder;

/// A sample that decoded: the sample, its payload, and where to count a refusal.
pub struct Received<'a> {
    /// The sample.
    pub sample: &'a Sample,
    /// Its payload, as received.
    pub bytes: &'a [u8],
    key: &'a str,
    rejects: &'a RejectCounter,
}

impl Received<'_> {
    /// Counts a refused message (or item of a batch) as malformed, for `why`.
    pub fn refuse(&self, why: &str) {
        self.rejects
            .record(self.key, &DecodeError::Malformed(why.into()));
    }
}

/// Subscribes `key`: on each sample `stamp` runs first (the arrival time, before decoding),
/// then the payload is decoded as `T` and handed to `on` with the stamp; payloads that do
/// not decode are counted in `rejects` under `key`.
pub async fn subscribe_decoded<T, S, G, F>(
    session: &Session,
    key: String,
    rejects: Arc<RejectCounter>,
    stamp: G,
    on: F,
) -> zenoh::Result<Subscriber<()>>
where
    T: WireMessage + 'static,
    G: Fn() -> S + Send + Sync + 'static,
    F: Fn(S, T, &Received<'_>) + Send + Sync + 'static,
{
    let (decoder, k2) = (Decoder::<T>::new(), key.clone());
    session
        .declare_subscriber(key)
        .callback(move |sample| {
            let at = stamp();
            let bytes = sample.payload().to_bytes();
            match decoder.decode(sample.encoding(), &bytes) {
                Ok(m) => on(
                    at,
                    m,
                    &Received {
                        sample: &sample,
                        bytes: &bytes,
                        key: &k2,
                        rejects: &rejects,
                    },
                ),
                Err(e) => rejects.record(&k2, &e),
            }
        })
        .await
}
