//! What a plant-sim declares for the robots it hosts, once, before any run:
//!
//! * every robot: its plant's liveliness token;
//! * a robot with a separate controller: its command subscriber and its loop state
//!   publisher (`express`, real-time priority, dropping under congestion in realtime), or in
//!   batch mode the node's command-batch subscriber and state-batch publisher; a copy of
//!   every state published and every command received goes to the [`crate::outbox`] tap;
//! * a robot whose law runs here (`controller = "in-plant"`): the controller's liveliness
//!   token too (this process is its controller), a streamed reference's subscriber, and the
//!   tap keys of its state, command and telemetry (per robot, or the node's three batch
//!   keys), sent from the tap thread.

use std::collections::HashMap;
use std::sync::Arc;
use std::time::Instant;

use controller::robot_loop::StreamedSlot;
use node_runtime::subscribe::subscribe_decoded;
use node_runtime::trace::{self, Stage};
use node_runtime::{CountedPublisher, ZenohCodec};
use protocol::{
    CmdBatchMsg, CmdMsg, FleetKeys, PutCounts, RejectCounter, RobotConfig, Role, StateBatchMsg,
    StateMsg, TelemetryBatchMsg, TelemetryMsg,
};
use zenoh::bytes::Encoding;
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::qos::{CongestionControl, Priority};

use crate::inbox::{accept, Inbox};
use crate::outbox::{Item, Kind, Outbox, TapKey};
use crate::ticker::{InPlantTap, LoopOut, LoopPub};

/// The declarations of a plant-sim's robots.
pub struct Hosted {
    pub subscribers: Vec<Subscriber<()>>,
    pub loop_out: LoopOut,
    /// The tap keys of the in-plant laws' messages (none when no law runs here).
    pub in_plant: Option<InPlantTap>,
    /// Per robot index: the slot of its streamed reference (in-plant laws only).
    pub streamed: HashMap<usize, Arc<StreamedSlot>>,
    pub tokens: Vec<LivelinessToken>,
}

async fn publisher(
    session: &zenoh::Session,
    key: String,
    encoding: Encoding,
    congestion: CongestionControl,
    priority: Priority,
    express: bool,
) -> anyhow::Result<Publisher<'static>> {
    session
        .declare_publisher(key.clone())
        .encoding(encoding)
        .congestion_control(congestion)
        .priority(priority)
        .express(express)
        .await
        .map_err(|e| anyhow::anyhow!("declaring {key}: {e}"))
}

/// Where what a plant-sim's robots receive and publish ends up: the tick thread's inbox,
/// the reject counts, the put counts, and the tap.
#[derive(Clone, Copy)]
pub struct Ends<'a> {
    pub inbox: &'a Arc<Inbox>,
    pub rejects: &'a Arc<RejectCounter>,
    pub counts: &'a PutCounts,
    pub tap: &'a Outbox,
}

/// The tap key of an in-plant law's message on `key`, with its publisher there, below the
/// loop's priority. A `tapped` message (state, command) reaches the recorder through the tap,
/// so its own key is best effort, for outside subscribers; an untapped one (telemetry: the
/// recorder subscribes to telemetry keys) is put there reliably.
async fn own(
    session: &zenoh::Session,
    key: String,
    encoding: Encoding,
    counts: &PutCounts,
    tapped: bool,
) -> anyhow::Result<TapKey> {
    let congestion = if tapped {
        CongestionControl::Drop
    } else {
        CongestionControl::Block
    };
    let p = publisher(session, key, encoding, congestion, Priority::Data, false).await?;
    Ok(TapKey::own(p, counts, tapped))
}

