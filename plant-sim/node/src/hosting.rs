//! What a plant-sim declares for the robots it hosts, once, before any run:
//!
//! * every robot: its plant's liveliness token;
//! * a robot with a separate controller: its command subscriber ([`crate::commands`]) and its loop state
//!   publisher (`express`, real-time priority, dropping under congestion in realtime), or in
//!   batch mode the node's command-batch subscriber and state-batch publisher; a copy of
//!   every state published and every command received goes to the [`crate::outbox`] tap;
//! * a robot whose law runs here (`controller = "in-plant"`): the controller's liveliness
//!   token too (this process is its controller), a streamed reference's subscriber, and the
//!   tap keys of its state, command and telemetry (per robot, or the node's three batch
//!   keys), sent from the tap thread.

use std::collections::HashMap;
use std::sync::Arc;

use controller::robot_loop::StreamedSlot;
use node_runtime::declare::{liveliness_token, loop_publisher};
use node_runtime::{CountedPublisher, ZenohCodec};
use protocol::{
    CmdBatchMsg, CmdMsg, FleetKeys, Mode, PutCounts, RejectCounter, RobotConfig, Role,
    StateBatchMsg, StateMsg, TelemetryBatchMsg, TelemetryMsg,
};
use zenoh::bytes::Encoding;
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::Subscriber;
use zenoh::qos::{CongestionControl, Priority};

use crate::commands::{batch_cmd_subscriber, cmd_subscriber};
use crate::inbox::Inbox;
use crate::outbox::{Outbox, TapKey};
use crate::publish::{InPlantTap, LoopOut, LoopPub};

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

/// Where what a plant-sim's robots receive and publish ends up: the tick thread's inbox,
/// the reject counts, the put counts, and the tap.
#[derive(Clone, Copy)]
pub struct Ends<'a> {
    pub inbox: &'a Arc<Inbox>,
    pub rejects: &'a Arc<RejectCounter>,
    pub counts: &'a PutCounts,
    pub tap: &'a Outbox,
}

/// What the declaration steps share.
struct Declaring<'a> {
    session: &'a zenoh::Session,
    keys: &'a FleetKeys,
    node_id: &'a str,
    ends: Ends<'a>,
    /// Batch mode and loop mode of the fleet (from its first robot).
    batch: bool,
    mode: Mode,
}

/// What one robot contributes to the node's per-robot outputs: its loop state publisher (a
/// robot with a separate controller, per-robot mode) and its tap keys (an in-plant law,
/// per-robot mode).
type RobotOut = (Option<LoopPub>, Option<[TapKey; 3]>);

impl Declaring<'_> {
    /// A loop publisher (state or state batch), its puts counted, a copy of each to the tap.
    async fn loop_pub(&self, key: String, encoding: Encoding) -> anyhow::Result<LoopPub> {
        let p = loop_publisher(self.session, key.clone(), encoding, self.mode)
            .await
            .map_err(|e| anyhow::anyhow!("declaring {key}: {e}"))?;
        let copy = TapKey::copy(p.key_expr().as_str(), p.encoding());
        Ok(LoopPub {
            publisher: CountedPublisher::new(p, self.ends.counts),
            copy,
        })
    }

    /// The tap key of an in-plant law's message on `key`, with its publisher there, below the
    /// loop's priority. A `tapped` message (state, command) reaches the recorder through the
    /// tap, so its own key is best effort, for outside subscribers; an untapped one
    /// (telemetry: the recorder subscribes to telemetry keys) is put there reliably.
    async fn own(&self, key: String, encoding: Encoding, tapped: bool) -> anyhow::Result<TapKey> {
        let congestion = if tapped {
            CongestionControl::Drop
        } else {
            CongestionControl::Block
        };
        let p = self
            .session
            .declare_publisher(key.clone())
            .encoding(encoding)
            .congestion_control(congestion)
            .priority(Priority::Data)
            .express(false)
            .await
            .map_err(|e| anyhow::anyhow!("declaring {key}: {e}"))?;
        Ok(TapKey::own(p, self.ends.counts, tapped))
    }

    /// Per-robot mode: the tap keys of in-plant robot `id`'s state, command and telemetry.
    async fn own_keys(&self, id: &str) -> anyhow::Result<[TapKey; 3]> {
        let k = self.keys;
        Ok([
            self.own(k.state(id), StateMsg::encoding(), true).await?,
            self.own(k.cmd(id), CmdMsg::encoding(), true).await?,
            self.own(k.telemetry(id), TelemetryMsg::encoding(), false)
                .await?,
        ])
    }

    /// Batch mode: the tap keys of the node's state, command and telemetry batches.
    async fn own_batch_keys(&self) -> anyhow::Result<[TapKey; 3]> {
        let (k, node) = (self.keys, self.node_id);
        let (s, e) = (k.batch_state(node), StateBatchMsg::encoding());
        let state = self.own(s, e, true).await?;
        let (c, e) = (k.batch_cmd(node, node), CmdBatchMsg::encoding());
        let cmd = self.own(c, e, true).await?;
        let (t, e) = (k.batch_telemetry(node), TelemetryBatchMsg::encoding());
        let tel = self.own(t, e, false).await?;
        Ok([state, cmd, tel])
    }
}

