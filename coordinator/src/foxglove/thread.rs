//! The view's thread and the handle the pump offers to: a thread of its own with a
//! single-threaded tokio runtime (the server's tasks and the worker share it, so neither
//! takes a worker of the coordinator's runtime), fed through a bounded queue whose `offer`
//! never waits (a full queue drops and counts).

use std::net::SocketAddr;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

use tokio::sync::mpsc::{channel, error::TryRecvError, Receiver, Sender};

use super::live::Live;
use super::worker::{Outputs, VizItem, Worker};
use crate::fleet::Fleet;
use crate::record::RecorderInput;
use crate::scene::{fleet_scene, RobotScene};

/// How often the thread takes what queued: it wakes at this pace, not per item.
pub const VIZ_PACE: Duration = Duration::from_millis(10);

/// Items the queue holds (one per pump turn, so about five seconds of them).
pub const VIZ_QUEUE: usize = 1024;

/// What the view does.
#[derive(Debug, Clone, PartialEq)]
pub struct VizOptions {
    /// Serve a Foxglove WebSocket on this `HOST:PORT` (none: only the recording's channels).
    pub addr: Option<String>,
    /// States, commands and telemetry per robot per run-time second.
    pub hz: f64,
}

/// Why the view did not start.
#[derive(Debug, thiserror::Error)]
pub enum VizError {
    /// The server did not start.
    #[error(transparent)]
    Live(#[from] super::live::LiveError),
    /// The thread or its runtime did not start.
    #[error("foxglove thread: {0}")]
    Thread(String),
}

/// The handle the pump offers to: cheap to clone, never blocks.
#[derive(Clone)]
pub struct VizInput {
    tx: Sender<VizItem>,
    dropped: Arc<AtomicU64>,
}

impl VizInput {
    /// A queue of `capacity` items and its receiving end (what [`Viz::start`] gives its thread).
    pub fn channel(capacity: usize) -> (VizInput, Receiver<VizItem>) {
        let (tx, rx) = channel(capacity.max(1));
        let input = VizInput {
            tx,
            dropped: Arc::default(),
        };
        (input, rx)
    }

    /// Items dropped because the queue was full.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }

    /// Queues `item`, or drops and counts it when the queue is full.
    pub fn offer(&self, item: VizItem) {
        if self.tx.try_send(item).is_err() {
            self.dropped.fetch_add(1, Ordering::Relaxed);
        }
    }
}

/// What the view did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct VizTotals {
    /// 3D messages sent (FrameTransforms, SceneUpdate, Log).
    pub sent: u64,
    /// Pump items the full queue dropped.
    pub dropped: u64,
}

/// The running view.
pub struct Viz {
    input: Option<VizInput>,
    thread: Option<JoinHandle<u64>>,
    /// Where the live server listens, if serving.
    pub addr: Option<SocketAddr>,
}

impl Viz {
    /// Starts the view of `fleet` (its scene laid out now), serving when `opts.addr` is set
    /// and writing the 3D channels into `record` when recording.
    pub fn start(
        fleet: &Fleet,
        opts: &VizOptions,
        record: Option<RecorderInput>,
    ) -> Result<Viz, VizError> {
        let (scene, errors) = fleet_scene(fleet);
        for e in errors {
            eprintln!("foxglove: {e} (not drawn)");
        }
        let (input, rx) = VizInput::channel(VIZ_QUEUE);
        let (ready_tx, ready_rx) = std::sync::mpsc::channel();
        let keys = fleet.keys.clone();
        let (addr, hz) = (opts.addr.clone(), opts.hz);
        let thread = std::thread::Builder::new()
            .name("foxglove".into())
            .spawn(move || {
                let rt = match tokio::runtime::Builder::new_current_thread()
                    .enable_all()
                    .build()
                {
                    Ok(rt) => rt,
                    Err(e) => {
                        let _ = ready_tx.send(Err(VizError::Thread(e.to_string())));
                        return 0;
                    }
                };
                rt.block_on(serve(addr, keys, scene, hz, record, rx, ready_tx))
            })
            .map_err(|e| VizError::Thread(e.to_string()))?;
        let addr = ready_rx
            .recv()
            .map_err(|_| VizError::Thread("the thread ended before starting".into()))??;
        Ok(Viz {
            input: Some(input),
            thread: Some(thread),
            addr,
        })
    }

    /// The handle the pump offers to.
    pub fn input(&self) -> Option<VizInput> {
        self.input.clone()
    }

    /// Ends the view once every [`VizInput`] is dropped: the queue is drained, the server
    /// stopped, the recorder's input released. Blocks until then.
    pub fn finish(mut self) -> VizTotals {
        let dropped = self.input.take().map_or(0, |i| i.dropped());
        let sent = self.thread.take().and_then(|t| t.join().ok()).unwrap_or(0);
        VizTotals { sent, dropped }
    }
}

/// The thread's body: the server (if asked for), then the worker until the queue closes.
async fn serve(
    addr: Option<String>,
    keys: protocol::FleetKeys,
    scene: Vec<RobotScene>,
    hz: f64,
    record: Option<RecorderInput>,
    mut rx: Receiver<VizItem>,
    ready: std::sync::mpsc::Sender<Result<Option<SocketAddr>, VizError>>,
) -> u64 {
    let live = match addr {
        Some(a) => match Live::start(&a, keys.fleet()).await {
            Ok(l) => Some(l),
            Err(e) => {
                let _ = ready.send(Err(e.into()));
                return 0;
            }
        },
        None => None,
    };
    let _ = ready.send(Ok(live.as_ref().map(|l| l.addr)));
    let mut w = Worker::new(keys, scene, hz, Outputs { live, record });
    'run: loop {
        tokio::time::sleep(VIZ_PACE).await;
        loop {
            match rx.try_recv() {
                Ok(item) => w.on(item),
                Err(TryRecvError::Empty) => break,
                Err(TryRecvError::Disconnected) => break 'run,
            }
        }
    }
    w.out.record = None;
    if let Some(l) = w.out.live.take() {
        l.stop().await;
    }
    w.sent
}
