//! The controller node, step by step: open the session and fetch the configs, keep the
//! robots whose law runs here, declare the run's end ([`crate::run_end`]), host each robot
//! ([`crate::robot`]: law, publishers, state subscriber or, in batch mode, the one batch
//! subscriber of [`crate::batch`]), serve the runs, shut down.
//!
//! Each robot's law runs in the Zenoh callback of its state subscriber: decode, step the
//! law, publish the command (express, real-time priority); the telemetry is queued for the
//! node's paced thread (`node_runtime::paced::PacedPuts`), off the command's path. A repeated
//! state (a lockstep re-send) is answered with the cached command, unrecomputed.

use std::collections::HashMap;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use controller::robot_loop::RobotLoop;
use node_runtime::declare::liveliness_token;
use node_runtime::node::{NodeArgs, NodeStart, Shutdown};
use node_runtime::subscribe::Pulled;
use node_runtime::trace;
use protocol::{FleetKeys, Mode, PutCounts, RejectCounter, RobotConfig, Role, RunMsg};
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::Subscriber;

use crate::batch::batch_subscriber;
use crate::robot::{state_subscriber, RobotCtl};
use crate::run_end::RunEnd;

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

/// What the steps of [`run`] share.
struct Node {
    args: NodeArgs,
    session: zenoh::Session,
    keys: FleetKeys,
    node_id: String,
    /// Batch mode and loop mode of the fleet (from its first robot).
    batch: bool,
    mode: Mode,
    rejects: Arc<RejectCounter>,
    end: Arc<RunEnd>,
    hosted: HashMap<String, Arc<Mutex<RobotCtl>>>,
    /// Subscribers and tokens held until the node shuts down.
    keep: Vec<Subscriber<()>>,
    tokens: Vec<LivelinessToken>,
}

pub async fn run(args: Args, shutdown: Shutdown) -> anyhow::Result<()> {
    let args = args.node;
    let start = args.start(&shutdown).await?;
    let (mut node, configs) = Node::open(args, start).await?;
    for cfg in configs {
        node.host(cfg).await?;
    }
    if node.batch {
        node.batch_subscriber().await?;
    }
    let runs = node.run_subscriber().await?;
    node.serve_runs(&runs, &shutdown).await;
    node.shut_down().await
}

/// The robots of `configs` whose law runs in this process (not `controller = "in-plant"`);
/// an error if there is none.
fn hosted_here(fleet: &str, configs: Vec<RobotConfig>) -> anyhow::Result<Vec<RobotConfig>> {
    let (configs, in_plant): (Vec<_>, Vec<_>) = configs.into_iter().partition(|c| !c.in_plant());
    if !in_plant.is_empty() {
        tracing::info!(robots = ?in_plant.iter().map(|c| &c.id).collect::<Vec<_>>(), "not hosted here: their laws run in their plant-sim (controller = \"in-plant\")");
    }
    if configs.is_empty() {
        anyhow::bail!(
            "fleet {fleet}: every robot asked of this controller runs its law in its plant-sim process (controller = \"in-plant\"): nothing to host",
        );
    }
    Ok(configs)
}

impl Node {
    /// The started node: the robots it hosts, the run's end declared, the trace started;
    /// with the configs of the robots to host.
    async fn open(args: NodeArgs, start: NodeStart) -> anyhow::Result<(Node, Vec<RobotConfig>)> {
        let NodeStart {
            session,
            keys,
            configs,
        } = start;
        tracing::info!(fleet = %args.fleet, robots = ?configs.iter().map(|c| &c.id).collect::<Vec<_>>(), "controller hosting");
        let rejects = Arc::new(RejectCounter::default());
        let batch = configs.first().is_some_and(|c| c.run.batch);
        let mode = configs.first().map(|c| c.run.mode).unwrap_or_default();
        let node_id = args.node_id_or("controller");
        let configs = hosted_here(&args.fleet, configs)?;
        let ids: Vec<String> = configs.iter().map(|c| c.id.clone()).collect();
        let counts = Arc::new(PutCounts::default());
        let end = RunEnd::declare(&session, &keys, node_id.clone(), ids.clone(), counts).await?;
        if let Some(path) = &args.trace {
            trace::init(path, ids, 1 << 23);
        }
        let node = Node {
            args,
            session,
            keys,
            node_id,
            batch,
            mode,
            rejects,
            end: Arc::new(end),
            hosted: HashMap::new(),
            keep: Vec::new(),
            tokens: Vec::new(),
        };
        Ok((node, configs))
    }

