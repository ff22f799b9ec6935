//! The tick thread: steps every hosted robot, once per control period.
//!
//! * lockstep: publish state k of every robot, wait until each robot's command k arrived
//!   (re-publishing the states still unanswered every 50 ms), integrate, k += 1.
//! * realtime: at wall time t0 + k·dt, integrate [t_{k−1}, t_k] with command k−1 if it
//!   arrived in time, else hold the last applied input and count a deadline miss; then
//!   publish state k. Without misses this is exactly the lockstep trajectory.
//!
//! A command is on time only if it is there by the wall instant t0 + (k+1)·dt at which it
//! is needed, however late the tick thread itself wakes (libfranka's rule): a command that
//! came in the slot after that instant is a miss even if the thread, waking late, finds it.
//! Late commands keep their round trips (`StateMsg::late_rtt_ns`), and each state carries
//! how late its tick woke (`tick_late_ns`).
//!
//! A robot whose law runs here (`controller = "in-plant"`) is answered on this thread right
//! after its state k is built; its command k is on time if it was ready by t0 + (k+1)·dt.
//! Its state, command and telemetry leave through the [`crate::outbox`] thread.
//!
//! Both feed every robot's command watchdog ([`plant_sim::watchdog`]): after
//! `run.watchdog_ticks` ticks without a command the robot is stepped with its safe-stop
//! input (brake or zero velocity) until a newer command arrives; both changes are events.
//! In lockstep a robot's command is waited for `run.lockstep_timeout` wall seconds, then
//! only one 50 ms re-send per tick while the robot stays silent, so simulated time goes on.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use node_runtime::node::{instant_of_unix_ns, sleep_until_precise, Shutdown};
use node_runtime::trace::{self, Stage};
use plant_sim::watchdog::{SafeStop, Transition, Watchdog};
use plant_sim::Plant;
use std::sync::Arc;

use node_runtime::CountedPublisher;
use protocol::{
    CmdBatchMsg, EventMsg, Mode, RobotConfig, Severity, StateBatchMsg, StateMsg, TelemetryBatchMsg,
    WireMessage,
};
use zenoh::Wait;

use crate::events::EventSink;
use crate::inbox::Inbox;
use crate::outbox::{Item, Kind, Outbox, TapKey};

/// A robot's law running on the tick thread.
pub struct InPlant {
    pub ctl: controller::robot_loop::RobotLoop,
    /// The command answering the last state: seq, u, when it was ready, and how long
    /// state → command took (ns).
    pending: Option<(u64, Vec<f64>, Instant, u64)>,
}

impl InPlant {
    pub fn new(ctl: controller::robot_loop::RobotLoop) -> Self {
        Self { ctl, pending: None }
    }
}

/// One robot during a run.
pub struct RobotRun {
    index: usize,
    cfg: RobotConfig,
    plant: Plant,
    misses: u64,
    failed: bool,
    /// Per joint: when it left its range, while it is outside.
    left_at: Vec<Option<(f64, f64)>>,
    watchdog: Watchdog,
    safe: SafeStop,
    /// Run time the current safe stop began.
    stopped_at: Option<f64>,
    /// The robot's law, when it runs in this process.
    in_plant: Option<InPlant>,
}

impl RobotRun {
    pub fn new(index: usize, cfg: RobotConfig, plant: Plant, in_plant: Option<InPlant>) -> Self {
        let n = cfg.dof();
        let safe = match plant.model() {
            plant_sim::PlantModel::Velocity(_) => SafeStop::ZeroVelocity,
            plant_sim::PlantModel::El(_) => {
                SafeStop::Brake(cfg.brake.clone().unwrap_or_else(|| {
                    SafeStop::default_gains(plant.model().input_limit(), &cfg.v_bar)
                }))
            }
        };
        Self {
            index,
            watchdog: Watchdog::new(cfg.run.watchdog_ticks),
            safe,
            stopped_at: None,
            in_plant,
            cfg,
            plant,
            misses: 0,
            failed: false,
            left_at: vec![None; n],
        }
    }

