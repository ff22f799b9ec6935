//! A publisher that counts its puts in the node's [`PutCounts`] (`protocol::published`:
//! what the coordinator checks its recording against).

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

use protocol::PutCounts;
use zenoh::pubsub::Publisher;
use zenoh::Wait;

/// A publisher that counts the puts Zenoh accepted, and which of them were re-sends.
#[derive(Debug)]
pub struct CountedPublisher {
    publisher: Publisher<'static>,
    puts: Arc<AtomicU64>,
    resent: Arc<AtomicU64>,
}

impl CountedPublisher {
    /// Counts `publisher`'s puts in `counts` under its key.
    pub fn new(publisher: Publisher<'static>, counts: &PutCounts) -> Self {
        let key = publisher.key_expr().as_str();
        let (puts, resent) = (counts.counter(key), counts.resent_counter(key));
        Self {
            publisher,
            puts,
            resent,
        }
    }

    /// Puts `bytes`, counting it when Zenoh accepted it.
    pub fn put(&self, bytes: Vec<u8>) -> zenoh::Result<()> {
        self.publisher.put(bytes).wait()?;
        self.puts.fetch_add(1, Ordering::Relaxed);
        Ok(())
    }

    /// Puts `bytes`, a message already put (a lockstep re-send, a cached answer to one):
    /// counted as a put and as a re-send, so the recording is expected to hold it once.
    pub fn put_resent(&self, bytes: Vec<u8>) -> zenoh::Result<()> {
        self.put(bytes)?;
        self.resent.fetch_add(1, Ordering::Relaxed);
        Ok(())
    }

    /// Counts a put on this publisher's key made another way (a one-off reliable put).
    pub fn count_one(&self) {
        self.puts.fetch_add(1, Ordering::Relaxed);
    }

    /// The publisher.
    pub fn publisher(&self) -> &Publisher<'static> {
        &self.publisher
    }
}