    /// Hosts one robot: its law (and its streamed reference's subscriber), its publishers,
    /// and in per-robot mode its state subscriber; then its liveliness token.
    async fn host(&mut self, cfg: RobotConfig) -> anyhow::Result<()> {
        let (session, keys) = (&self.session, &self.keys);
        let ctl = RobotLoop::new(cfg.clone())?;
        if let Some((name, dim, slot)) = ctl.streamed() {
            let sub = node_runtime::node::subscribe_reference(
                session,
                keys,
                name,
                self.rejects.clone(),
                move |m| slot.offer(m, dim),
            )
            .await
            .map_err(|e| anyhow::anyhow!("subscribing {}: {e}", keys.reference(name)))?;
            self.keep.push(sub);
        }
        let index = self.hosted.len();
        let ctl = RobotCtl::declare(session, keys, &cfg, index, ctl, &self.end).await?;
        let ctl = Arc::new(Mutex::new(ctl));
        self.hosted.insert(cfg.id.clone(), ctl.clone());
        if !self.batch {
            let sub = state_subscriber(session, keys, &cfg.id, ctl, self.rejects.clone()).await?;
            self.keep.push(sub);
        }
        let token = liveliness_token(session, keys.alive(Role::Controller, &cfg.id))
            .await
            .map_err(|e| anyhow::anyhow!("liveliness token: {e}"))?;
        self.tokens.push(token);
        Ok(())
    }

    /// Batch mode: the one subscriber of every plant node's state batches.
    async fn batch_subscriber(&mut self) -> anyhow::Result<()> {
        let sub = batch_subscriber(
            &self.session,
            &self.keys,
            self.node_id.clone(),
            std::mem::take(&mut self.hosted),
            self.rejects.clone(),
            self.mode,
            self.end.clone(),
        )
        .await?;
        self.keep.push(sub);
        Ok(())
    }

    /// The subscription to the fleet's run messages (held until the session is closed).
    async fn run_subscriber(&self) -> anyhow::Result<Pulled<RunMsg>> {
        Pulled::declare(&self.session, self.keys.run(), self.rejects.clone())
            .await
            .map_err(|e| anyhow::anyhow!("subscribing {}: {e}", self.keys.run()))
    }

    /// Follows the runs until shutdown (or, with `--exit-on-stop`, a run's stop).
    async fn serve_runs(&self, runs: &Pulled<RunMsg>, shutdown: &Shutdown) {
        loop {
            tokio::select! {
                _ = shutdown.wait() => break,
                m = runs.recv() => match m {
                    None => break,
                    Some(RunMsg::Start { run_id, mode, t0_unix_ns, ticks }) => {
                        self.end.start(run_id, mode, t0_unix_ns, ticks)
                    }
                    Some(RunMsg::Stop { run_id }) => {
                        // a run stopped early still reports what it published
                        let end = self.end.clone();
                        let _ = tokio::task::spawn_blocking(move || end.stopped(run_id)).await;
                        if self.args.exit_on_stop {
                            tracing::info!(run_id, "run stopped, exiting");
                            break;
                        }
                    }
                },
            }
        }
    }

    /// Drops the declarations, reports what was lost or refused, writes the trace, closes
    /// the session.
    async fn shut_down(self) -> anyhow::Result<()> {
        drop(self.tokens);
        drop(self.keep);
        let paced = &self.end.paced;
        if !paced.flush(Duration::from_secs(2)) || paced.dropped() > 0 {
            tracing::warn!(
                dropped = paced.dropped(),
                "telemetry lost in the paced queue"
            );
        }
        self.rejects.report();
        match trace::finish() {
            Ok(0) => {}
            Ok(n) => tracing::info!(rows = n, "trace written"),
            Err(e) => tracing::warn!("writing the trace: {e}"),
        }
        self.session
            .close()
            .await
            .map_err(|e| anyhow::anyhow!("closing the session: {e}"))
    }
}
