//! One hosted robot during a run ([`RobotRun`]): its plant, its command watchdog and safe
//! stop, its joint-range watch, and its law when it runs on the tick thread ([`InPlant`]);
//! the events these raise; and what each tick's states report about the loop
//! ([`TickReport`]).

use std::time::Instant;

use plant_sim::watchdog::{SafeStop, Transition, Watchdog};
use plant_sim::Plant;
use protocol::{EventMsg, RobotConfig, Severity, StateMsg};

use crate::events::EventSink;

/// A robot's law running on the tick thread.
pub struct InPlant {
    pub ctl: controller::robot_loop::RobotLoop,
    /// The command answering the last state: seq, u, when it was ready, and how long
    /// state → command took (ns).
    pub(crate) pending: Option<(u64, Vec<f64>, Instant, u64)>,
}

impl InPlant {
    pub fn new(ctl: controller::robot_loop::RobotLoop) -> Self {
        Self { ctl, pending: None }
    }
}

/// One robot during a run.
pub struct RobotRun {
    pub(crate) index: usize,
    pub(crate) cfg: RobotConfig,
    plant: Plant,
    pub(crate) misses: u64,
    pub(crate) failed: bool,
    /// Per joint: when it left its range, while it is outside.
    left_at: Vec<Option<(f64, f64)>>,
    pub(crate) watchdog: Watchdog,
    safe: SafeStop,
    /// Run time the current safe stop began.
    stopped_at: Option<f64>,
    /// The robot's law, when it runs in this process.
    pub(crate) in_plant: Option<InPlant>,
}

impl RobotRun {
    pub fn new(index: usize, cfg: RobotConfig, plant: Plant, in_plant: Option<InPlant>) -> Self {
        let n = cfg.dof();
        let safe = SafeStop::for_robot(&cfg, plant.model());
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
    pub(crate) fn input(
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
            Transition::Stopped { silent_ticks } => Some(self.stopped(t, silent_ticks)),
            Transition::Resumed { seq, stopped_ticks } => Some(self.resumed(t, seq, stopped_ticks)),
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

    /// The watchdog stopped the robot at run time `t`, after `silent_ticks` without a
    /// command: its safe-stop event.
    fn stopped(&mut self, t: f64, silent_ticks: u64) -> EventMsg {
        self.stopped_at = Some(t);
        let how = match self.safe {
            SafeStop::Brake(_) => "zero torque plus damping brake",
            SafeStop::ZeroVelocity => "zero velocity",
        };
        tracing::warn!(robot = %self.cfg.id, t, silent_ticks, "safe stop: no command");
        EventMsg {
            kind: protocol::SAFE_STOP_EVENT.into(),
            robot: Some(self.cfg.id.clone()),
            axis: None,
            severity: Severity::Error,
            t_start: t,
            t_end: None,
            value: Some(silent_ticks as f64),
            message: format!("no command for {silent_ticks} ticks: safe stop ({how})"),
        }
    }

    /// Commands resumed at run time `t` (seq `seq`) after `stopped_ticks` in safe stop: the
    /// safe stop's event, closed.
    fn resumed(&mut self, t: f64, seq: u64, stopped_ticks: u64) -> EventMsg {
        let t0 = self.stopped_at.take().unwrap_or(t);
        tracing::info!(robot = %self.cfg.id, t, seq, stopped_ticks, "commands resumed");
        EventMsg {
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
        }
    }

    pub(crate) fn state(&self, run_id: u64, seq: u64, r: &TickReport) -> StateMsg {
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

    pub(crate) fn step(&mut self, u: &[f64], events: &EventSink) {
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
pub(crate) struct TickReport {
    pub(crate) rtt_ns: Vec<u64>,
    pub(crate) late_rtt_ns: Vec<u64>,
    pub(crate) tick_late_ns: u64,
}

impl TickReport {
    pub(crate) fn new(n: usize) -> Self {
        Self {
            rtt_ns: vec![0; n],
            late_rtt_ns: vec![0; n],
            tick_late_ns: 0,
        }
    }
}
