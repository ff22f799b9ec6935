//! [`RobotTracker`]: one robot's statistics, accumulated state by state through a shadow
//! copy of its law, with the runtime monitors.

use controller::reference::Trajectory;
use controller::{Law, LawOutput, Measurement};
use protocol::{CmdMsg, EventMsg, Mode, RobotConfig, StateMsg, TelemetryMsg};

use super::{RobotStats, DEADLINE_HOLD_TICKS, MAX_SERIES};
use crate::monitor::{kinds, EdgeMonitor};

/// Accumulates one robot's statistics.
#[derive(Debug)]
pub struct RobotTracker {
    cfg: RobotConfig,
    law: Law,
    reference: Option<Box<dyn Trajectory>>,
    x_ref: Vec<f64>,
    v_ref: Vec<f64>,
    u_bar: Vec<f64>,
    sum_sq: Vec<f64>,
    rtts: crate::histogram::LatencyHistogram,
    tick_late: crate::histogram::LatencyHistogram,
    /// Keep every `series_stride`-th tick in the plot series (doubles when it is full).
    series_stride: u64,
    saturated: u64,
    a_r: Vec<f64>,
    d_bar: Vec<f64>,
    prev_v_r: Option<(u64, f64, Vec<f64>)>,
    prev_misses: u64,
    /// Tick of the last deadline miss seen.
    last_miss_seq: Option<u64>,
    last_received_ns: Option<u64>,
    last_t: f64,
    /// The sampled-data condition's gains per stage (`None`: baselines).
    sampled: Option<SampledGains>,
    /// The edge-triggered monitors.
    pub monitor: EdgeMonitor,
    /// Time series kept for plots (when enabled with [`RobotTracker::keep_series`]).
    series: Option<crate::series::RobotSeries>,
    cmd_u: std::collections::BTreeMap<u64, Vec<f64>>,
    seqs: Vec<u64>,
    /// The ticks whose command was already counted.
    cmd_seqs: crate::seq_window::SeqWindow,
    /// q_x, and q_v of a law with a velocity stage (the time to the q-level).
    q: (Vec<f64>, Option<Vec<f64>>),
    /// The statistics so far.
    pub stats: RobotStats,
}

impl RobotTracker {
    /// A tracker for `cfg` (which the fleet validated, so building cannot fail).
    pub fn new(cfg: &RobotConfig) -> Option<Self> {
        let law = controller::build::law_for(cfg).ok()?;
        let reference = controller::reference::reference_for(cfg).ok()?;
        let n = cfg.dof();
        let a_r = match (&cfg.bounds.a_r, &law) {
            (Some(a), _) => a.clone(),
            (None, Law::TwoStage(l)) => l
                .v_bar()
                .iter()
                .map(|v| v * l.transform().sup_dpsi())
                .collect(),
            // no ā_r assumption to monitor (single-stage law, baselines)
            (None, _) => vec![f64::INFINITY; n],
        };
        let q = super::q_level::widths(cfg);
        Some(Self {
            a_r,
            d_bar: cfg.bounds.d_bar.clone(),
            prev_v_r: None,
            prev_misses: 0,
            last_miss_seq: None,
            last_received_ns: None,
            last_t: 0.0,
            monitor: EdgeMonitor::new(&cfg.id),
            sampled: SampledGains::of(cfg),
            series: None,
            cmd_u: Default::default(),
            seqs: Vec::new(),
            cmd_seqs: Default::default(),
            u_bar: law.u_bar().to_vec(),
            law,
            reference,
            x_ref: cfg.x0.clone().unwrap_or_else(|| vec![0.0; n]),
            v_ref: vec![0.0; n],
            sum_sq: vec![0.0; n],
            rtts: Default::default(),
            tick_late: Default::default(),
            series_stride: 1,
            saturated: 0,
            stats: RobotStats {
                robot: cfg.id.clone(),
                ticks_seen: 0,
                first_seq: None,
                last_seq: None,
                rms_e_x: vec![0.0; n],
                worst_ex_ratio: 0.0,
                worst_ev_ratio: 0.0,
                worst_u_ratio: 0.0,
                ticks_outside_x: 0,
                ticks_outside_v: 0,
                time_outside_x: 0.0,
                time_outside_v: 0.0,
                saturation_share: 0.0,
                deadline_misses: 0,
                clamps: 0,
                rtt_p50_us: None,
                rtt_p99_us: None,
                rtt_max_us: None,
                late_cmds: 0,
                tick_late_p99_us: None,
                tick_late_max_us: None,
                controller: cfg.controller,
                cmds_seen: 0,
                last_cmd_seq: None,
                telemetry_seen: 0,
                events: Default::default(),
                q_level_x: Default::default(),
                q_level_v: q.1.as_ref().map(|_| Default::default()),
            },
            q,
            cfg: cfg.clone(),
        })
    }

