//! Every recorded state of one robot checked in sequence order ([`RobotCheck`]): after a
//! small reorder buffer deduplicates (a state seen twice must be equal) and restores seq
//! order, seq strictly increases, t = seq·dt, every value is finite, each gap of missing
//! seqs is inside a window that explains it or counted outside the faults, and no command
//! is applied during a safe stop — a state k whose tick k−1 lies in a stop [t_start, t_end)
//! carries exactly the safe-stop input at state k−1
//! ([`plant_sim::watchdog::safe_stop_input`], through the actuator's clamp). A stop whose
//! close was not recorded lasts to the end of the run, or to the next gap of the robot's
//! recorded states (where the close may have been lost).

use std::collections::BTreeMap;

use plant_sim::watchdog::{safe_stop_input, SafeStop};
use plant_sim::PlantModel;
use protocol::StateMsg;
use serde::Serialize;

use super::clock::Clock;
use super::stops::Stop;

/// States held back to restore seq order (per robot).
pub const REORDER_WINDOW: usize = 256;
/// |t − seq·dt| allowed (s).
pub const T_TOLERANCE: f64 = 1e-9;
/// |u_applied − safe-stop input| allowed during a stop (the plant's is bitwise).
pub const STOP_TOLERANCE: f64 = 1e-12;
/// Violations kept per robot (all are counted).
pub const VIOLATIONS_KEPT: usize = 20;

/// A robot's safe stop as its plant applies it.
#[derive(Debug)]
pub struct StopInput {
    /// The plant model (B(x) for the brake's mapping).
    pub model: PlantModel,
    /// Brake gains or zero velocity.
    pub stop: SafeStop,
}

impl StopInput {
    /// The input applied over the period after state (x, v) in a stop: the safe-stop input
    /// through the actuator's clamp to the model's input limit.
    pub fn applied(&self, x: &[f64], v: &[f64]) -> Vec<f64> {
        let mut u = safe_stop_input(&self.model, &self.stop, x, v);
        for (u, lim) in u.iter_mut().zip(self.model.input_limit()) {
            *u = u.clamp(-lim, *lim);
        }
        u
    }
}

/// A run of missing seqs.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Gap {
    /// Robot id.
    pub robot: String,
    /// The first missing seq.
    pub from_seq: u64,
    /// Seqs missing.
    pub len: u64,
}

/// A broken rule at one state.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Violation {
    /// Robot id.
    pub robot: String,
    /// The state's seq.
    pub seq: u64,
    /// What is wrong.
    pub what: String,
}

/// One robot's consistency figures.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct RobotFigures {
    /// Robot id.
    pub robot: String,
    /// Distinct states checked.
    pub states: u64,
    /// States seen more than once (equal).
    pub duplicates: u64,
    /// The first and last seq recorded.
    pub seqs: Option<(u64, u64)>,
    /// Pairs (k−1, k) with k−1 in a safe stop, checked.
    pub stop_ticks_checked: u64,
    /// Stops with no close recorded that a gap of the recording cut short: the close may
    /// have been lost in the gap (a coordinator restart), so they are checked up to it.
    pub unclosed_cut_at_gap: u64,
    /// Gaps inside fault windows (and the seqs they miss).
    pub gaps_in_faults: u64,
    /// Seqs missing inside fault windows.
    pub missing_in_faults: u64,
    /// Gaps outside every fault window.
    pub gaps_outside: Vec<Gap>,
    /// Seqs missing outside the faults.
    pub missing_outside: u64,
    /// Violations counted.
    pub violation_count: u64,
    /// The first [`VIOLATIONS_KEPT`] violations.
    pub violations: Vec<Violation>,
}

#[derive(Debug, Clone)]
struct Held {
    s: StateMsg,
    at: u64,
}

/// Merges wall windows `[a, b]` widened by `slack_ns` on both sides.
pub fn merge_windows(mut w: Vec<(u64, u64)>, slack_ns: u64) -> Vec<(u64, u64)> {
    w.sort();
    let mut out: Vec<(u64, u64)> = Vec::new();
    for (a, b) in w {
        let (a, b) = (a.saturating_sub(slack_ns), b.saturating_add(slack_ns));
        match out.last_mut() {
            Some(l) if a <= l.1 => l.1 = l.1.max(b),
            _ => out.push((a, b)),
        }
    }
    out
}

/// Whether the wall span `[a, b]` of a gap lies inside one of `windows` (merged).
pub fn explained(span: (u64, u64), windows: &[(u64, u64)]) -> bool {
    windows.iter().any(|(a, b)| *a <= span.0 && span.1 <= *b)
}

