//! What every node process shares: shutdown, fetching configs from the coordinator,
//! liveliness tokens and the run-control subscription.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use zenoh::Session;

use crate::codec::ZenohCodec;
use protocol::keys::FleetKeys;
use protocol::manifest::RobotConfig;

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
    let rejects = protocol::codec::RejectCounter::default();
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
    const SPIN: Duration = Duration::from_micros(30);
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

/// The flags every node binary takes: which fleet, which of its robots, and Zenoh's.
#[derive(Debug, Clone, clap::Args)]
pub struct NodeArgs {
    /// Fleet name (the manifest's run.name).
    #[arg(long)]
    pub fleet: String,
    /// Robots to host, comma-separated (default: every robot of the fleet).
    #[arg(long)]
    pub robots: Option<String>,
    /// Exit when the coordinator ends the run.
    #[arg(long)]
    pub exit_on_stop: bool,
    /// How long to wait for the coordinator's configs (s).
    #[arg(long, default_value_t = 60.0)]
    pub config_timeout: f64,
    /// Run every thread under SCHED_FIFO at this priority (1..=99; needs CAP_SYS_NICE or
    /// `ulimit -r`): what a 1 kHz loop sharing its machine wants. Default: normal scheduling.
    #[arg(long)]
    pub rt_priority: Option<i32>,
    /// Put only the threads that carry the loop's messages — Zenoh's receive and transmit
    /// threads (`rx-*`, `tx-*`; the controller's law runs in a receive callback) — under
    /// SCHED_FIFO at this priority: below plant-sim's tick thread (80), above everything else
    /// of the node (the tap, telemetry, Zenoh's other runtimes), which stays at normal
    /// priority. Applied once the session has reached the coordinator; a refusal is logged
    /// and the node goes on at normal priority, as the tick thread does.
    #[arg(long, conflicts_with = "rt_priority")]
    pub loop_priority: Option<i32>,
    /// Keep every thread of this node on these CPUs (comma-separated ids, e.g. `1`): what
    /// `coordinator run` passes in realtime (`--pin`) so a loop's processes share one CPU
    /// ([`crate::affinity`]). Default: wherever the OS puts them.
    #[arg(long, value_delimiter = ',')]
    pub cpus: Vec<usize>,
    /// Exit once no coordinator of the fleet has been alive for this long (s); what a
    /// coordinator passes to the nodes it spawns, so they never outlive it. Default: stay.
    #[arg(long)]
    pub orphan_timeout: Option<f64>,
    /// Write hop-by-hop timestamps of the loop to this CSV file at exit
    /// ([`crate::trace`]; what `fleet-bench --hops` reads).
    #[arg(long)]
    pub trace: Option<std::path::PathBuf>,
    /// This node's id on the wire (its `tap/<id>`, `published/<id>` and batch keys; a key
    /// chunk): what a generated per-node access control names (`coordinator plan --acl`).
    /// Default: `<role>-<pid>`.
    #[arg(long, value_parser = parse_node_id)]
    pub node_id: Option<String>,
    /// Zenoh flags.
    #[command(flatten)]
    pub zenoh: crate::zenoh_args::CommonArgs,
}

impl NodeArgs {
    /// `--node-id`, or `<role>-<pid>` without it.
    pub fn node_id_or(&self, role: &str) -> String {
        self.node_id
            .clone()
            .unwrap_or_else(|| format!("{role}-{}", std::process::id()))
    }
}

/// `--node-id`: one key-expression chunk.
fn parse_node_id(s: &str) -> Result<String, String> {
    protocol::keys::check_chunk("--node-id", s).map_err(|e| e.to_string())?;
    Ok(s.to_string())
}