    /// One tick of the watchdog (`cmd` = the command for this tick, if it came); returns the
    /// input to apply: the command, the held last one while the watchdog counts, or the safe
    /// stop's. Publishes the safe-stop events.
    fn input(
        &mut self,
        cmd: Option<(u64, &[f64])>,
        held: &mut Vec<f64>,
        events: &EventSink,
    ) -> Vec<f64> {
        if let Some((_, u)) = cmd {
            held.clear();
            held.extend_from_slice(u);
        }
        let t = self.plant.t();
        let ev = match self.watchdog.tick(cmd.map(|c| c.0)) {
            Transition::None => None,
            Transition::Stopped { silent_ticks } => {
                self.stopped_at = Some(t);
                let how = match self.safe {
                    SafeStop::Brake(_) => "zero torque plus damping brake",
                    SafeStop::ZeroVelocity => "zero velocity",
                };
                tracing::warn!(robot = %self.cfg.id, t, silent_ticks, "safe stop: no command");
                Some(EventMsg {
                    kind: protocol::SAFE_STOP_EVENT.into(),
                    robot: Some(self.cfg.id.clone()),
                    axis: None,
                    severity: Severity::Error,
                    t_start: t,
                    t_end: None,
                    value: Some(silent_ticks as f64),
                    message: format!("no command for {silent_ticks} ticks: safe stop ({how})"),
                })
            }
            Transition::Resumed { seq, stopped_ticks } => {
                let t0 = self.stopped_at.take().unwrap_or(t);
                tracing::info!(robot = %self.cfg.id, t, seq, stopped_ticks, "commands resumed");
                Some(EventMsg {
                    kind: protocol::SAFE_STOP_EVENT.into(),
                    robot: Some(self.cfg.id.clone()),
                    axis: None,
                    severity: Severity::Error,
                    t_start: t0,
                    t_end: Some(t),
                    value: Some(stopped_ticks as f64),
                    message: format!(
                        "commands resumed at seq {seq} after {stopped_ticks} ticks in safe stop"
                    ),
                })
            }
        };
        if let Some(ev) = ev {
            events.send(ev);
        }
        if self.watchdog.is_stopped() {
            self.plant.safe_stop_input(&self.safe)
        } else {
            held.clone()
        }
    }

    fn state(&self, run_id: u64, seq: u64, r: &TickReport) -> StateMsg {
        StateMsg {
            robot: self.cfg.id.clone(),
            run_id,
            seq,
            t: self.plant.t(),
            x: self.plant.x().as_slice().to_vec(),
            v: self.plant.v().as_slice().to_vec(),
            d: self.plant.disturbance_now().to_vec(),
            u_applied: self.plant.actuator().applied().to_vec(),
            deadline_misses: self.misses,
            clamps: self.plant.actuator().clamp_count(),
            rtt_ns: r.rtt_ns[self.index],
            late_rtt_ns: r.late_rtt_ns[self.index],
            tick_late_ns: r.tick_late_ns,
        }
    }

    fn step(&mut self, u: &[f64], events: &EventSink) {
        if let Err(e) = self.plant.step(u) {
            tracing::error!(robot = %self.cfg.id, "plant failed: {e}; robot stopped");
            self.failed = true;
            return;
        }
        let t = self.plant.t();
        for c in self.plant.range_changes() {
            let ev = if c.left {
                self.left_at[c.joint] = Some((t, c.limit));
                tracing::warn!(robot = %self.cfg.id, joint = c.joint, q = c.q, limit = c.limit, t, "joint left its range");
                EventMsg {
                    kind: protocol::JOINT_RANGE_EVENT.into(),
                    robot: Some(self.cfg.id.clone()),
                    axis: Some(c.joint),
                    severity: Severity::Error,
                    t_start: t,
                    t_end: None,
                    value: Some(c.q),
                    message: format!(
                        "joint {} left its range at q = {:.4} rad (limit {:.4}); not clipped",
                        c.joint, c.q, c.limit
                    ),
                }
            } else {
                let (t0, limit) = self.left_at[c.joint].take().unwrap_or((t, c.limit));
                EventMsg {
                    kind: protocol::JOINT_RANGE_EVENT.into(),
                    robot: Some(self.cfg.id.clone()),
                    axis: Some(c.joint),
                    severity: Severity::Error,
                    t_start: t0,
                    t_end: Some(t),
                    value: Some(limit),
                    message: format!(
                        "joint {} back in range at t = {t:.3} s after {:.3} s outside (limit {limit:.4})",
                        c.joint,
                        t - t0
                    ),
                }
            };
            events.send(ev);
        }
    }
}

