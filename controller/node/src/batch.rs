//! Batch mode: one subscriber for every plant node's state batches; each batch is answered
//! with one command batch (the robots of it this controller hosts) on
//! `batch/<plant>/cmd/<this controller>`, and one telemetry batch when some are due.

use std::collections::HashMap;
use std::sync::{Arc, Mutex};

use node_runtime::declare::loop_publisher;
use node_runtime::subscribe::{subscribe_decoded, Received};
use node_runtime::trace::{self, Stage};
use node_runtime::{CountedPublisher, ZenohCodec};
use protocol::{
    CmdBatchMsg, CmdMsg, FleetKeys, Mode, RejectCounter, StateBatchMsg, StateMsg,
    TelemetryBatchMsg, TelemetryMsg, WireMessage,
};
use zenoh::pubsub::Subscriber;
use zenoh::qos::Priority;
use zenoh::Wait;

use crate::robot::RobotCtl;
use crate::run_end::{Gate, RunEnd};

/// What the batch subscriber's callback holds.
struct BatchLoop {
    session: zenoh::Session,
    keys: FleetKeys,
    node_id: String,
    mode: Mode,
    /// The hosted robots, by id.
    hosted: HashMap<String, Arc<Mutex<RobotCtl>>>,
    /// One command publisher per plant node, declared on its first batch.
    cmd_pubs: Mutex<HashMap<String, CountedPublisher>>,
    tel_pub: Arc<CountedPublisher>,
    end: Arc<RunEnd>,
}

/// The answers to one state batch.
#[derive(Default)]
struct Answers {
    cmds: Vec<CmdMsg>,
    tels: Vec<TelemetryMsg>,
    /// (trace index, robot, run id, seq) of each state answered.
    answered: Vec<(usize, String, u64, u64)>,
    /// Whether every answer is a cached one (a lockstep re-send's batch, answered again):
    /// the command batch is then put as a re-send.
    all_repeats: bool,
}

/// Declares the node's telemetry batch publisher and the state batch subscriber.
pub async fn batch_subscriber(
    session: &zenoh::Session,
    keys: &FleetKeys,
    node_id: String,
    hosted: HashMap<String, Arc<Mutex<RobotCtl>>>,
    rejects: Arc<RejectCounter>,
    mode: Mode,
    end: Arc<RunEnd>,
) -> anyhow::Result<Subscriber<()>> {
    let tel_key = keys.batch_telemetry(&node_id);
    let tel_pub = session
        .declare_publisher(tel_key.clone())
        .encoding(TelemetryBatchMsg::encoding())
        // as the loop's: a lockstep run records every telemetry batch, realtime never waits
        .congestion_control(node_runtime::node::loop_congestion(mode))
        .priority(Priority::Data)
        .await
        .map_err(|e| anyhow::anyhow!("declaring {tel_key}: {e}"))?;
    let lp = BatchLoop {
        session: session.clone(),
        keys: keys.clone(),
        node_id,
        mode,
        hosted,
        cmd_pubs: Mutex::new(HashMap::new()),
        tel_pub: Arc::new(CountedPublisher::new(tel_pub, &end.counts)),
        end,
    };
    let key = keys.batch_states();
    subscribe_decoded(
        session,
        key.clone(),
        rejects,
        trace::stamp,
        move |rx_ns, batch: StateBatchMsg, rx| lp.on_batch(rx_ns, batch, rx),
    )
    .await
    .map_err(|e| anyhow::anyhow!("subscribing {key}: {e}"))
}

impl BatchLoop {
    /// One state batch: answer the hosted robots' states, publish their commands, queue
    /// their telemetry, then count them answered.
    #[inline]
    fn on_batch(&self, rx_ns: Option<u64>, batch: StateBatchMsg, rx: &Received<'_>) {
        let StateBatchMsg { node, states } = batch;
        // held until the batch's answers are published: a stop waits for them
        let gate = self.end.gate();
        let a = self.answer(rx_ns, states, rx, &gate);
        if a.cmds.is_empty() {
            return;
        }
        if !self.publish_cmds(&node, a.cmds, &a.answered, a.all_repeats) {
            return;
        }
        if !a.tels.is_empty() {
            let msg = TelemetryBatchMsg {
                node: self.node_id.clone(),
                items: a.tels,
            };
            self.end.paced.put(&self.tel_pub, msg.encode());
        }
        for (_, robot, run_id, seq) in &a.answered {
            self.end.answered(robot, *run_id, *seq);
        }
    }

    /// Steps the law of each hosted robot of the batch (another controller's are skipped, so
    /// are those of a stopped run; a state its law does not accept or its window does not
    /// admit is refused).
    #[inline]
    fn answer(
        &self,
        rx_ns: Option<u64>,
        states: Vec<StateMsg>,
        rx: &Received<'_>,
        gate: &Gate<'_>,
    ) -> Answers {
        let mut out = Answers {
            all_repeats: true,
            ..Answers::default()
        };
        for s in states {
            let Some(ctl) = self.hosted.get(&s.robot) else {
                continue; // another controller's robot
            };
            if !gate.admits(s.run_id) {
                continue; // its run was stopped
            }
            let mut g = ctl.lock().unwrap_or_else(|e| e.into_inner());
            if !g.ctl.accepts(&s) {
                drop(g);
                rx.refuse("wrong dimension or non-finite state in a batch");
                continue;
            }
            if let Err(up_to) = g.in_window(&s) {
                drop(g);
                rx.refuse_seq(s.seq, &up_to);
                continue;
            }
            g.mark_rx(s.seq, rx_ns);
            if let Some(a) = g.answer(&s) {
                out.answered
                    .push((g.index, s.robot.clone(), s.run_id, s.seq));
                out.cmds.push(a.cmd);
                out.tels.extend(a.tel);
                out.all_repeats &= a.repeat;
            }
        }
        out
    }

    /// Publishes `cmds` to plant node `plant` as one batch (declaring its publisher on its
    /// first batch), as a re-send when every command is a `repeat`; `false` if that
    /// declaration failed.
    #[inline]
    fn publish_cmds(
        &self,
        plant: &str,
        cmds: Vec<CmdMsg>,
        answered: &[(usize, String, u64, u64)],
        repeat: bool,
    ) -> bool {
        let mut pubs = self.cmd_pubs.lock().unwrap_or_else(|e| e.into_inner());
        if !pubs.contains_key(plant) {
            let k = self.keys.batch_cmd(plant, &self.node_id);
            match loop_publisher(&self.session, k.clone(), CmdBatchMsg::encoding(), self.mode)
                .wait()
            {
                Ok(p) => {
                    pubs.insert(
                        plant.to_string(),
                        CountedPublisher::new(p, &self.end.counts),
                    );
                }
                Err(e) => {
                    tracing::warn!("declaring {k}: {e}");
                    return false;
                }
            }
        }
        if let Some(p) = pubs.get(plant) {
            let msg = CmdBatchMsg {
                node: self.node_id.clone(),
                cmds,
            };
            let put = if repeat {
                p.put_resent(msg.encode())
            } else {
                p.put(msg.encode())
            };
            if let Err(e) = put {
                tracing::warn!("publishing a command batch: {e}");
            }
            for (i, _, _, seq) in answered {
                trace::mark(*i, *seq, Stage::CmdPut);
            }
        }
        true
    }
}