/// Why a node could not start.
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    /// `--fleet` is not a valid key chunk.
    #[error("--fleet: {0}")]
    Fleet(protocol::FieldError),
    /// A Zenoh flag could not be applied.
    #[error(transparent)]
    Config(#[from] crate::zenoh_args::ConfigError),
    /// The session did not open.
    #[error("opening the Zenoh session: {0}")]
    Open(String),
    /// `--rt-priority` could not be applied.
    #[error(transparent)]
    RtPriority(#[from] crate::rt_priority::RtPriorityError),
    /// `--cpus` could not be applied.
    #[error(transparent)]
    Affinity(#[from] crate::affinity::AffinityError),
    /// The configs did not come.
    #[error(transparent)]
    Fetch(#[from] FetchError),
    /// `--orphan-timeout` is not a positive number of seconds.
    #[error("--orphan-timeout {0}: must be finite and > 0 (s)")]
    OrphanTimeout(f64),
    /// The fleet has no robot for this node.
    #[error("fleet {0:?} has no robots for this node")]
    Empty(String),
}

/// A started node: its session, the fleet's keys and the configs of the robots it hosts.
pub struct NodeStart {
    /// The Zenoh session.
    pub session: Session,
    /// Keys of the fleet.
    pub keys: FleetKeys,
    /// Resolved configs of the hosted robots, sorted by id.
    pub configs: Vec<RobotConfig>,
}

impl NodeArgs {
    /// Opens the session and fetches the hosted robots' configs from the coordinator.
    pub async fn start(&self, shutdown: &Shutdown) -> Result<NodeStart, NodeError> {
        let keys = FleetKeys::new(&self.fleet).map_err(NodeError::Fleet)?;
        if !self.cpus.is_empty() {
            // before the session opens: Zenoh's threads inherit it from their creators
            let n = crate::affinity::pin_all_threads(&self.cpus)?;
            tracing::info!(cpus = ?self.cpus, threads = n, "pinned");
        }
        let session = zenoh::open(self.zenoh.to_config()?)
            .await
            .map_err(|e| NodeError::Open(e.to_string()))?;
        if let Some(p) = self.rt_priority {
            let n = crate::rt_priority::set_all_threads_fifo(p)?;
            tracing::info!(priority = p, threads = n, "SCHED_FIFO");
        }
        if let Some(g) = self.orphan_timeout {
            if !(g.is_finite() && g > 0.0) {
                return Err(NodeError::OrphanTimeout(g));
            }
            crate::orphan::exit_when_orphaned(
                session.clone(),
                keys.clone(),
                Duration::from_secs_f64(g),
                shutdown.clone(),
            );
        }
        let wanted = parse_robot_list(self.robots.as_deref());
        let configs = fetch_configs(
            &session,
            &keys,
            wanted.as_deref(),
            Duration::from_secs_f64(self.config_timeout),
            shutdown,
        )
        .await?;
        if configs.is_empty() {
            return Err(NodeError::Empty(self.fleet.clone()));
        }
        if let Some(p) = self.loop_priority {
            // now: Zenoh's receive and transmit runtimes exist once a link does
            let prefixes = crate::rt_priority::LOOP_THREADS;
            match crate::rt_priority::set_named_threads_fifo(&prefixes, p) {
                Ok(n) => tracing::info!(priority = p, threads = n, "loop threads under SCHED_FIFO"),
                Err(e) => tracing::warn!("loop threads at normal priority: {e}"),
            }
        }
        Ok(NodeStart {
            session,
            keys,
            configs,
        })
    }
}

/// Logs to stderr under `RUST_LOG`, with `default` when it is unset. A log line that cannot
/// be written is dropped: a node whose stderr is a pipe to the coordinator that spawned it
/// (its lines forwarded with its name) goes on after that coordinator died, for the grace
/// in which a new one may attach, instead of panicking in tracing's own `eprintln!` of the
/// write error.
pub fn init_tracing(default: &str) {
    let filter =
        tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| default.into());
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .log_internal_errors(false)
        .try_init();
}

/// CPU time and peak memory of a process, from Linux's `/proc` (`None` elsewhere).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ProcessUsage {
    /// User + system CPU time (s), at 100 clock ticks per second (Linux's USER_HZ).
    pub cpu_s: f64,
    /// Peak resident set size (KiB, `VmHWM`).
    pub peak_rss_kib: u64,
    /// Resident set size now (KiB, `VmRSS`).
    pub rss_kib: u64,
}

/// The usage of process `pid` (`"self"` for this one).
pub fn process_usage(pid: &str) -> Option<ProcessUsage> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // fields after the parenthesised command name: state is field 3, utime 14, stime 15
    let rest = stat.rsplit_once(')')?.1;
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks = f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?;
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let kib = |name: &str| {
        status
            .lines()
            .find(|l| l.starts_with(name))
            .and_then(|l| l.split_whitespace().nth(1))
            .and_then(|v| v.parse::<u64>().ok())
    };
    Some(ProcessUsage {
        cpu_s: ticks / 100.0,
        peak_rss_kib: kib("VmHWM:")?,
        rss_kib: kib("VmRSS:")?,
    })
}

/// The congestion control of the control loop's messages (states and commands): a lockstep
/// run must deliver every one (`Block`); a realtime loop must never wait for the network
/// (`Drop`: a message that cannot leave now is superseded by the next tick's, and the
/// plant's watchdog covers a silence) — with `Block`, a cut link froze the plant's tick
/// thread, and with it the simulated robot, until the link came back.
pub fn loop_congestion(mode: protocol::Mode) -> zenoh::qos::CongestionControl {
    match mode {
        protocol::Mode::Lockstep => zenoh::qos::CongestionControl::Block,
        protocol::Mode::Realtime => zenoh::qos::CongestionControl::Drop,
    }
}

/// Subscribes to the streamed reference `name` of the fleet: each sample that decodes goes
/// to `offer`, which returns whether it took it (right dimension, finite values); refused
/// and undecodable samples are counted in `rejects`.
pub async fn subscribe_reference(
    session: &Session,
    keys: &FleetKeys,
    name: &str,
    rejects: std::sync::Arc<protocol::RejectCounter>,
    offer: impl Fn(protocol::RefSampleMsg) -> bool + Send + Sync + 'static,
) -> Result<zenoh::pubsub::Subscriber<()>, zenoh::Error> {
    let key = keys.reference(name);
    crate::subscribe::subscribe_decoded(
        session,
        key,
        rejects,
        || (),
        move |(), m, rx| {
            if !offer(m) {
                rx.refuse("wrong dimension or non-finite sample");
            }
        },
    )
    .await
}