impl Hosted {
    pub async fn declare(
        session: &zenoh::Session,
        keys: &FleetKeys,
        configs: &[RobotConfig],
        node_id: &str,
        ends: Ends<'_>,
    ) -> anyhow::Result<Hosted> {
        let d = Declaring {
            session,
            keys,
            node_id,
            ends,
            batch: configs.first().is_some_and(|c| c.run.batch),
            mode: configs.first().map(|c| c.run.mode).unwrap_or_default(),
        };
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
            let (loop_pub, own) = h.robot(&d, c, i).await?;
            loop_pubs.push(loop_pub);
            per_robot_outbox.push(own);
        }
        let any_in_plant = configs.iter().any(|c| c.in_plant());
        if d.batch {
            h.batch(&d, configs, any_in_plant).await?;
        } else {
            h.loop_out = LoopOut::PerRobot(Arc::new(loop_pubs));
            h.in_plant = any_in_plant.then_some(InPlantTap::PerRobot(per_robot_outbox));
        }
        Ok(h)
    }

    /// Robot `i`'s declarations: its plant's token; an in-plant law's controller token,
    /// streamed reference and (per robot) tap keys; a separate controller's command
    /// subscriber and state publisher (per robot; in batch mode they are the node's).
    async fn robot(
        &mut self,
        d: &Declaring<'_>,
        c: &RobotConfig,
        i: usize,
    ) -> anyhow::Result<RobotOut> {
        let (session, keys) = (d.session, d.keys);
        self.token(session, keys.alive(Role::Plant, &c.id)).await?;
        if c.in_plant() {
            self.token(session, keys.alive(Role::Controller, &c.id))
                .await?;
            self.streamed_subscriber(session, keys, c, i, d.ends.rejects)
                .await?;
            let own = if d.batch {
                None
            } else {
                Some(d.own_keys(&c.id).await?)
            };
            return Ok((None, own));
        }
        if d.batch {
            return Ok((None, None));
        }
        let Ends {
            inbox,
            rejects,
            tap,
            ..
        } = d.ends;
        let sub = cmd_subscriber(session, keys, c, i, inbox, rejects, tap).await?;
        self.subscribers.push(sub);
        let p = d.loop_pub(keys.state(&c.id), StateMsg::encoding()).await?;
        Ok((Some(p), None))
    }

    /// Batch mode: the node's command-batch subscriber (when some robot has a separate
    /// controller), its state-batch publisher, and the in-plant laws' batch tap keys.
    async fn batch(
        &mut self,
        d: &Declaring<'_>,
        configs: &[RobotConfig],
        any_in_plant: bool,
    ) -> anyhow::Result<()> {
        let (session, keys, node_id) = (d.session, d.keys, d.node_id);
        let separate: HashMap<String, usize> = configs
            .iter()
            .enumerate()
            .filter(|(_, c)| !c.in_plant())
            .map(|(i, c)| (c.id.clone(), i))
            .collect();
        if !separate.is_empty() {
            let Ends {
                inbox,
                rejects,
                tap,
                ..
            } = d.ends;
            let sub =
                batch_cmd_subscriber(session, keys, node_id, separate, inbox, rejects, tap).await?;
            self.subscribers.push(sub);
        }
        let p = d
            .loop_pub(keys.batch_state(node_id), StateBatchMsg::encoding())
            .await?;
        self.loop_out = LoopOut::Batch(Arc::new(p));
        tracing::info!(node = %node_id, "batch mode: one state message per tick");
        if any_in_plant {
            self.in_plant = Some(InPlantTap::Batch(d.own_batch_keys().await?));
        }
        Ok(())
    }

    async fn token(&mut self, session: &zenoh::Session, key: String) -> anyhow::Result<()> {
        let t = liveliness_token(session, key)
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
