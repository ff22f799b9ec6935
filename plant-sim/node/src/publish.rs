//! Where a tick's messages go ([`Out`]) and how they leave: the separate robots' states on
//! their loop publishers (per robot, or one batch for the node), a copy of each to the tap;
//! the in-plant robots' states answered at once by their laws on the tick thread, their
//! state, command and telemetry queued on the tap ([`crate::outbox`]).

use std::sync::Arc;
use std::time::Instant;

use node_runtime::trace::{self, Stage};
use node_runtime::CountedPublisher;
use protocol::{
    CmdBatchMsg, CmdMsg, StateBatchMsg, StateMsg, TelemetryBatchMsg, TelemetryMsg, WireMessage,
};
use zenoh::Wait;

use crate::events::EventSink;
use crate::inbox::Inbox;
use crate::outbox::{Item, Kind, Outbox, TapKey};
use crate::robot_run::{RobotRun, TickReport};

/// A loop publisher, and where the tap records a copy of what it published.
pub struct LoopPub {
    pub publisher: CountedPublisher,
    pub copy: TapKey,
}

/// Where the loop's states go: one publisher per robot, or one batch publisher for the node.
pub enum LoopOut {
    /// `ppc/<fleet>/robot/<id>/state` per robot (indexed like the robots).
    /// `None` for a robot whose law runs here.
    PerRobot(Arc<Vec<Option<LoopPub>>>),
    /// `ppc/<fleet>/batch/<node>/state`.
    Batch(Arc<LoopPub>),
}

/// Where a tick's messages go.
pub struct Out {
    /// This plant node's id.
    pub node: String,
    /// The states of robots whose controller is another process.
    pub loop_out: LoopOut,
    /// The tap: copies of the loop's states, and the in-plant robots' messages.
    pub tap: Outbox,
    /// The tap keys of the in-plant robots' messages (none when no law runs here).
    pub in_plant: Option<InPlantTap>,
}

/// The tap keys of the in-plant laws' messages.
pub enum InPlantTap {
    /// Per robot index, (state, command, telemetry); absent for robots with a separate
    /// controller.
    PerRobot(Vec<Option<[TapKey; 3]>>),
    /// The node's state, command and telemetry batch keys.
    Batch([TapKey; 3]),
}

/// Publishes the states of the live `robots` at tick `seq` (stamping their send time) and
/// answers the in-plant ones at once; `only`: a lockstep re-send of tick `seq` to these
/// separate robots, put again and counted as re-sent but not copied to the tap (the
/// recording holds each tick once). The run's last states go through `reliable`
/// (`CongestionControl::Block`) when given: a realtime loop's publishers drop under
/// congestion, but the coordinator waits for every robot's last tick.
#[allow(clippy::too_many_arguments)]
pub(crate) fn publish(
    inbox: &Inbox,
    out: &Out,
    robots: &mut [RobotRun],
    only: Option<&[usize]>,
    run_id: u64,
    seq: u64,
    report: &TickReport,
    events: &EventSink,
    reliable: Option<&zenoh::Session>,
) {
    let live = |r: &RobotRun| !r.failed && only.is_none_or(|o| o.contains(&r.index));
    let resend = only.is_some();
    stamp_sent(inbox, robots, &live, seq);
    let separate = robots.iter().filter(|r| live(r) && r.in_plant.is_none());
    match &out.loop_out {
        LoopOut::PerRobot(pubs) => {
            for r in separate {
                let Some(p) = pubs.get(r.index).and_then(Option::as_ref) else {
                    continue;
                };
                trace::mark(r.index, seq, Stage::StateBuilt);
                let state = r.state(run_id, seq, report).encode();
                if let Err(e) = send(out, p, state, reliable, resend) {
                    tracing::warn!(robot = %r.cfg.id, "publishing state: {e}");
                }
                trace::mark(r.index, seq, Stage::StatePut);
            }
        }
        LoopOut::Batch(publisher) => {
            let how = (reliable, resend);
            publish_batch(out, publisher, separate, run_id, seq, report, how)
        }
    }
    if let Some(keys) = &out.in_plant {
        answer_in_plant(
            &out.tap, keys, &out.node, robots, &live, run_id, seq, report, events,
        );
    }
}

