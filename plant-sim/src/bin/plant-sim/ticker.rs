//! The tick thread: steps every hosted robot, once per control period.
//!
//! * lockstep: publish state k of every robot, wait until each robot's command k arrived
//!   (re-publishing the states still unanswered every 50 ms), integrate, k += 1.
//! * realtime: at wall time t0 + k·dt, integrate [t_{k−1}, t_k] with command k−1 if it
//!   arrived in time, else hold the last applied input and count a deadline miss; then
//!   publish state k. Without misses this is exactly the lockstep trajectory.
//!
//! Both feed every robot's command watchdog ([`plant_sim::watchdog`]): after
//! `run.watchdog_ticks` ticks without a command the robot is stepped with its safe-stop
//! input (brake or zero velocity) until a newer command arrives; both changes are events.
//! In lockstep a robot's command is waited for `run.lockstep_timeout` wall seconds, then
//! only one 50 ms re-send per tick while the robot stays silent, so simulated time goes on.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use plant_sim::watchdog::{SafeStop, Transition, Watchdog};
use plant_sim::Plant;
use protocol::node::{instant_of_unix_ns, sleep_until_precise, Shutdown};
use std::sync::Arc;

use protocol::{EventMsg, Mode, RobotConfig, Severity, StateBatchMsg, StateMsg, WireMessage};
use zenoh::pubsub::Publisher;
use zenoh::Wait;

use crate::events::EventSink;
use crate::node::Inbox;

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
}