/// Whether tick `k` lies in one of `stops` ([start, end); an unclosed stop lasts on).
pub fn in_stop(k: u64, stops: &[Stop]) -> bool {
    stops
        .iter()
        .any(|s| s.start_tick <= k && s.end_tick.is_none_or(|e| k < e))
}

/// Why `cur`'s applied input is not the safe stop's at `prev`, if it is not.
pub fn stop_violation(safe: &StopInput, prev: &StateMsg, cur: &StateMsg) -> Option<String> {
    let want = safe.applied(&prev.x, &prev.v);
    let bad = want.len() != cur.u_applied.len()
        || want
            .iter()
            .zip(&cur.u_applied)
            .any(|(w, u)| (w - u).abs().is_nan() || (w - u).abs() > STOP_TOLERANCE);
    bad.then(|| {
        format!(
            "command applied during the safe stop at tick {}: u_applied {:?}, the safe stop's {:?}",
            prev.seq, cur.u_applied, want
        )
    })
}

/// One robot's states checked in seq order.
#[derive(Debug)]
pub struct RobotCheck {
    clock: Clock,
    safe: StopInput,
    stops: Vec<Stop>,
    windows: Vec<(u64, u64)>,
    buf: BTreeMap<u64, Held>,
    prev: Option<Held>,
    /// The figures so far.
    pub figures: RobotFigures,
}

impl RobotCheck {
    /// A check of robot `robot`: its safe stop, its stops, the wall windows (merged) that
    /// explain its gaps.
    pub fn new(
        robot: &str,
        clock: Clock,
        safe: StopInput,
        stops: Vec<Stop>,
        windows: Vec<(u64, u64)>,
    ) -> Self {
        Self {
            clock,
            safe,
            stops,
            windows,
            buf: BTreeMap::new(),
            prev: None,
            figures: RobotFigures {
                robot: robot.to_string(),
                ..RobotFigures::default()
            },
        }
    }

    /// One recorded state, received at `at` (Unix ns).
    pub fn push(&mut self, s: StateMsg, at: u64) {
        if let Some(p) = self.prev.as_ref().filter(|p| s.seq <= p.s.seq) {
            if s.seq == p.s.seq {
                let what = same(&p.s, &s);
                self.duplicate(s.seq, what);
            } else {
                self.violation(
                    s.seq,
                    format!("seq {} came after seq {} was checked", s.seq, p.s.seq),
                );
            }
            return;
        }
        if let Some(h) = self.buf.get(&s.seq) {
            let what = same(&h.s, &s);
            self.duplicate(s.seq, what);
            return;
        }
        self.buf.insert(s.seq, Held { s, at });
        if self.buf.len() > REORDER_WINDOW {
            if let Some((_, h)) = self.buf.pop_first() {
                self.check(h);
            }
        }
    }

    /// Checks what the buffer holds and the run's tail (states up to the run's last tick).
    pub fn finish(mut self) -> RobotFigures {
        while let Some((_, h)) = self.buf.pop_first() {
            self.check(h);
        }
        if let Some(p) = self.prev.take() {
            if p.s.seq < self.clock.ticks {
                let end = self.clock.wall_of_tick(self.clock.ticks).unwrap_or(p.at);
                self.gap(p.s.seq + 1, self.clock.ticks - p.s.seq, (p.at, end));
            }
        }
        self.figures
    }

    fn duplicate(&mut self, seq: u64, differs: Option<String>) {
        self.figures.duplicates += 1;
        if let Some(w) = differs {
            self.violation(seq, format!("seen twice, differently: {w}"));
        }
    }

    fn violation(&mut self, seq: u64, what: String) {
        self.figures.violation_count += 1;
        if self.figures.violations.len() < VIOLATIONS_KEPT {
            self.figures.violations.push(Violation {
                robot: self.figures.robot.clone(),
                seq,
                what,
            });
        }
    }