    /// Halves the plot series (keeps the ticks that are multiples of twice the stride), so
    /// memory stays bounded however long the run.
    fn thin_series(&mut self) {
        self.series_stride *= 2;
        let stride = self.series_stride;
        let keep: Vec<bool> = self.seqs.iter().map(|k| k.is_multiple_of(stride)).collect();
        fn retain<T>(v: &mut Vec<T>, keep: &[bool]) {
            let mut i = 0;
            v.retain(|_| {
                i += 1;
                keep.get(i - 1).copied().unwrap_or(false)
            });
        }
        if let Some(ser) = self.series.as_mut() {
            retain(&mut ser.t, &keep);
            retain(&mut ser.e_x, &keep);
            retain(&mut ser.rho_x, &keep);
            retain(&mut ser.e_v, &keep);
            retain(&mut ser.rho_v, &keep);
            retain(&mut ser.task, &keep);
            retain(&mut ser.task_ref, &keep);
            retain(&mut ser.d, &keep);
        }
        retain(&mut self.seqs, &keep);
        self.cmd_u.retain(|k, _| k.is_multiple_of(stride));
    }

    /// Keeps the time series for plots from now on.
    pub fn keep_series(&mut self) {
        self.series = Some(crate::series::RobotSeries {
            robot: self.cfg.id.clone(),
            kind: format!("{:?}", self.cfg.kind).to_lowercase(),
            u_bar: self.u_bar.clone(),
            d_bar: self.d_bar.clone(),
            ..Default::default()
        });
    }

    /// The kept time series (commands aligned to the states' ticks), with the monitor
    /// intervals closed so far.
    pub fn series(&self) -> Option<crate::series::RobotSeries> {
        let mut s = self.series.clone()?;
        let n = self.u_bar.len();
        s.u = self
            .seqs
            .iter()
            .map(|k| {
                self.cmd_u
                    .get(k)
                    .cloned()
                    .unwrap_or_else(|| vec![f64::NAN; n])
            })
            .collect();
        s.events = self
            .monitor
            .closed()
            .iter()
            .map(|i| (i.t_start, i.t_end, i.kind.to_string()))
            .collect();
        Some(s)
    }

    /// Share of the commands so far with some axis at its bound.
    pub fn saturation_now(&self) -> f64 {
        self.saturated as f64 / self.stats.cmds_seen.max(1) as f64
    }

    /// The round trips seen so far.
    pub fn rtts(&self) -> &crate::histogram::LatencyHistogram {
        &self.rtts
    }

    /// The robot's config.
    pub fn config(&self) -> &RobotConfig {
        &self.cfg
    }

