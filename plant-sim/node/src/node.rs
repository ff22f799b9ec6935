//! The plant-sim node, step by step: open the session and fetch the configs, check that
//! every robot can be simulated (and its in-plant law built), declare the robots
//! ([`crate::hosting`]) with the tap's thread ([`crate::outbox`]) and the events' thread
//! ([`crate::events`]), serve the runs — one tick thread per run ([`crate::run`],
//! [`crate::ticker`]) stepping every hosted robot and running the laws of the in-plant
//! ones — and shut down.

use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

use anyhow::Context;
use controller::robot_loop::StreamedSlot;
use node_runtime::node::{NodeArgs, NodeStart, Shutdown};
use node_runtime::subscribe::Pulled;
use node_runtime::ZenohCodec;
use protocol::{FleetKeys, PutCounts, RejectCounter, RobotConfig, RunMsg};
use std::collections::HashMap;
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::qos::CongestionControl;
use zenoh::Wait;

use crate::events::EventSink;
use crate::hosting::Hosted;
use crate::inbox::{Inbox, Slot};
use crate::outbox::Outbox;
use crate::publish::Out;
use crate::run::{CurrentRun, RunShared};

/// Command-line arguments.
#[derive(Debug, clap::Parser)]
#[command(name = "plant-sim", about = "Simulated robots of a PPC fleet")]
pub struct Args {
    #[command(flatten)]
    pub node: NodeArgs,
    /// SCHED_FIFO priority of the tick thread alone (1..=99; 0 = normal scheduling). It
    /// sleeps most of each period, so it cannot starve the machine; where the OS refuses
    /// (no CAP_SYS_NICE or `ulimit -r`) the thread runs at normal priority with a warning.
    #[arg(long, default_value_t = 80)]
    pub tick_priority: i32,
}

/// At most this many trace rows (24 B each) are kept with `--trace`.
const TRACE_ROWS: usize = 1 << 23;

/// What the steps of [`run`] share.
struct Node {
    args: NodeArgs,
    keys: FleetKeys,
    configs: Vec<RobotConfig>,
    rejects: Arc<RejectCounter>,
    /// What each run's tick thread is handed.
    shared: RunShared,
    outbox: Outbox,
    outbox_thread: JoinHandle<()>,
    events_thread: JoinHandle<()>,
    subscribers: Vec<Subscriber<()>>,
    tokens: Vec<LivelinessToken>,
    /// Per robot index: the slot of its streamed reference (in-plant laws only).
    streamed: HashMap<usize, Arc<StreamedSlot>>,
}

pub async fn run(args: Args, shutdown: Shutdown) -> anyhow::Result<()> {
    let tick_priority = args.tick_priority;
    if !(0..=99).contains(&tick_priority) {
        anyhow::bail!("--tick-priority {tick_priority}: must be 0..=99");
    }
    let args = args.node;
    let start = args.start(&shutdown).await?;
    check_configs(&start.configs)?;
    let node = Node::declare(args, start, tick_priority, &shutdown).await?;
    let runs = node.run_subscriber().await?;
    let current = node.serve_runs(&runs, &shutdown).await?;
    node.shut_down(current).await
}

/// Fails early on a config this node cannot simulate or control.
fn check_configs(configs: &[RobotConfig]) -> anyhow::Result<()> {
    for c in configs {
        plant_sim::build::plant_for(c)
            .with_context(|| format!("robot {}: building the plant", c.id))?;
        if c.in_plant() {
            controller::robot_loop::RobotLoop::new(c.clone())?;
        }
    }
    Ok(())
}

/// Logs what this node hosts and starts the trace (`--trace`); the hosted robots' ids.
fn announce(args: &NodeArgs, configs: &[RobotConfig]) -> Vec<String> {
    let ids: Vec<String> = configs.iter().map(|c| c.id.clone()).collect();
    let in_plant: Vec<&str> = configs
        .iter()
        .filter(|c| c.in_plant())
        .map(|c| c.id.as_str())
        .collect();
    tracing::info!(fleet = %args.fleet, robots = ?ids, laws_in_process = ?in_plant, "plant-sim hosting");
    if let Some(path) = &args.trace {
        node_runtime::trace::init(path, ids.clone(), TRACE_ROWS);
    }
    ids
}

