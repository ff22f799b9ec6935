//! The controller node. Each robot's law runs in the Zenoh callback of its state subscriber:
//! decode, step the law, publish the command (express, real-time priority); the telemetry
//! is queued for the node's paced thread (`node_runtime::paced::PacedPuts`), off the command's path.
//! A repeated state (a lockstep re-send) is answered with the cached command, unrecomputed.

use std::sync::{Arc, Mutex};

use anyhow::Context;

use controller::robot_loop::{Answer, RobotLoop};
use node_runtime::node::{NodeArgs, NodeStart, Shutdown};
use node_runtime::subscribe::subscribe_decoded;
use node_runtime::trace::{self, Stage};
use node_runtime::{CountedPublisher, ZenohCodec};
use protocol::{
    CmdMsg, EventMsg, PutCounts, RejectCounter, Role, RunMsg, StateMsg, TelemetryMsg, WireMessage,
};
use zenoh::pubsub::Publisher;
use zenoh::qos::{CongestionControl, Priority};
use zenoh::Wait;

/// Command-line arguments.
#[derive(Debug, clap::Parser)]
#[command(
    name = "controller",
    about = "Prescribed performance controllers of a PPC fleet"
)]
pub struct Args {
    #[command(flatten)]
    pub node: NodeArgs,
}

/// Everything one robot's callback touches: its controller and its publishers.
struct RobotCtl {
    /// Index among this controller's robots (for the trace).
    index: usize,
    ctl: RobotLoop,
    cmd_pub: CountedPublisher,
    tel_pub: Arc<CountedPublisher>,
    events: Publisher<'static>,
    end: Arc<RunEnd>,
}

/// When this controller's part of a run is over (every hosted robot answered the last
/// tick), it publishes its count of what it published, for the coordinator's recording
/// check (`protocol::published`).
struct RunEnd {
    node: String,
    robots: Vec<String>,
    counts: Arc<PutCounts>,
    report: Publisher<'static>,
    run: Mutex<RunProgress>,
    /// The telemetry's thread: flushed before the report, which counts its puts.
    paced: node_runtime::paced::PacedPuts,
}

/// The run started last and the robots done with it.
#[derive(Default)]
struct RunProgress {
    /// (run id, ticks).
    run: Option<(u64, u64)>,
    done: std::collections::BTreeSet<String>,
}

impl RunEnd {
    /// A run starts (`ticks` states: seq 0..=ticks).
    fn start(&self, run_id: u64, ticks: u64) {
        let mut g = self.run.lock().unwrap_or_else(|e| e.into_inner());
        if g.run.map(|r| r.0) != Some(run_id) {
            *g = RunProgress {
                run: Some((run_id, ticks)),
                done: Default::default(),
            };
        }
    }

    /// Before answering a state of run `run_id`: count that run.
    fn counting(&self, run_id: u64) {
        self.counts.begin_run(run_id);
    }

    /// `robot` answered tick `seq` of `run_id` (command and telemetry published).
    fn answered(&self, robot: &str, run_id: u64, seq: u64) {
        let mut g = self.run.lock().unwrap_or_else(|e| e.into_inner());
        let Some((run, ticks)) = g.run else { return };
        if run != run_id || seq < ticks || !g.done.insert(robot.to_string()) {
            return;
        }
        if g.done.len() == self.robots.len() {
            if !self.paced.flush(std::time::Duration::from_secs(2)) {
                tracing::warn!("the telemetry queue did not drain: the published count is partial");
            }
            let msg = self.counts.report(&self.node, run_id, self.robots.clone());
            if let Err(e) = self.report.put(msg.encode()).wait() {
                tracing::warn!("publishing the count of published messages: {e}");
            }
        }
    }
}

impl RobotCtl {
    /// The answer to `s`; a staleness change of a streamed reference is published here.
    fn answer(&mut self, s: &StateMsg) -> Option<Answer> {
        self.end.counting(s.run_id);
        let mut a = self.ctl.answer(s)?;
        trace::mark(self.index, s.seq, Stage::LawDone);
        if let Some(ev) = a.event.take() {
            tracing::warn!(robot = %self.ctl.config().id, "{}", ev.message);
            let _ = self.events.put(ev.encode()).wait();
        }
        Some(a)
    }