    /// Accounts a state received at Unix time `received_ns`; returns the monitor events it
    /// opened or closed.
    pub fn on_state(&mut self, s: &StateMsg, received_ns: u64) -> Vec<EventMsg> {
        let mut events = Vec::new();
        if self.stats.last_seq.is_some_and(|l| s.seq <= l) {
            return events; // a lockstep re-send or reordering: count each tick once
        }
        self.end_stale(s, received_ns, &mut events);
        self.count_tick(s);
        let out = self
            .law
            .step(s.t, &Measurement { x: &s.x, v: &s.v }, &self.x_ref);
        account_errors(&mut self.stats, &mut self.sum_sq, out, self.cfg.run.dt);
        account_q_level(&mut self.stats, &self.q, s.t, out);
        if s.seq.is_multiple_of(self.series_stride) {
            if let Some(ser) = self.series.as_mut() {
                push_series(ser, &mut self.seqs, &self.cfg, &self.x_ref, s, out);
            }
        }
        let thin = self.seqs.len() >= MAX_SERIES;
        monitor_funnels(&mut self.monitor, out, s.t, &mut events);
        if let Some(g) = &self.sampled {
            g.monitor(&mut self.monitor, out, s.t, &mut events);
        }
        if !out.e_v.is_empty() {
            let prev = &mut self.prev_v_r;
            monitor_a_r(&mut self.monitor, prev, &self.a_r, out, s, &mut events);
        }
        self.monitor_disturbance(s, &mut events);
        self.monitor_deadline(s, &mut events);
        if !events.is_empty() {
            self.stats.events = self.monitor.counts.clone();
        }
        if thin {
            self.thin_series();
        }
        events
    }

    /// Closes an open `stale` interval: it ends when the coordinator hears again — in
    /// realtime at the run time that has passed since the last state (a state queued in a
    /// cut link and delivered late carries an old t), in lockstep at the state's own t.
    fn end_stale(&mut self, s: &StateMsg, received_ns: u64, events: &mut Vec<EventMsg>) {
        if let Some(prev) = self.last_received_ns {
            let t_end = match self.cfg.run.mode {
                Mode::Realtime => {
                    s.t.max(self.last_t + received_ns.saturating_sub(prev) as f64 * 1e-9)
                }
                Mode::Lockstep => s.t,
            };
            events.extend(self.monitor.update(kinds::STALE, None, false, 0.0, t_end));
        }
        self.last_received_ns = Some(received_ns);
        self.last_t = s.t;
    }

    /// The reference at the state's t, and the tick's counters: ticks, the plant's deadline
    /// misses and clamps, round trips, tick lateness.
    fn count_tick(&mut self, s: &StateMsg) {
        if let Some(r) = &self.reference {
            r.eval(s.t, &mut self.x_ref, &mut self.v_ref);
        }
        let st = &mut self.stats;
        st.first_seq.get_or_insert(s.seq);
        st.last_seq = Some(s.seq);
        st.ticks_seen += 1;
        st.deadline_misses = s.deadline_misses;
        st.clamps = s.clamps;
        if s.rtt_ns > 0 {
            self.rtts.record(s.rtt_ns);
        }
        if s.late_rtt_ns > 0 {
            self.rtts.record(s.late_rtt_ns);
            st.late_cmds += 1;
        }
        if self.cfg.run.mode == Mode::Realtime {
            self.tick_late.record(s.tick_late_ns.max(1));
        }
    }

    /// The `disturbance` monitor: |d_i| beyond its bound d̄_i.
    fn monitor_disturbance(&mut self, s: &StateMsg, events: &mut Vec<EventMsg>) {
        for (i, d) in s.d.iter().enumerate() {
            let bound = self.d_bar.get(i).copied().unwrap_or(0.0);
            events.extend(self.monitor.update(
                kinds::DISTURBANCE,
                Some(i),
                d.abs() > bound * (1.0 + 1e-9),
                d.abs(),
                s.t,
            ));
        }
    }

