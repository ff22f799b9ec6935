//! The subscribers of `coordinator record` and where their payloads go: held until the run's
//! metadata is known (the recorder writes it first in the file), then into the recorder.
//!
//! A fleet this coordinator does not run has no taps for it (a replay produces none), so it
//! subscribes to the robot keys themselves, the batches, references, events and run markers.
//! On a live fleet that makes it one more destination of every loop message (the cost
//! docs/recording.md measures); on a replay it costs nothing.

use std::sync::{Arc, Mutex};

use node_runtime::ZenohCodec;
use protocol::{FleetKeys, RunMsg};
use tokio::sync::mpsc::{unbounded_channel, UnboundedReceiver};
use zenoh::bytes::Encoding;
use zenoh::pubsub::Subscriber;

use super::error::zerr;
use super::ReplayError;
use crate::record::RecorderInput;

/// Most payloads held before the recorder starts (more are dropped and counted).
pub const MAX_PENDING: usize = 1 << 18;

/// A payload held: key, encoding, bytes, receipt (Unix ns).
type Held = (String, Encoding, Vec<u8>, u64);

enum State {
    Pending(Vec<Held>),
    Live(RecorderInput),
    Closed,
}

/// Where the subscribers' payloads go.
pub struct Sink {
    state: Mutex<State>,
    dropped: std::sync::atomic::AtomicU64,
}

impl Default for Sink {
    fn default() -> Self {
        Sink {
            state: Mutex::new(State::Pending(Vec::new())),
            dropped: Default::default(),
        }
    }
}

impl Sink {
    fn offer(&self, key: &str, enc: &Encoding, bytes: Vec<u8>) {
        let mut s = self.state.lock().unwrap_or_else(|e| e.into_inner());
        match &mut *s {
            State::Pending(v) if v.len() < MAX_PENDING => {
                let now = node_runtime::node::unix_now_ns();
                v.push((key.into(), enc.clone(), bytes, now))
            }
            State::Pending(_) => {
                self.dropped
                    .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            }
            State::Live(input) => input.offer(key, enc, bytes),
            State::Closed => {}
        }
    }

    /// Hands what was held (with its receipt times), then every payload after it, to `input`.
    pub fn go_live(&self, input: RecorderInput) {
        let mut s = self.state.lock().unwrap_or_else(|e| e.into_inner());
        if let State::Pending(held) = std::mem::replace(&mut *s, State::Closed) {
            for (key, enc, bytes, received_ns) in held {
                input.offer_received(&key, &enc, bytes, received_ns);
            }
        }
        *s = State::Live(input);
    }

    /// Stops taking payloads (the recorder's input is released).
    pub fn close(&self) {
        *self.state.lock().unwrap_or_else(|e| e.into_inner()) = State::Closed;
    }

    /// Payloads dropped because too many were held before the run started.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(std::sync::atomic::Ordering::Relaxed)
    }
}

/// What `coordinator record` subscribes to: every robot key, every batch, the references,
/// the events, and the run markers (last, so once it matches, all do).
pub fn keys_of(keys: &FleetKeys) -> Vec<String> {
    vec![
        keys.every_robot("*"),
        keys.batch_all(),
        keys.reference("*"),
        keys.events(),
        keys.run(),
    ]
}

/// The subscribers feeding `sink`, and the run markers as they arrive.
pub async fn subscribe(
    session: &zenoh::Session,
    keys: &FleetKeys,
    sink: Arc<Sink>,
) -> Result<(Vec<Subscriber<()>>, UnboundedReceiver<RunMsg>), ReplayError> {
    let (tx, rx) = unbounded_channel();
    let run_key = keys.run();
    let mut subs = Vec::new();
    for key in keys_of(keys) {
        let (sink, tx, is_run) = (sink.clone(), tx.clone(), key == run_key);
        let sub = session
            .declare_subscriber(key)
            .callback(move |s| {
                let bytes = s.payload().to_bytes().to_vec();
                if is_run {
                    if let Ok(m) = RunMsg::decode(s.encoding(), &bytes) {
                        let _ = tx.send(m);
                    }
                }
                sink.offer(s.key_expr().as_str(), s.encoding(), bytes);
            })
            .await
            .map_err(zerr("subscribing the recorder"))?;
        subs.push(sub);
    }
    Ok((subs, rx))
}