    /// Per-robot mode: answer on this robot's own keys.
    fn on_state(&mut self, s: &StateMsg) {
        let Some(a) = self.answer(s) else { return };
        if let Err(e) = self.cmd_pub.put(a.cmd.encode()) {
            tracing::warn!(robot = %self.ctl.config().id, "publishing command: {e}");
        }
        trace::mark(self.index, s.seq, Stage::CmdPut);
        if let Some(tel) = a.tel {
            self.end.paced.put(&self.tel_pub, tel.encode());
        }
        self.end.answered(&s.robot, s.run_id, s.seq);
    }
}

/// Batch mode: one subscriber for every plant node's state batches; each batch is answered
/// with one command batch (the robots of it this controller hosts) on
/// `batch/<plant>/cmd/<this controller>`, and one telemetry batch when some are due.
async fn batch_subscriber(
    session: &zenoh::Session,
    keys: &protocol::FleetKeys,
    node_id: String,
    hosted: std::collections::HashMap<String, Arc<Mutex<RobotCtl>>>,
    rejects: Arc<RejectCounter>,
    mode: protocol::Mode,
    end: Arc<RunEnd>,
) -> anyhow::Result<zenoh::pubsub::Subscriber<()>> {
    let counts = end.counts.clone();
    let tel_pub = session
        .declare_publisher(keys.batch_telemetry(&node_id))
        .encoding(protocol::TelemetryBatchMsg::encoding())
        .congestion_control(CongestionControl::Drop)
        .priority(Priority::Data)
        .await
        .map_err(|e| anyhow::anyhow!("declaring {}: {e}", keys.batch_telemetry(&node_id)))?;
    let tel_pub = Arc::new(CountedPublisher::new(tel_pub, &counts));
    let (session2, keys2, key) = (session.clone(), keys.clone(), keys.batch_states());
    // one command publisher per plant node, declared on its first batch
    let cmd_pubs: Mutex<std::collections::HashMap<String, CountedPublisher>> =
        Mutex::new(std::collections::HashMap::new());
    let sub = subscribe_decoded(session, key.clone(), rejects, trace::stamp, {
        move |rx_ns, batch: protocol::StateBatchMsg, rx| {
            let mut cmds = Vec::new();
            let mut tels = Vec::new();
            let mut answered = Vec::new();
            for s in batch.states {
                let Some(ctl) = hosted.get(&s.robot) else {
                    continue; // another controller's robot
                };
                let mut g = ctl.lock().unwrap_or_else(|e| e.into_inner());
                if !g.ctl.accepts(&s) {
                    drop(g);
                    rx.refuse("wrong dimension or non-finite state in a batch");
                    continue;
                }
                if let Some(t) = rx_ns {
                    trace::mark_ns(g.index, s.seq, Stage::StateRx, t);
                }
                if let Some(a) = g.answer(&s) {
                    answered.push((g.index, s.robot.clone(), s.run_id, s.seq));
                    cmds.push(a.cmd);
                    tels.extend(a.tel);
                }
            }
            if cmds.is_empty() {
                return;
            }
            let mut pubs = cmd_pubs.lock().unwrap_or_else(|e| e.into_inner());
            if !pubs.contains_key(&batch.node) {
                let k = keys2.batch_cmd(&batch.node, &node_id);
                match session2
                    .declare_publisher(k.clone())
                    .encoding(protocol::CmdBatchMsg::encoding())
                    .congestion_control(node_runtime::node::loop_congestion(mode))
                    .priority(Priority::RealTime)
                    .express(true)
                    .wait()
                {
                    Ok(p) => {
                        pubs.insert(batch.node.clone(), CountedPublisher::new(p, &counts));
                    }
                    Err(e) => {
                        tracing::warn!("declaring {k}: {e}");
                        return;
                    }
                }
            }
            if let Some(p) = pubs.get(&batch.node) {
                let msg = protocol::CmdBatchMsg {
                    node: node_id.clone(),
                    cmds,
                };
                if let Err(e) = p.put(msg.encode()) {
                    tracing::warn!("publishing a command batch: {e}");
                }
                for (i, _, _, seq) in &answered {
                    trace::mark(*i, *seq, Stage::CmdPut);
                }
            }
            drop(pubs);
            if !tels.is_empty() {
                let msg = protocol::TelemetryBatchMsg {
                    node: node_id.clone(),
                    items: tels,
                };
                end.paced.put(&tel_pub, msg.encode());
            }
            for (_, robot, run_id, seq) in &answered {
                end.answered(robot, *run_id, *seq);
            }
        }
    })
    .await
    .map_err(|e| anyhow::anyhow!("subscribing {key}: {e}"))?;
    Ok(sub)
}

