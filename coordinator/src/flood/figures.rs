//! Each flood phase's cost, from the run's recording: the states the coordinator received
//! within the phase (by receipt time), their deadline misses (the plants' cumulative
//! counters, differenced per robot) and round trips (on-time and late ones, so the p99 is
//! not censored), and the router's and the flooder's CPU shares.

use std::collections::BTreeMap;

use protocol::StateMsg;

use super::{Phase, PhaseRecord};
use crate::histogram::LatencyHistogram;
use crate::record::Recording;

/// One phase's figures.
#[derive(Debug, Clone, PartialEq)]
pub struct PhaseFigures {
    /// The phase.
    pub phase: Phase,
    /// States recorded in the phase (all robots).
    pub ticks: u64,
    /// Deadline misses in the phase (all robots).
    pub misses: u64,
    /// Round-trip p99 (µs), `None` without samples.
    pub rtt_p99_us: Option<f64>,
    /// The router's CPU (% of one core), if measured.
    pub router_cpu_pct: Option<f64>,
    /// The flooder's CPU (% of one core).
    pub flooder_cpu_pct: f64,
    /// Puts or queries sent per second.
    pub sent_per_s: f64,
    /// Replies received per second.
    pub replies_per_s: f64,
}

/// The figures of every phase of `phases` from `run`'s states.
pub fn figures(run: &Recording, phases: &[PhaseRecord]) -> Vec<PhaseFigures> {
    let states: Vec<(u64, StateMsg)> = run
        .messages
        .iter()
        .filter(|m| m.topic.ends_with("/state") && m.schema_name.starts_with("ppc.State/"))
        .filter_map(|m| Some((m.publish_time, serde_json::from_slice(&m.data).ok()?)))
        .collect();
    phases.iter().map(|p| one(&states, p)).collect()
}

fn one(states: &[(u64, StateMsg)], p: &PhaseRecord) -> PhaseFigures {
    let mut per_robot: BTreeMap<&str, (u64, u64)> = BTreeMap::new(); // first, last counter
    let (mut ticks, mut hist) = (0u64, LatencyHistogram::default());
    for (_, s) in states
        .iter()
        .filter(|(t, _)| (p.start_ns..p.end_ns).contains(t))
    {
        ticks += 1;
        let e = per_robot
            .entry(s.robot.as_str())
            .or_insert((s.deadline_misses, s.deadline_misses));
        e.1 = s.deadline_misses;
        for ns in [s.rtt_ns, s.late_rtt_ns].into_iter().filter(|n| *n > 0) {
            hist.record(ns);
        }
    }
    let secs = ((p.end_ns - p.start_ns) as f64 / 1e9).max(1e-9);
    PhaseFigures {
        phase: p.phase,
        ticks,
        misses: per_robot.values().map(|(a, b)| b.saturating_sub(*a)).sum(),
        rtt_p99_us: hist.percentiles().map(|q| q.p99_us),
        router_cpu_pct: p.router_cpu_s.map(|c| 100.0 * c / secs),
        flooder_cpu_pct: 100.0 * p.flooder_cpu_s / secs,
        sent_per_s: p.sent as f64 / secs,
        replies_per_s: p.replies as f64 / secs,
    }
}

/// A Markdown table of `figs`, one row per phase.
pub fn table(figs: &[PhaseFigures]) -> String {
    let mut s = String::from(
        "| phase | sent/s | replies/s | states | misses | misses % | rtt p99 (µs) | router CPU | flooder CPU |\n\
         |---|---|---|---|---|---|---|---|---|\n",
    );
    for f in figs {
        let pct = |x: Option<f64>| x.map_or("-".to_string(), |x| format!("{x:.1} %"));
        let share = 100.0 * f.misses as f64 / f.ticks.max(1) as f64;
        let rtt = f.rtt_p99_us.map_or("-".to_string(), |x| format!("{x:.0}"));
        s += &format!(
            "| {:?} | {:.0} | {:.0} | {} | {} | {share:.2} % | {rtt} | {} | {:.1} % |\n",
            f.phase,
            f.sent_per_s,
            f.replies_per_s,
            f.ticks,
            f.misses,
            pct(f.router_cpu_pct),
            f.flooder_cpu_pct
        );
    }
    s
}