/// What each state of a tick reports about the loop (indexed like the robots).
struct TickReport {
    rtt_ns: Vec<u64>,
    late_rtt_ns: Vec<u64>,
    tick_late_ns: u64,
}

impl TickReport {
    fn new(n: usize) -> Self {
        Self {
            rtt_ns: vec![0; n],
            late_rtt_ns: vec![0; n],
            tick_late_ns: 0,
        }
    }
}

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
/// answers the in-plant ones at once. The run's last states go through `reliable`
/// (`CongestionControl::Block`) when given: a realtime loop's publishers drop under
/// congestion, but the coordinator waits for every robot's last tick.
#[allow(clippy::too_many_arguments)]
fn publish(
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
    let send = |lp: &LoopPub, bytes: Vec<u8>| -> zenoh::Result<()> {
        let p = &lp.publisher;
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
    };
    let live = |r: &RobotRun| !r.failed && only.is_none_or(|o| o.contains(&r.index));
    {
        let mut slots = inbox.slots.lock().unwrap_or_else(|e| e.into_inner());
        let now = Instant::now();
        for r in robots.iter().filter(|r| live(r) && r.in_plant.is_none()) {
            let s = &mut slots[r.index];
            s.sent = Some((seq, now));
            s.history[(seq % crate::inbox::HISTORY) as usize] = Some((seq, now));
            s.rtt_ns = None;
        }
    }
    let separate = robots.iter().filter(|r| live(r) && r.in_plant.is_none());
    match &out.loop_out {
        LoopOut::PerRobot(pubs) => {
            for r in separate {
                let Some(p) = pubs.get(r.index).and_then(Option::as_ref) else {
                    continue;
                };
                trace::mark(r.index, seq, Stage::StateBuilt);
                if let Err(e) = send(p, r.state(run_id, seq, report).encode()) {
                    tracing::warn!(robot = %r.cfg.id, "publishing state: {e}");
                }
                trace::mark(r.index, seq, Stage::StatePut);
            }
        }
        LoopOut::Batch(publisher) => {
            let built = trace::enabled().then(trace::mono_ns);
            let in_batch: Vec<&RobotRun> = separate.collect();
            let states: Vec<StateMsg> = in_batch
                .iter()
                .map(|r| r.state(run_id, seq, report))
                .collect();
            if !states.is_empty() {
                let batch = StateBatchMsg {
                    node: out.node.clone(),
                    states,
                };
                if let Err(e) = send(publisher, batch.encode()) {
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
        }
    }
    if let Some(keys) = &out.in_plant {
        answer_in_plant(
            &out.tap, keys, &out.node, robots, &live, run_id, seq, report, events,
        );
    }
}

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
        let built = Instant::now();
        trace::mark(r.index, seq, Stage::StateBuilt);
        let state = r.state(run_id, seq, report);
        let Some(ip) = r.in_plant.as_mut() else {
            continue;
        };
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
        match pubs {
            InPlantTap::PerRobot(per) => {
                let Some([ps, pc, pt]) = per.get(r.index).and_then(Option::as_ref) else {
                    continue;
                };
                let item = |to: &TapKey, kind, bytes| Item {
                    to: to.clone(),
                    kind,
                    bytes,
                };
                outbox.send(item(ps, Kind::State, state.encode()));
                if let Some(c) = a_cmd {
                    outbox.send(item(pc, Kind::Cmd, c.encode()));
                }
                if let Some(t) = a_tel {
                    outbox.send(item(pt, Kind::Telemetry, t.encode()));
                }
            }
            InPlantTap::Batch(_) => {
                batch.0.push(state);
                batch.1.extend(a_cmd);
                batch.2.extend(a_tel);
            }
        }
    }
    if let InPlantTap::Batch([ps, pc, pt]) = pubs {
        let (states, cmds, items) = batch;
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
}

/// Steps every live robot with its command for the tick just ended (`None`: missed).
fn step_all(
    robots: &mut [RobotRun],
    cmds: Vec<Option<(u64, Vec<f64>)>>,
    held: &mut [Vec<f64>],
    events: &EventSink,
) {
    for (r, cmd) in robots.iter_mut().zip(cmds) {
        if r.failed {
            continue;
        }
        if cmd.is_none() {
            r.misses += 1;
        }
        let u = r.input(
            cmd.as_ref().map(|(s, u)| (*s, u.as_slice())),
            &mut held[r.index],
            events,
        );
        r.step(&u, events);
    }
}

/// The in-plant command for tick `seq`, if it was ready by `due` (`None`: no deadline),
/// and its state → command time (ns), which is reported whether on time or not.
fn take_pending(
    r: &mut RobotRun,
    seq: u64,
    due: Option<Instant>,
) -> (Option<(u64, Vec<f64>)>, u64) {
    let Some((s, u, ready, rtt)) = r.in_plant.as_mut().and_then(|ip| ip.pending.take()) else {
        return (None, 0);
    };
    let on_time = s == seq && due.is_none_or(|d| ready <= d);
    (on_time.then_some((s, u)), rtt)
}

/// Everything a run's tick loop needs.
pub struct TickCtx<'a> {
    pub run_id: u64,
    pub inbox: &'a Inbox,
    pub out: &'a Out,
    pub events: &'a EventSink,
    pub session: &'a zenoh::Session,
    pub shutdown: &'a Shutdown,
    pub stop: &'a AtomicBool,
}