    /// The `deadline` monitor: one interval while misses keep coming, which ends
    /// `DEADLINE_HOLD_TICKS` after the last.
    fn monitor_deadline(&mut self, s: &StateMsg, events: &mut Vec<EventMsg>) {
        if s.deadline_misses > self.prev_misses {
            self.last_miss_seq = Some(s.seq);
        }
        let missed = self
            .last_miss_seq
            .is_some_and(|k| s.seq.saturating_sub(k) < DEADLINE_HOLD_TICKS);
        events.extend(self.monitor.update(
            kinds::DEADLINE,
            None,
            missed,
            (s.deadline_misses - self.prev_misses.min(s.deadline_misses)) as f64,
            s.t,
        ));
        self.prev_misses = s.deadline_misses;
    }

    /// Opens a `stale` interval when no state arrived for `stale_periods` control periods of
    /// wall time (at least 1 s in lockstep, whose ticks need not keep time) by Unix time `now_ns`.
    pub fn check_stale(&mut self, now_ns: u64) -> Option<EventMsg> {
        let last = self.last_received_ns?;
        let mut limit = self.cfg.run.stale_periods as f64 * self.cfg.run.dt;
        if self.cfg.run.mode == Mode::Lockstep {
            limit = limit.max(1.0);
        }
        let gap = now_ns.saturating_sub(last) as f64 * 1e-9;
        let ev = self
            .monitor
            .update(kinds::STALE, None, gap > limit, gap, self.last_t);
        self.stats.events = self.monitor.counts.clone();
        ev
    }

    /// Accounts a command; returns the input-bound events it opened or closed. A tick's
    /// command is counted once: the controller answers a lockstep re-send of a state with
    /// the same command again.
    pub fn on_cmd(&mut self, c: &CmdMsg) -> Vec<EventMsg> {
        let mut events = Vec::new();
        if !self.cmd_seqs.insert(c.seq) {
            return events;
        }
        self.stats.cmds_seen += 1;
        self.stats.last_cmd_seq = Some(self.stats.last_cmd_seq.map_or(c.seq, |s| s.max(c.seq)));
        if self.series.is_some() && c.seq.is_multiple_of(self.series_stride) {
            self.cmd_u.insert(c.seq, c.u.clone());
        }
        let mut sat = false;
        for (i, (u, b)) in c.u.iter().zip(&self.u_bar).enumerate() {
            let r = u.abs() / b;
            self.stats.worst_u_ratio = self.stats.worst_u_ratio.max(r);
            sat |= r >= 0.999;
            events.extend(self.monitor.update(
                kinds::INPUT_BOUND,
                Some(i),
                r > 1.0 + 1e-12 || !u.is_finite(),
                r,
                c.t,
            ));
        }
        if sat {
            self.saturated += 1;
        }
        if !events.is_empty() {
            self.stats.events = self.monitor.counts.clone();
        }
        events
    }

    /// Accounts an event a node published (a plant's joint-range event): counted once, when
    /// it opens.
    pub fn on_node_event(&mut self, e: &EventMsg) {
        if e.t_end.is_none() {
            *self.monitor.counts.entry(e.kind.clone()).or_default() += 1;
            self.stats.events = self.monitor.counts.clone();
        }
    }

    /// Accounts telemetry (a streamed reference's samples are taken from it).
    pub fn on_telemetry(&mut self, t: &TelemetryMsg) {
        self.stats.telemetry_seen += 1;
        if self.reference.is_none() && t.x_ref.len() == self.x_ref.len() {
            self.x_ref.copy_from_slice(&t.x_ref);
        }
    }

    /// Closes the open monitor intervals at the last tick seen; returns their events.
    pub fn close_monitors(&mut self) -> Vec<EventMsg> {
        let evs = self.monitor.close_all(self.last_t);
        self.stats.events = self.monitor.counts.clone();
        evs
    }

