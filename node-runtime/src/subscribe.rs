//! Typed subscriptions: each sample is decoded as one message type (its `Encoding` built
//! once, [`Decoder`]) and handed on with what the subscriber stamped on arrival; a payload
//! that does not decode, and a message the handler refuses ([`Received::refuse`], per
//! message or per item of a batch), is counted in the node's [`RejectCounter`]. The
//! subscriptions on the loop (states, commands, their batches) and the streamed references
//! go through [`subscribe_decoded`] (in Zenoh's callback); the run messages through
//! [`Pulled`] (read from the node's task).

use std::sync::Arc;

use protocol::{DecodeError, RejectCounter, WireMessage};
use zenoh::handlers::FifoChannelHandler;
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

    /// Counts a well-formed message (or item of a batch) refused for its sequence number
    /// `seq`, outside what the receiver accepts now (`window`).
    pub fn refuse_seq(&self, seq: u64, window: &dyn std::fmt::Display) {
        self.rejects.record_out_of_window(self.key, seq, window);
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

/// A typed subscription read from a task (`recv`), not in Zenoh's callback: the samples
/// queue in Zenoh's default channel; those that do not decode as `T` are counted in the
/// node's [`RejectCounter`] under the key and skipped. The nodes' `RunMsg` subscriptions.
pub struct Pulled<T> {
    subscriber: Subscriber<FifoChannelHandler<Sample>>,
    decoder: Decoder<T>,
    key: String,
    rejects: Arc<RejectCounter>,
}

impl<T: WireMessage> Pulled<T> {
    /// Subscribes `key`, counting undecodable payloads in `rejects`.
    pub async fn declare(
        session: &Session,
        key: String,
        rejects: Arc<RejectCounter>,
    ) -> zenoh::Result<Self> {
        let subscriber = session.declare_subscriber(key.clone()).await?;
        Ok(Self {
            subscriber,
            decoder: Decoder::new(),
            key,
            rejects,
        })
    }

    /// The next message that decodes; `None` once the subscription is closed. Cancel-safe
    /// (a `tokio::select!` branch): a sample is taken only when it is handed back or counted.
    pub async fn recv(&self) -> Option<T> {
        loop {
            let sample = self.subscriber.recv_async().await.ok()?;
            let bytes = sample.payload().to_bytes();
            match self.decoder.decode(sample.encoding(), &bytes) {
                Ok(m) => return Some(m),
                Err(e) => self.rejects.record(&self.key, &e),
            }
        }
    }
}
