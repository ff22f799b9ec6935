//! The tick thread: steps every hosted robot ([`crate::robot_run`]), once per control
//! period, publishing the states of each tick through [`crate::publish`].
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
use std::sync::MutexGuard;
use std::time::{Duration, Instant};

use node_runtime::node::{instant_of_unix_ns, sleep_until_precise, Shutdown};
use node_runtime::trace::{self, Stage};
use protocol::Mode;

use crate::events::EventSink;
use crate::inbox::{Inbox, Slot};
use crate::publish::{publish, Out};
use crate::robot_run::{RobotRun, TickReport};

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

/// Lockstep: tick k waits for every separate robot's command k, and for the tap once its
/// backlog is a quarter of its queue ([`crate::outbox::Outbox::keep_up`]): an in-plant fleet
/// has nothing else to pace it.
fn lockstep(cx: &TickCtx<'_>, ticks: u64, mut robots: Vec<RobotRun>) {
    let mut report = TickReport::new(robots.len());
    let mut held: Vec<Vec<f64>> = robots.iter().map(|r| vec![0.0; r.cfg.dof()]).collect();
    for k in 0..=ticks {
        let last = (k == ticks).then_some(cx.session);
        cx.publish(&mut robots, None, k, &report, last);
        if !cx.out.tap.keep_up() {
            tracing::warn!(
                tick = k,
                "the tap did not drain within 10 s: the recording may drop"
            );
        }
        if k == ticks {
            break;
        }
        let Some(slots) = await_commands(cx, &mut robots, k, &report) else {
            await_last_answers(cx, &robots);
            return;
        };
        let cmds = lockstep_commands(&slots, &mut robots, &mut report, k);
        drop(slots);
        step_all(&mut robots, cmds, &mut held, cx.events);
    }
}

/// Lockstep: waits for every live separate robot's command `k`: up to `lockstep_timeout`
/// for a robot that answered its last tick, one re-send for one that stays silent
/// (re-publishing the states still unanswered every 50 ms). The inbox, locked; `None` if
/// the run was halted meanwhile.
#[inline]
fn await_commands<'a>(
    cx: &TickCtx<'a>,
    robots: &mut [RobotRun],
    k: u64,
    report: &TickReport,
) -> Option<MutexGuard<'a, Vec<Slot>>> {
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
            return None;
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
            return Some(slots);
        }
        if last_send.elapsed() > Duration::from_millis(50) {
            drop(slots);
            cx.publish(robots, Some(missing.as_slice()), k, report, None);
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
}

/// Lockstep: each robot's command for tick `k` (a separate robot's from its slot, an
/// in-plant one's pending), and the round trips to report with the next states.
#[inline]
fn lockstep_commands(
    slots: &[Slot],
    robots: &mut [RobotRun],
    report: &mut TickReport,
    k: u64,
) -> Vec<Option<(u64, Vec<f64>)>> {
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
    cmds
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
            await_last_answers(cx, &robots);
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

/// How long a run stopped before its end waits for the commands answering its last states.
const LAST_ANSWER_GRACE: Duration = Duration::from_millis(500);

/// A run stopped before its end (a Stop, a shutdown): waits, at most [`LAST_ANSWER_GRACE`],
/// until every live separate robot has the command answering the last state it was sent.
/// A controller that answered that state before it saw the Stop counted the command as
/// published; taken here, it reaches the tap before the tap's final flush and the node's
/// count, so the recording holds it (it is never applied: the run is over).
fn await_last_answers(cx: &TickCtx<'_>, robots: &[RobotRun]) {
    let until = Instant::now() + LAST_ANSWER_GRACE;
    let mut slots = cx.inbox.slots.lock().unwrap_or_else(|e| e.into_inner());
    loop {
        let pending = robots.iter().any(|r| {
            let s = &slots[r.index];
            !r.failed
                && r.in_plant.is_none()
                && s.sent
                    .is_some_and(|(seq, _)| s.cmd.as_ref().map(|c| c.seq) != Some(seq))
        });
        let now = Instant::now();
        if !pending || now >= until {
            return;
        }
        slots = cx
            .inbox
            .cv
            .wait_timeout(slots, until - now)
            .unwrap_or_else(|e| e.into_inner())
            .0;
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