    fn check(&mut self, h: Held) {
        let f = &mut self.figures;
        f.states += 1;
        f.seqs = Some((f.seqs.map_or(h.s.seq, |s| s.0), h.s.seq));
        if let Some(w) = values_problem(&h.s, self.clock.dt, self.safe.model.dof()) {
            self.violation(h.s.seq, w);
        }
        let prev = self.prev.take();
        let (from, span_from) = match &prev {
            Some(p) => (p.s.seq + 1, p.at),
            None => (0, self.clock.t0_unix_ns),
        };
        if h.s.seq > from {
            self.cut_unclosed_stops(from);
            let nominal = self
                .clock
                .wall_of_tick(from)
                .zip(self.clock.wall_of_tick(h.s.seq - 1));
            self.gap(from, h.s.seq - from, nominal.unwrap_or((span_from, h.at)));
        }
        if let Some(p) = prev.filter(|p| p.s.seq + 1 == h.s.seq && in_stop(p.s.seq, &self.stops)) {
            self.figures.stop_ticks_checked += 1;
            if let Some(w) = stop_violation(&self.safe, &p.s, &h.s) {
                self.violation(h.s.seq, w);
            }
        }
        self.prev = Some(h);
    }

    /// Unclosed stops begun before missing seq `from` end there (see
    /// [`RobotFigures::unclosed_cut_at_gap`]).
    fn cut_unclosed_stops(&mut self, from: u64) {
        for s in self
            .stops
            .iter_mut()
            .filter(|s| s.end_tick.is_none() && s.start_tick < from)
        {
            s.end_tick = Some(from);
            self.figures.unclosed_cut_at_gap += 1;
        }
    }

    /// Seqs `from..from+len` missing, their wall span `span` (nominal due times in
    /// realtime, the receipts of the states around them in lockstep).
    fn gap(&mut self, from: u64, len: u64, span: (u64, u64)) {
        let f = &mut self.figures;
        if explained(span, &self.windows) {
            f.gaps_in_faults += 1;
            f.missing_in_faults += len;
        } else {
            f.missing_outside += len;
            f.gaps_outside.push(Gap {
                robot: f.robot.clone(),
                from_seq: from,
                len,
            });
        }
    }
}

/// What differs between two states of the same seq (t, x, v, u_applied), if anything.
fn same(a: &StateMsg, b: &StateMsg) -> Option<String> {
    let eq = |x: &[f64], y: &[f64]| {
        x.len() == y.len() && x.iter().zip(y).all(|(p, q)| p.to_bits() == q.to_bits())
    };
    let fields = [
        ("t", a.t.to_bits() == b.t.to_bits()),
        ("x", eq(&a.x, &b.x)),
        ("v", eq(&a.v, &b.v)),
        ("u_applied", eq(&a.u_applied, &b.u_applied)),
    ];
    let differ: Vec<&str> = fields.iter().filter(|f| !f.1).map(|f| f.0).collect();
    (!differ.is_empty()).then(|| differ.join(", "))
}

/// A state's values against the rules: `n` axes, t = seq·dt, every value finite.
fn values_problem(s: &StateMsg, dt: f64, n: usize) -> Option<String> {
    if (s.t - s.seq as f64 * dt).abs() > T_TOLERANCE {
        return Some(format!("t = {} is not seq·dt = {}", s.t, s.seq as f64 * dt));
    }
    for (name, v) in [("x", &s.x), ("v", &s.v), ("u_applied", &s.u_applied)] {
        if v.len() != n {
            return Some(format!("{name} has {} values, the robot {n} axes", v.len()));
        }
    }
    let all = [&s.x, &s.v, &s.u_applied, &s.d];
    if let Some((name, v)) = ["x", "v", "u_applied", "d"]
        .iter()
        .zip(all)
        .find(|(_, v)| v.iter().any(|x| !x.is_finite()))
    {
        return Some(format!("{name} is not finite: {v:?}"));
    }
    (!s.t.is_finite()).then(|| "t is not finite".to_string())
}

/// In lockstep (unused in realtime): the tick of each robot at each fault's start, from
/// receipts (the last state received by then).
#[derive(Debug, Default)]
pub struct LockstepTicks {
    starts: Vec<u64>,
    last: BTreeMap<(usize, String), u64>,
}

impl LockstepTicks {
    /// For faults starting at `starts` (Unix ns).
    pub fn new(starts: Vec<u64>) -> Self {
        Self {
            starts,
            last: BTreeMap::new(),
        }
    }

    /// A state of `robot` with `seq`, received at `at`.
    pub fn state(&mut self, robot: &str, seq: u64, at: u64) {
        for (i, s) in self.starts.iter().enumerate() {
            if at <= *s {
                let e = self.last.entry((i, robot.to_string())).or_insert(seq);
                *e = (*e).max(seq);
            }
        }
    }

    /// The tick of `robot` at fault `i`'s start.
    pub fn tick(&self, i: usize, robot: &str) -> Option<u64> {
        self.last.get(&(i, robot.to_string())).copied()
    }
}
