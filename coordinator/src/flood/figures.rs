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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::RecordedMessage;

    fn state(robot: &str, seq: u64, misses: u64, rtt_us: u64, at_ns: u64) -> RecordedMessage {
        let s = StateMsg {
            robot: robot.into(),
            run_id: 1,
            seq,
            t: seq as f64 * 1e-3,
            x: vec![0.0],
            v: vec![0.0],
            d: vec![],
            u_applied: vec![],
            deadline_misses: misses,
            clamps: 0,
            rtt_ns: rtt_us * 1000,
            late_rtt_ns: 0,
            tick_late_ns: 0,
        };
        RecordedMessage {
            topic: format!("ppc/f/robot/{robot}/state"),
            schema_name: "ppc.State/v1".into(),
            schema: vec![],
            schema_encoding: "jsonschema".into(),
            message_encoding: "json".into(),
            log_time: 0,
            publish_time: at_ns,
            data: serde_json::to_vec(&s).unwrap(),
        }
    }

    fn phase(phase: Phase, start_ns: u64, end_ns: u64) -> PhaseRecord {
        PhaseRecord {
            phase,
            start_ns,
            end_ns,
            sent: 1000,
            replies: 0,
            flooder_cpu_s: 0.5,
            router_cpu_s: Some(0.25),
        }
    }

    /// States are assigned to phases by receipt time, misses are each robot's counter
    /// differenced within the phase, and CPU shares are per second of the phase.
    #[test]
    fn each_phase_counts_its_own_states_and_misses() {
        let s = 1_000_000_000u64;
        let mut run = Recording::default();
        for (k, at) in [(0u64, 0), (1, s / 2), (2, s + 1), (3, 2 * s - 1)].into_iter() {
            // robot a misses once in the first phase, twice in the second; b never
            let misses = [0, 1, 1, 3][k as usize];
            run.messages.push(state("a", k, misses, 100 * (k + 1), at));
            run.messages.push(state("b", k, 7, 50, at));
        }
        let phases = [phase(Phase::None, 0, s), phase(Phase::Denied, s, 2 * s)];
        let f = figures(&run, &phases);
        assert_eq!((f[0].ticks, f[0].misses), (4, 1), "{:?}", f[0]);
        assert_eq!((f[1].ticks, f[1].misses), (4, 2), "{:?}", f[1]);
        let p99 = f[1].rtt_p99_us.unwrap();
        assert!((p99 - 400.0).abs() < 4.0, "p99 {p99}");
        assert_eq!(f[1].router_cpu_pct, Some(25.0));
        assert_eq!((f[1].flooder_cpu_pct, f[1].sent_per_s), (50.0, 1000.0));
    }
}