pub async fn run(args: Args, shutdown: Shutdown) -> anyhow::Result<()> {
    let args = args.node;
    let NodeStart {
        session,
        keys,
        configs,
    } = args.start(&shutdown).await?;
    tracing::info!(fleet = %args.fleet, robots = ?configs.iter().map(|c| &c.id).collect::<Vec<_>>(), "controller hosting");
    let rejects = Arc::new(RejectCounter::default());
    let events = || {
        session
            .declare_publisher(keys.events())
            .encoding(EventMsg::encoding())
            .congestion_control(CongestionControl::Block)
    };
    let mut keep = Vec::new();
    let mut tokens = Vec::new();
    let batch = configs.first().is_some_and(|c| c.run.batch);
    let mode = configs.first().map(|c| c.run.mode).unwrap_or_default();
    let node_id = format!("controller-{}", std::process::id());
    let mut hosted: std::collections::HashMap<String, Arc<Mutex<RobotCtl>>> =
        std::collections::HashMap::new();
    let (configs, in_plant): (Vec<_>, Vec<_>) = configs.into_iter().partition(|c| !c.in_plant());
    if !in_plant.is_empty() {
        tracing::info!(robots = ?in_plant.iter().map(|c| &c.id).collect::<Vec<_>>(), "not hosted here: their laws run in their plant-sim (controller = \"in-plant\")");
    }
    if configs.is_empty() {
        anyhow::bail!(
            "fleet {}: every robot asked of this controller runs its law in its plant-sim process (controller = \"in-plant\"): nothing to host",
            args.fleet
        );
    }
    let counts = Arc::new(PutCounts::default());
    let end = Arc::new(RunEnd {
        node: node_id.clone(),
        robots: configs.iter().map(|c| c.id.clone()).collect(),
        counts: counts.clone(),
        report: session
            .declare_publisher(keys.published(&node_id))
            .encoding(protocol::PublishedMsg::encoding())
            .congestion_control(CongestionControl::Block)
            .await
            .map_err(|e| anyhow::anyhow!("declaring {}: {e}", keys.published(&node_id)))?,
        run: Mutex::default(),
        paced: node_runtime::paced::PacedPuts::start_puts("telemetry")
            .context("starting the telemetry thread")?,
    });
    if let Some(path) = &args.trace {
        trace::init(
            path,
            configs.iter().map(|c| c.id.clone()).collect(),
            1 << 23,
        );
    }
    for cfg in configs {
        let ctl = RobotLoop::new(cfg.clone())?;
        if let Some((name, dim, slot)) = ctl.streamed() {
            let sub = node_runtime::node::subscribe_reference(
                &session,
                &keys,
                name,
                rejects.clone(),
                move |m| slot.offer(m, dim),
            )
            .await
            .map_err(|e| anyhow::anyhow!("subscribing {}: {e}", keys.reference(name)))?;
            keep.push(sub);
        }
        let cmd_pub = session
            .declare_publisher(keys.cmd(&cfg.id))
            .encoding(CmdMsg::encoding())
            .congestion_control(node_runtime::node::loop_congestion(cfg.run.mode))
            .priority(Priority::RealTime)
            .express(true)
            .await
            .map_err(|e| anyhow::anyhow!("declaring {}: {e}", keys.cmd(&cfg.id)))?;
        let tel_pub = session
            .declare_publisher(keys.telemetry(&cfg.id))
            .encoding(TelemetryMsg::encoding())
            .congestion_control(CongestionControl::Drop)
            .priority(Priority::Data)
            .await
            .map_err(|e| anyhow::anyhow!("declaring {}: {e}", keys.telemetry(&cfg.id)))?;
        let ev_pub = events()
            .await
            .map_err(|e| anyhow::anyhow!("declaring {}: {e}", keys.events()))?;
        let id = cfg.id.clone();
        let ctl = Arc::new(Mutex::new(RobotCtl {
            index: hosted.len(),
            ctl,
            cmd_pub: CountedPublisher::new(cmd_pub, &counts),
            tel_pub: Arc::new(CountedPublisher::new(tel_pub, &counts)),
            events: ev_pub,
            end: end.clone(),
        }));
        hosted.insert(id.clone(), ctl.clone());
        let key = keys.state(&id);
        let rj = rejects.clone();
        if batch {
            tokens.push(
                session
                    .liveliness()
                    .declare_token(keys.alive(Role::Controller, &id))
                    .await
                    .map_err(|e| anyhow::anyhow!("liveliness token: {e}"))?,
            );
            continue;
        }
        let sub = subscribe_decoded(
            &session,
            key,
            rj,
            trace::stamp,
            move |rx_ns, s: StateMsg, rx| {
                let mut g = ctl.lock().unwrap_or_else(|e| e.into_inner());
                if let Some(t) = rx_ns {
                    trace::mark_ns(g.index, s.seq, Stage::StateRx, t);
                }
                if g.ctl.accepts(&s) {
                    g.on_state(&s);
                } else {
                    drop(g);
                    rx.refuse("wrong robot or dimension, or non-finite state");
                }
            },
        )
        .await
        .map_err(|e| anyhow::anyhow!("subscribing {}: {e}", keys.state(&id)))?;
        keep.push(sub);
        tokens.push(
            session
                .liveliness()
                .declare_token(keys.alive(Role::Controller, &id))
                .await
                .map_err(|e| anyhow::anyhow!("liveliness token: {e}"))?,
        );
    }
    if batch {
        keep.push(
            batch_subscriber(
                &session,
                &keys,
                node_id,
                hosted,
                rejects.clone(),
                mode,
                end.clone(),
            )
            .await?,
        );
    }
    let run_sub = session
        .declare_subscriber(keys.run())
        .await
        .map_err(|e| anyhow::anyhow!("subscribing {}: {e}", keys.run()))?;
    loop {
        tokio::select! {
            _ = shutdown.wait() => break,
            s = run_sub.recv_async() => {
                let Ok(sample) = s else { break };
                let bytes = sample.payload().to_bytes();
                match RunMsg::decode(sample.encoding(), &bytes) {
                    Ok(RunMsg::Start { run_id, ticks, .. }) => end.start(run_id, ticks),
                    Ok(RunMsg::Stop { run_id }) if args.exit_on_stop => {
                        tracing::info!(run_id, "run stopped, exiting");
                        break;
                    }
                    Ok(_) => {}
                    Err(e) => rejects.record(&keys.run(), &e),
                }
            }
        }
    }
    drop(tokens);
    drop(keep);
    if !end.paced.flush(std::time::Duration::from_secs(2)) || end.paced.dropped() > 0 {
        tracing::warn!(
            dropped = end.paced.dropped(),
            "telemetry lost in the paced queue"
        );
    }
    rejects.report();
    match trace::finish() {
        Ok(0) => {}
        Ok(n) => tracing::info!(rows = n, "trace written"),
        Err(e) => tracing::warn!("writing the trace: {e}"),
    }
    session
        .close()
        .await
        .map_err(|e| anyhow::anyhow!("closing the session: {e}"))?;
    Ok(())
}