impl RobotRun {
    pub fn new(index: usize, cfg: RobotConfig, plant: Plant) -> Self {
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

    fn state(&self, run_id: u64, seq: u64, rtt_ns: u64) -> StateMsg {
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
            rtt_ns,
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

/// Where states go: one publisher per robot, or one batch publisher for the node.
pub enum Out {
    /// `ppc/<fleet>/robot/<id>/state` per robot (indexed like the robots).
    PerRobot(Arc<Vec<Publisher<'static>>>),
    /// `ppc/<fleet>/batch/<node>/state`.
    Batch {
        /// This plant node's id.
        node: String,
        /// The batch publisher.
        publisher: Arc<Publisher<'static>>,
    },
}

/// Publishes the states of `robots` at tick `seq` (and stamps their send time). The run's
/// last states go through `reliable` (`CongestionControl::Block`) when given: a realtime
/// loop's publishers drop under congestion, but the coordinator waits for every robot's last
/// tick.
fn publish<'a>(
    inbox: &Inbox,
    out: &Out,
    robots: impl Iterator<Item = &'a RobotRun>,
    run_id: u64,
    seq: u64,
    rtts: &[u64],
    reliable: Option<&zenoh::Session>,
) {
    let send = |p: &Publisher<'static>, bytes: Vec<u8>| match reliable {
        Some(s) => s
            .put(p.key_expr().clone(), bytes)
            .encoding(p.encoding().clone())
            .congestion_control(zenoh::qos::CongestionControl::Block)
            .priority(zenoh::qos::Priority::RealTime)
            .express(true)
            .wait(),
        None => p.put(bytes).wait(),
    };
    let robots: Vec<&RobotRun> = robots.collect();
    {
        let mut slots = inbox.slots.lock().unwrap_or_else(|e| e.into_inner());
        let now = Instant::now();
        for r in &robots {
            slots[r.index].sent = Some((seq, now));
            slots[r.index].rtt_ns = None;
        }
    }
    match out {
        Out::PerRobot(pubs) => {
            for r in robots {
                if let Err(e) = send(&pubs[r.index], r.state(run_id, seq, rtts[r.index]).encode()) {
                    tracing::warn!(robot = %r.cfg.id, "publishing state: {e}");
                }
            }
        }
        Out::Batch { node, publisher } => {
            if robots.is_empty() {
                return;
            }
            let batch = StateBatchMsg {
                node: node.clone(),
                states: robots
                    .iter()
                    .map(|r| r.state(run_id, seq, rtts[r.index]))
                    .collect(),
            };
            if let Err(e) = send(publisher, batch.encode()) {
                tracing::warn!(node = %node, "publishing the state batch: {e}");
            }
        }
    }
}

#[allow(clippy::too_many_arguments)]
pub fn run_ticks(
    run_id: u64,
    mode: Mode,
    t0_unix_ns: u64,
    ticks: u64,
    mut robots: Vec<RobotRun>,
    inbox: &Inbox,
    out: &Out,
    events: &EventSink,
    session: &zenoh::Session,
    shutdown: &Shutdown,
    stop: &AtomicBool,
) {
    let halted = || shutdown.is_triggered() || stop.load(Ordering::SeqCst);
    match mode {
        Mode::Lockstep => {
            let mut rtts = vec![0u64; robots.len()];
            let mut held: Vec<Vec<f64>> = robots.iter().map(|r| vec![0.0; r.cfg.dof()]).collect();
            for k in 0..=ticks {
                publish(
                    inbox,
                    out,
                    robots.iter().filter(|r| !r.failed),
                    run_id,
                    k,
                    &rtts,
                    (k == ticks).then_some(session),
                );
                if k == ticks {
                    break;
                }
                // wait for every live robot's command k: up to lockstep_timeout for a robot
                // that answered its last tick, one re-send for one that stays silent
                let started = Instant::now();
                let patience = |r: &RobotRun| {
                    if r.watchdog.silent_ticks() > 0 {
                        Duration::from_millis(50)
                    } else {
                        Duration::from_secs_f64(r.cfg.run.lockstep_timeout)
                    }
                };
                let mut last_send = Instant::now();
                let mut slots = inbox.slots.lock().unwrap_or_else(|e| e.into_inner());
                loop {
                    if halted() {
                        return;
                    }
                    let missing: Vec<usize> = robots
                        .iter()
                        .filter(|r| {
                            !r.failed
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
                        publish(
                            inbox,
                            out,
                            robots.iter().filter(|r| missing.contains(&r.index)),
                            run_id,
                            k,
                            &rtts,
                            None,
                        );
                        last_send = Instant::now();
                        slots = inbox.slots.lock().unwrap_or_else(|e| e.into_inner());
                        continue;
                    }
                    slots = inbox
                        .cv
                        .wait_timeout(slots, Duration::from_millis(10))
                        .unwrap_or_else(|e| e.into_inner())
                        .0;
                }
                let cmds: Vec<Option<(u64, Vec<f64>)>> = robots
                    .iter()
                    .map(|r| {
                        slots[r.index]
                            .cmd
                            .as_ref()
                            .filter(|c| c.seq == k)
                            .map(|c| (c.seq, c.u.clone()))
                    })
                    .collect();
                for r in &robots {
                    rtts[r.index] = slots[r.index].rtt_ns.unwrap_or(0);
                }
                drop(slots);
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
        }
        Mode::Realtime => {
            let t0 = instant_of_unix_ns(t0_unix_ns);
            let dt = robots.first().map(|r| r.cfg.run.dt).unwrap_or(1e-3);
            let mut held: Vec<Vec<f64>> = robots.iter().map(|r| vec![0.0; r.cfg.dof()]).collect();
            let mut rtts = vec![0u64; robots.len()];
            for k in 0..=ticks {
                sleep_until_precise(t0 + Duration::from_secs_f64(k as f64 * dt));
                if halted() {
                    return;
                }
                if k > 0 {
                    let cmds: Vec<Option<(u64, Vec<f64>)>> = {
                        let slots = inbox.slots.lock().unwrap_or_else(|e| e.into_inner());
                        robots
                            .iter()
                            .map(|r| {
                                let s = &slots[r.index];
                                rtts[r.index] = 0;
                                s.cmd.as_ref().filter(|c| c.seq == k - 1).map(|c| {
                                    rtts[r.index] = s.rtt_ns.unwrap_or(0);
                                    (c.seq, c.u.clone())
                                })
                            })
                            .collect()
                    };
                    for (r, cmd) in robots.iter_mut().zip(cmds) {
                        if cmd.is_none() {
                            r.misses += 1;
                        }
                        if r.failed {
                            continue;
                        }
                        let u = r.input(
                            cmd.as_ref().map(|(s, u)| (*s, u.as_slice())),
                            &mut held[r.index],
                            events,
                        );
                        r.step(&u, events);
                    }
                }
                publish(
                    inbox,
                    out,
                    robots.iter().filter(|r| !r.failed),
                    run_id,
                    k,
                    &rtts,
                    (k == ticks).then_some(session),
                );
            }
        }
    }
}