/// Stamps the send time of state `seq` in the inbox slots of the live separate robots.
#[inline]
fn stamp_sent(inbox: &Inbox, robots: &[RobotRun], live: &impl Fn(&RobotRun) -> bool, seq: u64) {
    let mut slots = inbox.slots.lock().unwrap_or_else(|e| e.into_inner());
    let now = Instant::now();
    for r in robots.iter().filter(|r| live(r) && r.in_plant.is_none()) {
        let s = &mut slots[r.index];
        s.sent = Some((seq, now));
        s.history[(seq % crate::inbox::HISTORY) as usize] = Some((seq, now));
        s.rtt_ns = None;
    }
}

/// Puts `bytes` on loop publisher `lp` (reliably through `reliable` when given), and a copy
/// to the tap; a `resend` is put and counted as re-sent, never copied again.
#[inline]
fn send(
    out: &Out,
    lp: &LoopPub,
    bytes: Vec<u8>,
    reliable: Option<&zenoh::Session>,
    resend: bool,
) -> zenoh::Result<()> {
    let p = &lp.publisher;
    if resend {
        return p.put_resent(bytes);
    }
    let copy = bytes.clone();
    match reliable {
        Some(s) => {
            let pp = p.publisher();
            s.put(pp.key_expr().clone(), bytes)
                .encoding(pp.encoding().clone())
                .congestion_control(zenoh::qos::CongestionControl::Block)
                .priority(zenoh::qos::Priority::RealTime)
                .express(true)
                .wait()?;
            p.count_one();
        }
        None => p.put(bytes)?,
    }
    out.tap.send(Item {
        to: lp.copy.clone(),
        kind: Kind::State,
        bytes: copy,
    });
    Ok(())
}

/// Batch mode: the states of the `separate` robots as one batch on `publisher` (reliably,
/// or as a re-send, as [`send`]).
#[inline]
fn publish_batch<'r>(
    out: &Out,
    publisher: &LoopPub,
    separate: impl Iterator<Item = &'r RobotRun>,
    run_id: u64,
    seq: u64,
    report: &TickReport,
    (reliable, resend): (Option<&zenoh::Session>, bool),
) {
    let built = trace::enabled().then(trace::mono_ns);
    let in_batch: Vec<&RobotRun> = separate.collect();
    let states: Vec<StateMsg> = in_batch
        .iter()
        .map(|r| r.state(run_id, seq, report))
        .collect();
    if states.is_empty() {
        return;
    }
    let batch = StateBatchMsg {
        node: out.node.clone(),
        states,
    };
    if let Err(e) = send(out, publisher, batch.encode(), reliable, resend) {
        tracing::warn!(node = %out.node, "publishing the state batch: {e}");
    }
    if let Some(built) = built {
        let put = trace::mono_ns();
        for r in in_batch {
            trace::mark_ns(r.index, seq, Stage::StateBuilt, built);
            trace::mark_ns(r.index, seq, Stage::StatePut, put);
        }
    }
}

/// What an in-plant robot's tick produced: its state, and its law's command and telemetry.
type LawOut = (StateMsg, Option<CmdMsg>, Option<TelemetryMsg>);