    /// Finalises derived figures (RMS, percentiles, shares) and returns the statistics.
    pub fn finish(&mut self) -> RobotStats {
        let st = &mut self.stats;
        let n = st.ticks_seen.max(1) as f64;
        st.rms_e_x = self.sum_sq.iter().map(|s| (s / n).sqrt()).collect();
        st.saturation_share = self.saturated as f64 / st.cmds_seen.max(1) as f64;
        if let Some(p) = self.rtts.percentiles() {
            st.rtt_p50_us = Some(p.p50_us);
            st.rtt_p99_us = Some(p.p99_us);
            st.rtt_max_us = Some(p.max_us);
        }
        if let Some(p) = self.tick_late.percentiles() {
            st.tick_late_p99_us = Some(p.p99_us);
            st.tick_late_max_us = Some(p.max_us);
        }
        st.clone()
    }
}

/// Task-space point of configuration `x`: forward kinematics for the SCARA, (x, y) for the
/// mobile robot.
fn task_point(plant: &protocol::PlantParams, x: &[f64]) -> [f64; 2] {
    match plant {
        protocol::PlantParams::Scara2(p) => {
            let (s1, c1) = x[0].sin_cos();
            let (s12, c12) = (x[0] + x[1]).sin_cos();
            [p.l * c1 + p.l * c12, p.l * s1 + p.l * s12]
        }
        protocol::PlantParams::Omni(_) | protocol::PlantParams::OmniDynamic(_) => [x[0], x[1]],
        // no task-space view for chains: joints 1 and 2
        protocol::PlantParams::Panda(_) | protocol::PlantParams::Urdf(_) => {
            [x[0], x.get(1).copied().unwrap_or(0.0)]
        }
    }
}

/// max_i |e_i|/ρ_i (0 for no axes).
fn worst_ratio(e: &[f64], rho: &[f64]) -> f64 {
    e.iter()
        .zip(rho)
        .map(|(e, r)| e.abs() / r)
        .fold(0.0, f64::max)
}

/// One tick's errors into the statistics: the RMS sums, the worst ratios and the time
/// outside each funnel.
fn account_errors(st: &mut RobotStats, sum_sq: &mut [f64], out: &LawOutput, dt: f64) {
    let rx = worst_ratio(out.e_x.as_slice(), out.rho_x.as_slice());
    let rv = worst_ratio(out.e_v.as_slice(), out.rho_v.as_slice());
    for (acc, e) in sum_sq.iter_mut().zip(out.e_x.iter()) {
        *acc += e * e;
    }
    st.worst_ex_ratio = st.worst_ex_ratio.max(rx);
    st.worst_ev_ratio = st.worst_ev_ratio.max(rv);
    if rx >= 1.0 {
        st.ticks_outside_x += 1;
        st.time_outside_x += dt;
    }
    if rv >= 1.0 {
        st.ticks_outside_v += 1;
        st.time_outside_v += dt;
    }
}

/// One tick's errors against the q-level of each stage.
fn account_q_level(st: &mut RobotStats, q: &(Vec<f64>, Option<Vec<f64>>), t: f64, out: &LawOutput) {
    st.q_level_x.update(t, out.e_x.as_slice(), &q.0);
    if let (Some(lv), Some(q_v)) = (st.q_level_v.as_mut(), q.1.as_ref()) {
        lv.update(t, out.e_v.as_slice(), q_v);
    }
}

/// One tick of the plot series (the tick's seq into `seqs`).
fn push_series(
    ser: &mut crate::series::RobotSeries,
    seqs: &mut Vec<u64>,
    cfg: &RobotConfig,
    x_ref: &[f64],
    s: &StateMsg,
    out: &LawOutput,
) {
    ser.t.push(s.t);
    ser.e_x.push(out.e_x.as_slice().to_vec());
    ser.rho_x.push(out.rho_x.as_slice().to_vec());
    ser.e_v.push(out.e_v.as_slice().to_vec());
    ser.rho_v.push(out.rho_v.as_slice().to_vec());
    ser.task.push(task_point(&cfg.plant, &s.x));
    ser.task_ref.push(task_point(&cfg.plant, x_ref));
    ser.d.push(match cfg.disturbance {
        protocol::Disturbance::None => Vec::new(),
        _ => s.d.clone(),
    });
    seqs.push(s.seq);
}