impl TickCtx<'_> {
    fn halted(&self) -> bool {
        self.shutdown.is_triggered() || self.stop.load(Ordering::SeqCst)
    }

    /// [`publish`] with this run's inbox, outputs and events.
    fn publish(
        &self,
        robots: &mut [RobotRun],
        only: Option<&[usize]>,
        seq: u64,
        report: &TickReport,
        reliable: Option<&zenoh::Session>,
    ) {
        let (inbox, out, events) = (self.inbox, self.out, self.events);
        publish(
            inbox,
            out,
            robots,
            only,
            self.run_id,
            seq,
            report,
            events,
            reliable,
        );
    }
}

pub fn run_ticks(cx: &TickCtx<'_>, mode: Mode, t0_unix_ns: u64, ticks: u64, robots: Vec<RobotRun>) {
    match mode {
        Mode::Lockstep => lockstep(cx, ticks, robots),
        Mode::Realtime => realtime(cx, t0_unix_ns, ticks, robots),
    }
}

fn lockstep(cx: &TickCtx<'_>, ticks: u64, mut robots: Vec<RobotRun>) {
    let mut report = TickReport::new(robots.len());
    let mut held: Vec<Vec<f64>> = robots.iter().map(|r| vec![0.0; r.cfg.dof()]).collect();
    for k in 0..=ticks {
        let last = (k == ticks).then_some(cx.session);
        cx.publish(&mut robots, None, k, &report, last);
        if k == ticks {
            break;
        }
        // wait for every live separate robot's command k: up to lockstep_timeout for a
        // robot that answered its last tick, one re-send for one that stays silent
        let started = Instant::now();
        let patience = |r: &RobotRun| {
            if r.watchdog.silent_ticks() > 0 {
                Duration::from_millis(50)
            } else {
                Duration::from_secs_f64(r.cfg.run.lockstep_timeout)
            }
        };
        let mut last_send = Instant::now();
        let mut slots = cx.inbox.slots.lock().unwrap_or_else(|e| e.into_inner());
        loop {
            if cx.halted() {
                return;
            }
            let missing: Vec<usize> = robots
                .iter()
                .filter(|r| {
                    !r.failed
                        && r.in_plant.is_none()
                        && slots[r.index].cmd.as_ref().map(|c| c.seq) != Some(k)
                        && started.elapsed() < patience(r)
                })
                .map(|r| r.index)
                .collect();
            if missing.is_empty() {
                break;
            }
            if last_send.elapsed() > Duration::from_millis(50) {
                drop(slots);
                cx.publish(&mut robots, Some(missing.as_slice()), k, &report, None);
                last_send = Instant::now();
                slots = cx.inbox.slots.lock().unwrap_or_else(|e| e.into_inner());
                continue;
            }
            slots = cx
                .inbox
                .cv
                .wait_timeout(slots, Duration::from_millis(10))
                .unwrap_or_else(|e| e.into_inner())
                .0;
        }
        let mut cmds = Vec::with_capacity(robots.len());
        for r in robots.iter_mut() {
            let s = &slots[r.index];
            if r.in_plant.is_some() {
                let (cmd, rtt) = take_pending(r, k, None);
                report.rtt_ns[r.index] = rtt;
                cmds.push(cmd);
                continue;
            }
            report.rtt_ns[r.index] = s.rtt_ns.unwrap_or(0);
            cmds.push(
                s.cmd
                    .as_ref()
                    .filter(|c| c.seq == k)
                    .map(|c| (c.seq, c.u.clone())),
            );
        }
        drop(slots);
        step_all(&mut robots, cmds, &mut held, cx.events);
    }
}