impl Hosted {
    pub async fn declare(
        session: &zenoh::Session,
        keys: &FleetKeys,
        configs: &[RobotConfig],
        node_id: &str,
        ends: Ends<'_>,
    ) -> anyhow::Result<Hosted> {
        let Ends {
            inbox,
            rejects,
            counts,
            tap,
        } = ends;
        let counted = |p: Publisher<'static>| {
            let copy = TapKey::copy(p.key_expr().as_str(), p.encoding());
            LoopPub {
                publisher: CountedPublisher::new(p, counts),
                copy,
            }
        };
        let batch = configs.first().is_some_and(|c| c.run.batch);
        let mode = configs.first().map(|c| c.run.mode).unwrap_or_default();
        let mut h = Hosted {
            subscribers: Vec::new(),
            loop_out: LoopOut::PerRobot(Arc::new(Vec::new())),
            in_plant: None,
            streamed: HashMap::new(),
            tokens: Vec::new(),
        };
        let mut loop_pubs = Vec::new();
        let mut per_robot_outbox = Vec::new();
        for (i, c) in configs.iter().enumerate() {
            h.token(session, keys.alive(Role::Plant, &c.id)).await?;
            if c.in_plant() {
                h.token(session, keys.alive(Role::Controller, &c.id))
                    .await?;
                h.streamed_subscriber(session, keys, c, i, rejects).await?;
                loop_pubs.push(None);
                per_robot_outbox.push(if batch {
                    None
                } else {
                    Some([
                        own(
                            session,
                            keys.state(&c.id),
                            StateMsg::encoding(),
                            counts,
                            true,
                        )
                        .await?,
                        own(session, keys.cmd(&c.id), CmdMsg::encoding(), counts, true).await?,
                        own(
                            session,
                            keys.telemetry(&c.id),
                            TelemetryMsg::encoding(),
                            counts,
                            false,
                        )
                        .await?,
                    ])
                });
                continue;
            }
            per_robot_outbox.push(None);
            if batch {
                loop_pubs.push(None);
                continue;
            }
            h.subscribers
                .push(cmd_subscriber(session, keys, c, i, inbox, rejects, tap).await?);
            let p = publisher(
                session,
                keys.state(&c.id),
                StateMsg::encoding(),
                node_runtime::node::loop_congestion(mode),
                Priority::RealTime,
                true,
            )
            .await?;
            loop_pubs.push(Some(counted(p)));
        }
        let any_in_plant = configs.iter().any(|c| c.in_plant());
        if !batch {
            h.loop_out = LoopOut::PerRobot(Arc::new(loop_pubs));
            h.in_plant = any_in_plant.then_some(InPlantTap::PerRobot(per_robot_outbox));
            return Ok(h);
        }
        let separate: HashMap<String, usize> = configs
            .iter()
            .enumerate()
            .filter(|(_, c)| !c.in_plant())
            .map(|(i, c)| (c.id.clone(), i))
            .collect();
        if !separate.is_empty() {
            let sub =
                batch_cmd_subscriber(session, keys, node_id, separate, inbox, rejects, tap).await?;
            h.subscribers.push(sub);
        }
        let p = publisher(
            session,
            keys.batch_state(node_id),
            StateBatchMsg::encoding(),
            node_runtime::node::loop_congestion(mode),
            Priority::RealTime,
            true,
        )
        .await?;
        h.loop_out = LoopOut::Batch(Arc::new(counted(p)));
        tracing::info!(node = %node_id, "batch mode: one state message per tick");
        if any_in_plant {
            let (s, e) = (keys.batch_state(node_id), StateBatchMsg::encoding());
            let state = own(session, s, e, counts, true).await?;
            let (c, e) = (keys.batch_cmd(node_id, node_id), CmdBatchMsg::encoding());
            let cmd = own(session, c, e, counts, true).await?;
            let (t, e) = (keys.batch_telemetry(node_id), TelemetryBatchMsg::encoding());
            let tel = own(session, t, e, counts, false).await?;
            h.in_plant = Some(InPlantTap::Batch([state, cmd, tel]));
        }
        Ok(h)
    }

    async fn token(&mut self, session: &zenoh::Session, key: String) -> anyhow::Result<()> {
        let t = session
            .liveliness()
            .declare_token(key)
            .await
            .map_err(|e| anyhow::anyhow!("liveliness token: {e}"))?;
        self.tokens.push(t);
        Ok(())
    }

    /// An in-plant law's streamed reference: a subscriber filling a slot kept across runs.
    async fn streamed_subscriber(
        &mut self,
        session: &zenoh::Session,
        keys: &FleetKeys,
        c: &RobotConfig,
        i: usize,
        rejects: &Arc<RejectCounter>,
    ) -> anyhow::Result<()> {
        let protocol::manifest::ResolvedReference::Streamed { name, dim, .. } = &c.reference else {
            return Ok(());
        };
        let slot = Arc::new(StreamedSlot::default());
        let (s2, dim) = (slot.clone(), *dim);
        let sub = node_runtime::node::subscribe_reference(
            session,
            keys,
            name,
            rejects.clone(),
            move |m| s2.offer(m, dim),
        )
        .await
        .map_err(|e| anyhow::anyhow!("subscribing {}: {e}", keys.reference(name)))?;
        self.subscribers.push(sub);
        self.streamed.insert(i, slot);
        Ok(())
    }
}