/// Declares the recorder's tap (copies of the loop's messages and the in-plant laws'
/// messages) and starts its thread.
async fn start_tap(
    session: &zenoh::Session,
    keys: &FleetKeys,
    node_id: &str,
) -> anyhow::Result<(Outbox, JoinHandle<()>)> {
    let declare = |cc: CongestionControl| {
        session
            .declare_publisher(keys.tap(node_id))
            .encoding(protocol::TapMsg::encoding())
            .congestion_control(cc)
            .priority(zenoh::qos::Priority::Data)
    };
    let err = |e: zenoh::Error| anyhow::anyhow!("declaring {}: {e}", keys.tap(node_id));
    let reliable = declare(CongestionControl::Block).await.map_err(err)?;
    let lossy = declare(CongestionControl::Drop).await.map_err(err)?;
    Outbox::start(reliable, lossy, node_id.to_string()).context("starting the tap thread")
}

/// The publisher of the end-of-run count of what this node published, for the
/// coordinator's recording check.
async fn report_publisher(
    session: &zenoh::Session,
    keys: &FleetKeys,
    node_id: &str,
) -> anyhow::Result<Publisher<'static>> {
    session
        .declare_publisher(keys.published(node_id))
        .encoding(protocol::PublishedMsg::encoding())
        .congestion_control(CongestionControl::Block)
        .await
        .map_err(|e| anyhow::anyhow!("declaring {}: {e}", keys.published(node_id)))
}

/// Declares the events' publisher and starts their thread.
async fn start_events(
    session: &zenoh::Session,
    keys: &FleetKeys,
) -> anyhow::Result<(EventSink, JoinHandle<()>)> {
    let publisher = session
        .declare_publisher(keys.events())
        .encoding(protocol::EventMsg::encoding())
        .congestion_control(CongestionControl::Block)
        .await
        .map_err(|e| anyhow::anyhow!("declaring {}: {e}", keys.events()))?;
    EventSink::start(publisher).context("starting the events thread")
}

impl Node {
    /// Declares everything the node holds across runs: the trace, the inbox, the tap, the
    /// robots ([`Hosted::declare`]), the report's publisher, the events.
    async fn declare(
        args: NodeArgs,
        start: NodeStart,
        tick_priority: i32,
        shutdown: &Shutdown,
    ) -> anyhow::Result<Node> {
        let NodeStart {
            session,
            keys,
            configs,
        } = start;
        let ids = announce(&args, &configs);
        let inbox = Arc::new(Inbox::default());
        *inbox.slots.lock().unwrap_or_else(|e| e.into_inner()) =
            vec![Slot::default(); configs.len()];
        let rejects = Arc::new(RejectCounter::default());
        let node_id = args.node_id_or("plant");
        let counts = Arc::new(PutCounts::default());
        let (outbox, outbox_thread) = start_tap(&session, &keys, &node_id).await?;
        let ends = crate::hosting::Ends {
            inbox: &inbox,
            rejects: &rejects,
            counts: &counts,
            tap: &outbox,
        };
        let hosted = Hosted::declare(&session, &keys, &configs, &node_id, ends).await?;
        let report_pub = Arc::new(report_publisher(&session, &keys, &node_id).await?);
        let Hosted {
            subscribers,
            loop_out,
            in_plant,
            streamed,
            tokens,
        } = hosted;
        let out = Arc::new(Out {
            node: node_id,
            loop_out,
            tap: outbox.clone(),
            in_plant,
        });
        let (events, events_thread) = start_events(&session, &keys).await?;
        let shared = RunShared {
            tick_priority,
            inbox,
            out,
            events,
            session,
            shutdown: shutdown.clone(),
            counts,
            report_pub,
            ids,
        };
        Ok(Node {
            args,
            keys,
            configs,
            rejects,
            shared,
            outbox,
            outbox_thread,
            events_thread,
            subscribers,
            tokens,
            streamed,
        })
    }

