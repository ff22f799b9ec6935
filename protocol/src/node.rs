//! What every node process shares: shutdown, fetching configs from the coordinator,
//! liveliness tokens and the run-control subscription.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use zenoh::Session;

use crate::codec::WireMessage;
use crate::keys::FleetKeys;
use crate::manifest::RobotConfig;

/// A shutdown flag that threads poll and async tasks await.
#[derive(Debug, Clone)]
pub struct Shutdown {
    flag: Arc<AtomicBool>,
    tx: Arc<tokio::sync::watch::Sender<bool>>,
}

impl Default for Shutdown {
    fn default() -> Self {
        Self::new()
    }
}

impl Shutdown {
    /// A new, untriggered flag.
    pub fn new() -> Self {
        let (tx, _rx) = tokio::sync::watch::channel(false);
        Self {
            flag: Arc::new(AtomicBool::new(false)),
            tx: Arc::new(tx),
        }
    }

    /// Triggers shutdown.
    pub fn trigger(&self) {
        self.flag.store(true, Ordering::SeqCst);
        self.tx.send_replace(true);
    }

    /// Whether shutdown was triggered.
    pub fn is_triggered(&self) -> bool {
        self.flag.load(Ordering::SeqCst)
    }

    /// Resolves once shutdown is triggered.
    pub async fn wait(&self) {
        let mut rx = self.tx.subscribe();
        while !*rx.borrow_and_update() {
            if rx.changed().await.is_err() {
                return;
            }
        }
    }

    /// Triggers on Ctrl-C or SIGTERM (spawns a task on the current tokio runtime).
    pub fn on_signals(&self) {
        let me = self.clone();
        tokio::spawn(async move {
            let ctrl_c = tokio::signal::ctrl_c();
            #[cfg(unix)]
            {
                use tokio::signal::unix::{signal, SignalKind};
                match signal(SignalKind::terminate()) {
                    Ok(mut term) => {
                        tokio::select! {
                            _ = ctrl_c => {},
                            _ = term.recv() => {},
                        }
                    }
                    Err(_) => {
                        let _ = ctrl_c.await;
                    }
                }
            }
            #[cfg(not(unix))]
            {
                let _ = ctrl_c.await;
            }
            tracing::info!("signal received, shutting down");
            me.trigger();
        });
    }
}

/// Why configs could not be fetched.
#[derive(Debug, thiserror::Error)]
pub enum FetchError {
    /// No coordinator answered in time.
    #[error("no config from the coordinator of fleet {fleet:?} within {secs:.0} s for: {missing}")]
    Timeout {
        /// Fleet.
        fleet: String,
        /// Seconds waited.
        secs: f64,
        /// Robots still missing (or "any robot").
        missing: String,
    },
    /// Shutdown requested while waiting.
    #[error("shut down while waiting for configs")]
    Shutdown,
}

/// Fetches the resolved configs of `robots` (or of every robot of the fleet when `None`)
/// from the coordinator's queryable, retrying until `timeout`.
pub async fn fetch_configs(
    session: &Session,
    keys: &FleetKeys,
    robots: Option<&[String]>,
    timeout: Duration,
    shutdown: &Shutdown,
) -> Result<Vec<RobotConfig>, FetchError> {
    let start = Instant::now();
    let rejects = crate::codec::RejectCounter::default();
    loop {
        if shutdown.is_triggered() {
            return Err(FetchError::Shutdown);
        }
        let mut got: Vec<RobotConfig> = Vec::new();
        if let Ok(replies) = session
            .get(keys.every_config())
            .timeout(Duration::from_millis(1000))
            .await
        {
            while let Ok(reply) = replies.recv_async().await {
                if let Ok(sample) = reply.result() {
                    let bytes = sample.payload().to_bytes();
                    match RobotConfig::decode(sample.encoding(), &bytes) {
                        Ok(cfg) => got.push(cfg),
                        Err(e) => rejects.record(sample.key_expr().as_str(), &e),
                    }
                }
            }
        }
        let missing: Vec<String> = match robots {
            Some(ids) => ids
                .iter()
                .filter(|id| !got.iter().any(|c| &c.id == *id))
                .cloned()
                .collect(),
            None if got.is_empty() => vec!["any robot".into()],
            None => vec![],
        };
        if missing.is_empty() {
            if let Some(ids) = robots {
                got.retain(|c| ids.contains(&c.id));
            }
            got.sort_by(|a, b| a.id.cmp(&b.id));
            got.dedup_by(|a, b| a.id == b.id);
            return Ok(got);
        }
        if start.elapsed() > timeout {
            return Err(FetchError::Timeout {
                fleet: keys.fleet().to_string(),
                secs: timeout.as_secs_f64(),
                missing: missing.join(", "),
            });
        }
        tokio::select! {
            _ = tokio::time::sleep(Duration::from_millis(200)) => {},
            _ = shutdown.wait() => return Err(FetchError::Shutdown),
        }
    }
}

/// Parses `--robots a,b,c` into ids (`None` for all).
pub fn parse_robot_list(s: Option<&str>) -> Option<Vec<String>> {
    s.map(|s| {
        s.split(',')
            .map(|x| x.trim().to_string())
            .filter(|x| !x.is_empty())
            .collect()
    })
}

/// Unix time now, in ns.
pub fn unix_now_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0)
}

/// The `Instant` at which Unix time `t_ns` occurs (clamped to now if in the past).
pub fn instant_of_unix_ns(t_ns: u64) -> Instant {
    let now_i = Instant::now();
    let now_u = unix_now_ns();
    if t_ns > now_u {
        now_i + Duration::from_nanos(t_ns - now_u)
    } else {
        now_i
    }
}

/// Sleeps until `deadline` with sub-100 µs precision: the OS sleep takes the bulk, a short
/// spin takes the rest (tokio's interval alone is not precise enough for 1 kHz).
pub fn sleep_until_precise(deadline: Instant) {
    const SPIN: Duration = Duration::from_micros(120);
    loop {
        let now = Instant::now();
        if now >= deadline {
            return;
        }
        let left = deadline - now;
        if left > SPIN {
            std::thread::sleep(left - SPIN);
        } else {
            std::hint::spin_loop();
            std::thread::yield_now();
        }
    }
}