/// The `funnel-x` and `funnel-v` monitors: |e_i|/ρ_i ≥ 1 per axis.
fn monitor_funnels(m: &mut EdgeMonitor, out: &LawOutput, t: f64, events: &mut Vec<EventMsg>) {
    for i in 0..out.e_x.len() {
        let r = out.e_x[i].abs() / out.rho_x[i];
        events.extend(m.update(kinds::FUNNEL_X, Some(i), r >= 1.0, r, t));
    }
    for i in 0..out.e_v.len() {
        let r = out.e_v[i].abs() / out.rho_v[i];
        events.extend(m.update(kinds::FUNNEL_V, Some(i), r >= 1.0, r, t));
    }
}

/// What the `sampled-limit-x`/`-v` monitors need: g = dt·b·sup|Ψ'|/ρ(t) per axis against
/// the gain limit, with ρ(t) the law's own.
#[derive(Debug, Clone)]
struct SampledGains {
    /// dt · sup|Ψ'|.
    dt_k: f64,
    g_lim: f64,
    b_x: Vec<f64>,
    b_v: Vec<f64>,
}

impl SampledGains {
    fn of(cfg: &RobotConfig) -> Option<Self> {
        use controller::sampled::SampledStage;
        let rs = crate::sampled::robot_sampled(cfg, 0)?;
        let law = controller::build::law_for(cfg).ok()?;
        let k = match &law {
            Law::TwoStage(l) => l.transform().sup_dpsi(),
            Law::SingleStage(l) => l.transform().sup_dpsi(),
            _ => return None,
        };
        let b = |stage| {
            let axes = rs.report.axes.iter().filter(move |a| a.stage == stage);
            axes.map(|a| a.b).collect::<Vec<_>>()
        };
        Some(Self {
            dt_k: cfg.run.dt * k,
            g_lim: rs.report.gain_limit,
            b_x: b(SampledStage::X),
            b_v: b(SampledStage::V),
        })
    }

    fn monitor(&self, m: &mut EdgeMonitor, out: &LawOutput, t: f64, events: &mut Vec<EventMsg>) {
        for (kind, b, rho) in [
            (kinds::SAMPLED_X, &self.b_x, &out.rho_x),
            (kinds::SAMPLED_V, &self.b_v, &out.rho_v),
        ] {
            for (i, (b, rho)) in b.iter().zip(rho.iter()).enumerate() {
                let g = self.dt_k * b / rho;
                events.extend(m.update(kind, Some(i), g >= self.g_lim, g, t));
            }
        }
    }
}

/// The `a_r-exceeded` monitor (two-stage laws): |v̇_r| between consecutive ticks beyond ā_r.
/// `prev` keeps the previous tick's (seq, t, v_r), its buffer reused.
fn monitor_a_r(
    m: &mut EdgeMonitor,
    prev: &mut Option<(u64, f64, Vec<f64>)>,
    a_r: &[f64],
    out: &LawOutput,
    s: &StateMsg,
    events: &mut Vec<EventMsg>,
) {
    if let Some((pseq, pt, pv)) = prev.as_ref() {
        if *pseq + 1 == s.seq && s.t > *pt {
            for i in 0..pv.len() {
                let a = (out.v_r[i] - pv[i]).abs() / (s.t - pt);
                events.extend(m.update(kinds::A_R_EXCEEDED, Some(i), a > a_r[i], a, s.t));
            }
        }
    }
    match prev {
        Some((pseq, pt, pv)) => {
            (*pseq, *pt) = (s.seq, s.t);
            pv.clear();
            pv.extend_from_slice(out.v_r.as_slice());
        }
        None => *prev = Some((s.seq, s.t, out.v_r.as_slice().to_vec())),
    }
}

#[cfg(test)]
mod tests;
