//! Edge-triggered runtime monitors: a condition that becomes true opens an interval (an
//! event with `t_end = None` is emitted), and when it becomes false the interval closes (the
//! same event with `t_end` and the worst value is emitted). Never one event per tick.

use std::collections::BTreeMap;

use protocol::{EventMsg, Severity};

/// What the monitors watch, with the event `kind` each one emits.
pub mod kinds {
    /// |e_x,i| ≥ ρ_x,i.
    pub const FUNNEL_X: &str = "funnel-x";
    /// |e_v,i| ≥ ρ_v,i.
    pub const FUNNEL_V: &str = "funnel-v";
    /// |u_i| > ū_i in a command.
    pub const INPUT_BOUND: &str = "input-bound";
    /// observed |v̇_r,i| > the ā_r the feasibility report assumed.
    pub const A_R_EXCEEDED: &str = "a_r-exceeded";
    /// the plant's ground-truth |d_i| > d̄_i.
    pub const DISTURBANCE: &str = "disturbance-exceeded";
    /// no state for `stale_periods` periods (wall time).
    pub const STALE: &str = "stale";
    /// the plant counted deadline misses (realtime).
    pub const DEADLINE: &str = "deadline-miss";
    /// the position stage's discrete gain dt·v̄·sup|Ψ'|/ρ_x reached its limit
    /// (`crate::sampled`): the sampled loop no longer contracts.
    pub const SAMPLED_X: &str = "sampled-limit-x";
    /// the velocity stage's discrete gain dt·b·sup|Ψ'|/ρ_v reached its limit.
    pub const SAMPLED_V: &str = "sampled-limit-v";
}

/// A closed interval as kept in memory: what its event says, without the event's strings
/// (kind, robot and message are built when the event is listed).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interval {
    /// The event kind ([`kinds`]).
    pub kind: &'static str,
    /// The axis, if any.
    pub axis: Option<usize>,
    /// Run time the condition started (s).
    pub t_start: f64,
    /// Run time it ended (s).
    pub t_end: f64,
    /// The worst value seen.
    pub worst: f64,
}

#[derive(Debug, Clone)]
struct Open {
    t_start: f64,
    worst: f64,
}

/// The open intervals and counts of one robot.
#[derive(Debug, Clone, Default)]
pub struct EdgeMonitor {
    robot: String,
    open: BTreeMap<(&'static str, Option<usize>), Open>,
    /// Intervals opened so far, by kind.
    pub counts: BTreeMap<String, u64>,
    /// The closed intervals, the first [`MAX_CLOSED_KEPT`] of them (their events:
    /// [`EdgeMonitor::closed_events`]); all of them are published and recorded, and counted
    /// in `counts`. Allocated whole at the start, and no strings: its memory does not grow.
    closed: Vec<Interval>,
    /// Closed intervals beyond [`MAX_CLOSED_KEPT`], not kept in memory.
    pub closed_not_kept: u64,
}

/// Closed intervals kept in memory per robot (listed in the summary, drawn in the plots):
/// memory stays flat over long runs with a flapping condition. Every interval is still
/// published, recorded and counted. (10 000 kept the coordinator growing for the first
/// minutes of a 10-minute run; 256 fill within the first minute even while flapping.)
pub const MAX_CLOSED_KEPT: usize = 256;

fn describe(kind: &str) -> &'static str {
    match kind {
        kinds::FUNNEL_X => "position error outside its funnel",
        kinds::FUNNEL_V => "velocity error outside its funnel",
        kinds::INPUT_BOUND => "command beyond its bound",
        kinds::A_R_EXCEEDED => {
            "|dv_r/dt| above the a_r the feasibility report assumed: its guarantee no longer holds"
        }
        kinds::DISTURBANCE => {
            "disturbance above the declared d_bar: the feasibility report no longer applies"
        }
        kinds::STALE => "no state received",
        kinds::DEADLINE => "commands missing their deadline",
        kinds::SAMPLED_X | kinds::SAMPLED_V => {
            "sampled loop past its contraction limit (dt*b*sup|dPsi|/rho >= limit): it chatters and may leave its funnel"
        }
        _ => "condition",
    }
}

fn severity(kind: &str) -> Severity {
    match kind {
        kinds::FUNNEL_X | kinds::FUNNEL_V | kinds::INPUT_BOUND => Severity::Error,
        _ => Severity::Warning,
    }
}

impl EdgeMonitor {
    /// Monitors of robot `robot`.
    pub fn new(robot: &str) -> Self {
        Self {
            robot: robot.to_string(),
            closed: Vec::with_capacity(MAX_CLOSED_KEPT),
            ..Self::default()
        }
    }

    /// The kept closed intervals, in the order they closed.
    pub fn closed(&self) -> &[Interval] {
        &self.closed
    }