/// Builds the states of the live in-plant robots, answers each with its law on this thread
/// (the command for tick `seq`, held as `pending`), and queues state, command and telemetry
/// on the tap.
#[allow(clippy::too_many_arguments)]
fn answer_in_plant(
    outbox: &Outbox,
    pubs: &InPlantTap,
    node: &str,
    robots: &mut [RobotRun],
    live: &dyn Fn(&RobotRun) -> bool,
    run_id: u64,
    seq: u64,
    report: &TickReport,
    events: &EventSink,
) {
    let mut batch = (Vec::new(), Vec::new(), Vec::new());
    for r in robots
        .iter_mut()
        .filter(|r| live(r) && r.in_plant.is_some())
    {
        let Some((state, a_cmd, a_tel)) = step_law(r, run_id, seq, report, events) else {
            continue;
        };
        match pubs {
            InPlantTap::PerRobot(per) => {
                if let Some(keys) = per.get(r.index).and_then(Option::as_ref) {
                    tap_each(outbox, keys, (state, a_cmd, a_tel));
                }
            }
            InPlantTap::Batch(_) => {
                batch.0.push(state);
                batch.1.extend(a_cmd);
                batch.2.extend(a_tel);
            }
        }
    }
    if let InPlantTap::Batch(keys) = pubs {
        tap_batch(outbox, keys, node, batch);
    }
}

/// In-plant robot `r` at tick `seq`: builds its state and answers it with its law, holding
/// the command as `pending` (with when it was ready); its law's event is sent.
#[inline]
fn step_law(
    r: &mut RobotRun,
    run_id: u64,
    seq: u64,
    report: &TickReport,
    events: &EventSink,
) -> Option<LawOut> {
    let built = Instant::now();
    trace::mark(r.index, seq, Stage::StateBuilt);
    let state = r.state(run_id, seq, report);
    let ip = r.in_plant.as_mut()?;
    let answer = ip.ctl.answer(&state);
    if let Some(a) = &answer {
        let ready = Instant::now();
        trace::mark(r.index, seq, Stage::LawDone);
        let rtt = ready.duration_since(built).as_nanos() as u64;
        ip.pending = Some((seq, a.cmd.u.clone(), ready, rtt));
    }
    let (a_cmd, a_tel) = match answer {
        Some(mut a) => {
            if let Some(ev) = a.event.take() {
                events.send(ev);
            }
            (Some(a.cmd), a.tel)
        }
        None => (None, None),
    };
    Some((state, a_cmd, a_tel))
}

/// Per-robot mode: queues an in-plant robot's state, command and telemetry on its tap keys.
#[inline]
fn tap_each(outbox: &Outbox, [ps, pc, pt]: &[TapKey; 3], (state, cmd, tel): LawOut) {
    let item = |to: &TapKey, kind, bytes| Item {
        to: to.clone(),
        kind,
        bytes,
    };
    outbox.send(item(ps, Kind::State, state.encode()));
    if let Some(c) = cmd {
        outbox.send(item(pc, Kind::Cmd, c.encode()));
    }
    if let Some(t) = tel {
        outbox.send(item(pt, Kind::Telemetry, t.encode()));
    }
}

/// Batch mode: queues the in-plant robots' states, commands and telemetry of a tick as one
/// batch each (none when empty) on the node's batch tap keys.
#[inline]
fn tap_batch(
    outbox: &Outbox,
    [ps, pc, pt]: &[TapKey; 3],
    node: &str,
    (states, cmds, items): (Vec<StateMsg>, Vec<CmdMsg>, Vec<TelemetryMsg>),
) {
    let node = node.to_string();
    let queue = |to: &TapKey, kind, bytes| {
        outbox.send(Item {
            to: to.clone(),
            kind,
            bytes,
        })
    };
    if !states.is_empty() {
        let m = StateBatchMsg {
            node: node.clone(),
            states,
        };
        queue(ps, Kind::State, m.encode());
    }
    if !cmds.is_empty() {
        let m = CmdBatchMsg {
            node: node.clone(),
            cmds,
        };
        queue(pc, Kind::Cmd, m.encode());
    }
    if !items.is_empty() {
        let m = TelemetryBatchMsg { node, items };
        queue(pt, Kind::Telemetry, m.encode());
    }
}