fn realtime(cx: &TickCtx<'_>, t0_unix_ns: u64, ticks: u64, mut robots: Vec<RobotRun>) {
    let t0 = instant_of_unix_ns(t0_unix_ns);
    let dt = robots.first().map(|r| r.cfg.run.dt).unwrap_or(1e-3);
    let mut held: Vec<Vec<f64>> = robots.iter().map(|r| vec![0.0; r.cfg.dof()]).collect();
    let mut report = TickReport::new(robots.len());
    for k in 0..=ticks {
        let due = t0 + Duration::from_secs_f64(k as f64 * dt);
        sleep_until_precise(due);
        let woke_ns = trace::enabled().then(trace::mono_ns);
        report.tick_late_ns = Instant::now().saturating_duration_since(due).as_nanos() as u64;
        if cx.halted() {
            return;
        }
        if k > 0 {
            let cmds = commands_due(cx.inbox, &mut robots, &mut report, k - 1, due);
            if let Some(woke) = woke_ns {
                for (r, c) in robots.iter().zip(&cmds) {
                    if c.is_some() {
                        trace::mark_ns(r.index, k - 1, Stage::Applied, woke);
                    }
                }
            }
            step_all(&mut robots, cmds, &mut held, cx.events);
        }
        let last = (k == ticks).then_some(cx.session);
        cx.publish(&mut robots, None, k, &report, last);
    }
}

/// Realtime: each robot's command for tick `seq` if it was there by `due` (= t0 + (seq+1)·dt),
/// and the round trips to report with the next states (late ones included).
fn commands_due(
    inbox: &Inbox,
    robots: &mut [RobotRun],
    report: &mut TickReport,
    seq: u64,
    due: Instant,
) -> Vec<Option<(u64, Vec<f64>)>> {
    let mut slots = inbox.slots.lock().unwrap_or_else(|e| e.into_inner());
    let mut cmds = Vec::with_capacity(robots.len());
    for r in robots.iter_mut() {
        if r.in_plant.is_some() {
            let (cmd, rtt) = take_pending(r, seq, Some(due));
            report.rtt_ns[r.index] = rtt;
            cmds.push(cmd);
            continue;
        }
        let s = &mut slots[r.index];
        report.rtt_ns[r.index] = s.rtt_ns.unwrap_or(0);
        report.late_rtt_ns[r.index] = s.late_rtt_ns.take().unwrap_or(0);
        cmds.push(
            s.cmd
                .as_ref()
                .filter(|c| c.seq == seq && s.arrived.is_some_and(|a| a <= due))
                .map(|c| (c.seq, c.u.clone())),
        );
    }
    cmds
}