    /// The kept closed intervals as the events that were published for them.
    pub fn closed_events(&self) -> impl Iterator<Item = EventMsg> + '_ {
        self.closed
            .iter()
            .map(|i| self.event(i.kind, i.axis, i.t_start, Some(i.t_end), i.worst))
    }

    /// Updates condition (`kind`, `axis`) at run time `t`; `value` is its magnitude (e.g.
    /// |e|/ρ). Returns the event to publish when the interval opens or closes.
    pub fn update(
        &mut self,
        kind: &'static str,
        axis: Option<usize>,
        active: bool,
        value: f64,
        t: f64,
    ) -> Option<EventMsg> {
        let key = (kind, axis);
        match (active, self.open.get_mut(&key)) {
            (true, Some(o)) => {
                if value > o.worst {
                    o.worst = value;
                }
                None
            }
            (true, None) => {
                self.open.insert(
                    key,
                    Open {
                        t_start: t,
                        worst: value,
                    },
                );
                *self.counts.entry(kind.to_string()).or_default() += 1;
                Some(self.event(kind, axis, t, None, value))
            }
            (false, Some(_)) => {
                let o = self.open.remove(&key)?;
                self.keep(kind, axis, &o, t);
                Some(self.event(kind, axis, o.t_start, Some(t), o.worst))
            }
            (false, None) => None,
        }
    }

    /// Closes every open interval at `t` (end of run).
    pub fn close_all(&mut self, t: f64) -> Vec<EventMsg> {
        let open = std::mem::take(&mut self.open);
        open.into_iter()
            .map(|((k, a), o)| {
                self.keep(k, a, &o, t);
                self.event(k, a, o.t_start, Some(t), o.worst)
            })
            .collect()
    }

    /// Keeps a closed interval, or counts it once [`MAX_CLOSED_KEPT`] are kept.
    fn keep(&mut self, kind: &'static str, axis: Option<usize>, o: &Open, t_end: f64) {
        if self.closed.len() < MAX_CLOSED_KEPT {
            self.closed.push(Interval {
                kind,
                axis,
                t_start: o.t_start,
                t_end,
                worst: o.worst,
            });
        } else {
            self.closed_not_kept += 1;
        }
    }

    fn event(
        &self,
        kind: &'static str,
        axis: Option<usize>,
        t_start: f64,
        t_end: Option<f64>,
        value: f64,
    ) -> EventMsg {
        let what = describe(kind);
        let axis_s = axis.map(|a| format!(" (axis {a})")).unwrap_or_default();
        let message = match t_end {
            None => format!("{}: {what}{axis_s} from t = {t_start:.3} s", self.robot),
            Some(e) => format!(
                "{}: {what}{axis_s} from t = {t_start:.3} s to {e:.3} s, worst {value:.4}",
                self.robot
            ),
        };
        EventMsg {
            kind: kind.to_string(),
            robot: Some(self.robot.clone()),
            axis,
            severity: severity(kind),
            t_start,
            t_end,
            value: Some(value),
            message,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_interval_per_excursion_not_one_event_per_tick() {
        let mut m = EdgeMonitor::new("r");
        let mut evs = Vec::new();
        for k in 0..100 {
            let t = k as f64 * 0.01;
            let ratio = if (20..40).contains(&k) || (60..65).contains(&k) {
                1.2 + 0.01 * k as f64
            } else {
                0.5
            };
            evs.extend(m.update(kinds::FUNNEL_X, Some(1), ratio >= 1.0, ratio, t));
        }
        assert_eq!(evs.len(), 4, "two opens and two closes");
        assert_eq!(m.counts[kinds::FUNNEL_X], 2);
        assert_eq!(m.closed().len(), 2);
        let first = &m.closed()[0];
        assert!((first.t_start - 0.20).abs() < 1e-12 && (first.t_end - 0.40).abs() < 1e-12);
        assert!((first.worst - (1.2 + 0.39)).abs() < 1e-12);
        // the listed events are the closing events that were published, string for string
        let closes: Vec<&EventMsg> = evs.iter().filter(|e| e.t_end.is_some()).collect();
        let listed: Vec<EventMsg> = m.closed_events().collect();
        assert_eq!(listed.iter().collect::<Vec<_>>(), closes);
        evs.clear();
        evs.extend(m.update(kinds::STALE, None, true, 1.0, 2.0));
        assert_eq!(m.close_all(3.0).len(), 1);
        assert_eq!(m.closed().last().map(|i| i.t_end), Some(3.0));
    }

    /// A flapping condition: every interval is emitted and counted, but only the first
    /// [`MAX_CLOSED_KEPT`] are kept; the rest, the one still open at the end included, are
    /// counted as not kept.
    #[test]
    fn a_flapping_condition_keeps_a_bounded_list_and_counts_the_rest() {
        let mut m = EdgeMonitor::new("r");
        let n = MAX_CLOSED_KEPT as u64 + 100;
        let mut emitted = 0;
        for k in 0..n {
            let t = k as f64;
            emitted += m.update(kinds::DEADLINE, None, true, 1.0, t).iter().count();
            emitted += m
                .update(kinds::DEADLINE, None, false, 0.0, t + 0.5)
                .iter()
                .count();
        }
        m.update(kinds::DEADLINE, None, true, 1.0, n as f64);
        assert_eq!(m.close_all(n as f64 + 1.0).len(), 1);
        assert_eq!(emitted as u64, 2 * n);
        assert_eq!(m.counts[kinds::DEADLINE], n + 1);
        assert_eq!(m.closed().len(), MAX_CLOSED_KEPT);
        assert_eq!(m.closed_not_kept, n + 1 - MAX_CLOSED_KEPT as u64);
        assert_eq!(
            m.closed()[MAX_CLOSED_KEPT - 1].t_start,
            (MAX_CLOSED_KEPT - 1) as f64
        );
    }
}