/// A separate controller's commands for robot `i`, into its inbox slot.
async fn cmd_subscriber(
    session: &zenoh::Session,
    keys: &FleetKeys,
    c: &RobotConfig,
    i: usize,
    inbox: &Arc<Inbox>,
    rejects: &Arc<RejectCounter>,
    tap: &Outbox,
) -> anyhow::Result<Subscriber<()>> {
    let (inbox, rejects, id, key, tap) = (
        inbox.clone(),
        rejects.clone(),
        c.id.clone(),
        keys.cmd(&c.id),
        tap.clone(),
    );
    subscribe_decoded(session, key.clone(), rejects, arrival, {
        move |(now, rx_ns), cmd: CmdMsg, rx| {
            if cmd.robot != id || cmd.u.iter().any(|u| !u.is_finite()) {
                return rx.refuse("wrong robot or non-finite command");
            }
            copy_to_tap(&tap, rx.sample, rx.bytes);
            let seq = cmd.seq;
            let mut slots = inbox.slots.lock().unwrap_or_else(|e| e.into_inner());
            if accept(&mut slots[i], cmd, now) {
                drop(slots);
                inbox.cv.notify_all();
            }
            if let Some(t) = rx_ns {
                trace::mark_ns(i, seq, Stage::CmdRx, t);
            }
        }
    })
    .await
    .map_err(|e| anyhow::anyhow!("subscribing {key}: {e}"))
}

/// A command's arrival: when (for the inbox) and, when tracing, the trace clock.
fn arrival() -> (Instant, Option<u64>) {
    (Instant::now(), trace::stamp())
}

/// Batch mode: the command batches of every controller for this node's separate robots
/// (`index`: robot id → slot). This node's own batches (its in-plant laws' commands, on the
/// same key pattern for the coordinator) are skipped.
async fn batch_cmd_subscriber(
    session: &zenoh::Session,
    keys: &FleetKeys,
    node_id: &str,
    index: HashMap<String, usize>,
    inbox: &Arc<Inbox>,
    rejects: &Arc<RejectCounter>,
    tap: &Outbox,
) -> anyhow::Result<Subscriber<()>> {
    let (inbox, rejects, key) = (inbox.clone(), rejects.clone(), keys.batch_cmds_for(node_id));
    let (own, tap) = (node_id.to_string(), tap.clone());
    subscribe_decoded(session, key.clone(), rejects, arrival, {
        move |(now, rx_ns), batch: CmdBatchMsg, rx| {
            if batch.node == own {
                return; // this node's in-plant laws' commands: tapped where they were made
            }
            copy_to_tap(&tap, rx.sample, rx.bytes);
            let mut taken = false;
            let mut slots = inbox.slots.lock().unwrap_or_else(|e| e.into_inner());
            for cmd in batch.cmds {
                match index.get(&cmd.robot) {
                    Some(&i) if cmd.u.iter().all(|u| u.is_finite()) => {
                        if let Some(t) = rx_ns {
                            trace::mark_ns(i, cmd.seq, Stage::CmdRx, t);
                        }
                        taken |= accept(&mut slots[i], cmd, now);
                    }
                    _ => rx.refuse("unknown robot or non-finite command in a batch"),
                }
            }
            drop(slots);
            if taken {
                inbox.cv.notify_all();
            }
        }
    })
    .await
    .map_err(|e| anyhow::anyhow!("subscribing {key}: {e}"))
}

/// The recorder's copy of a command message that reached this node and decoded (a payload
/// this node refuses is counted in its rejects, and never copied: a forged oversized one must
/// not take the real messages of its tap with it).
fn copy_to_tap(tap: &Outbox, sample: &zenoh::sample::Sample, bytes: &[u8]) {
    tap.send(Item {
        to: TapKey::copy(sample.key_expr().as_str(), sample.encoding()),
        kind: Kind::Cmd,
        bytes: bytes.to_vec(),
    });
}