    /// The subscription to the fleet's run messages (held until the session is closed).
    async fn run_subscriber(&self) -> anyhow::Result<Pulled<RunMsg>> {
        let key = self.keys.run();
        Pulled::declare(&self.shared.session, key.clone(), self.rejects.clone())
            .await
            .map_err(|e| anyhow::anyhow!("subscribing {key}: {e}"))
    }

    /// Follows the runs until shutdown (or, with `--exit-on-stop`, a run's stop): a start
    /// begins a run unless one is in progress, a stop stops it. Returns the run started last.
    async fn serve_runs(
        &self,
        runs: &Pulled<RunMsg>,
        shutdown: &Shutdown,
    ) -> anyhow::Result<Option<CurrentRun>> {
        let mut current: Option<CurrentRun> = None;
        loop {
            let msg = tokio::select! {
                _ = shutdown.wait() => break,
                m = runs.recv() => match m {
                    Some(m) => m,
                    None => break,
                },
            };
            match msg {
                RunMsg::Start {
                    run_id,
                    mode,
                    t0_unix_ns,
                    ticks,
                } => {
                    if let Some(run) = current.as_ref().filter(|r| r.in_progress()) {
                        tracing::warn!(
                            run = run.id,
                            new = run_id,
                            "ignoring a start while a run is in progress"
                        );
                        continue;
                    }
                    let (configs, streamed) = (&self.configs, &self.streamed);
                    let sh = &self.shared;
                    sh.out.tap.set_lossy(mode == protocol::Mode::Realtime);
                    let run =
                        CurrentRun::start(sh, configs, streamed, run_id, mode, t0_unix_ns, ticks)?;
                    current = Some(run);
                }
                RunMsg::Stop { run_id } => {
                    if let Some(run) = current.as_ref().filter(|r| r.id == run_id) {
                        run.stop();
                    }
                    if self.args.exit_on_stop {
                        tracing::info!(run_id, "run stopped, exiting");
                        break;
                    }
                }
            }
        }
        Ok(current)
    }

    /// Ends the run in progress, drops the declarations, drains the tap and the events,
    /// reports what was refused, writes the trace, closes the session.
    async fn shut_down(self, current: Option<CurrentRun>) -> anyhow::Result<()> {
        let Node {
            shared,
            outbox,
            outbox_thread,
            events_thread,
            subscribers,
            tokens,
            rejects,
            ..
        } = self;
        let RunShared {
            inbox,
            out,
            events,
            session,
            ..
        } = shared;
        if let Some(run) = current {
            run.end(&inbox).await;
        }
        drop(tokens);
        drop(subscribers);
        drop(out);
        drain_tap(&outbox, outbox_thread).await;
        drop(events);
        let _ = tokio::task::spawn_blocking(move || events_thread.join()).await;
        rejects.report();
        match node_runtime::trace::finish() {
            Ok(0) => {}
            Ok(n) => tracing::info!(rows = n, "trace written"),
            Err(e) => tracing::warn!("writing the trace: {e}"),
        }
        session
            .close()
            .wait()
            .map_err(|e| anyhow::anyhow!("closing the session: {e}"))
    }
}

/// Sends what the tap holds and ends its thread, then logs every message it sent (copies of
/// the loop's, and the in-plant laws').
async fn drain_tap(outbox: &Outbox, thread: JoinHandle<()>) {
    let c = outbox.counts();
    if outbox.close(Duration::from_secs(10)) {
        let _ = tokio::task::spawn_blocking(move || thread.join()).await;
    } else {
        tracing::warn!("the tap did not drain within 10 s");
    }
    let [states, cmds, telemetry] = c.published();
    tracing::info!(
        states,
        cmds,
        telemetry,
        queue_dropped = c.dropped(),
        failed = c.failed(),
        "tap thread: messages sent"
    );
}
