//! Safe stops: the plants' `safe-stop` events gathered into intervals per robot, and each
//! fault matched with the stops it caused — latency in ticks from the fault's start, the
//! resumption after its end — and the stops no fault explains.

use std::collections::{BTreeMap, HashMap};

use protocol::EventMsg;
use serde::Serialize;

use super::clock::Clock;
use super::faults::{Fault, FaultKind, Topology};

/// A stop explains itself by a fault when it began within this long after the fault ended.
pub const EXPLAIN_AFTER_NS: u64 = 2_000_000_000;

/// One safe stop of one robot.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Stop {
    /// Robot id.
    pub robot: String,
    /// The first tick stepped with the safe-stop input (t_start / dt).
    pub start_tick: u64,
    /// The tick commands applied again (t_end / dt); `None` when no close was recorded.
    pub end_tick: Option<u64>,
    /// Its start on the wall clock (Unix ns; see [`Clock::wall_of_t`]).
    pub start_wall_ns: u64,
    /// Its end on the wall clock.
    pub end_wall_ns: Option<u64>,
}

#[derive(Debug, Clone)]
struct RawStop {
    t_start: f64,
    t_end: Option<f64>,
    first_seen: u64,
    end_seen: Option<u64>,
}

/// Gathers safe-stop events (opened, then closed with the same t_start) by robot.
#[derive(Debug, Default)]
pub struct StopCollector {
    raw: BTreeMap<(String, u64), RawStop>,
}

impl StopCollector {
    /// One event, received at `at` (Unix ns); other kinds are ignored.
    pub fn event(&mut self, e: &EventMsg, at: u64) {
        let Some(robot) = e
            .robot
            .as_ref()
            .filter(|_| e.kind == protocol::SAFE_STOP_EVENT)
        else {
            return;
        };
        let s = self
            .raw
            .entry((robot.clone(), e.t_start.to_bits()))
            .or_insert(RawStop {
                t_start: e.t_start,
                t_end: None,
                first_seen: at,
                end_seen: None,
            });
        if let (Some(t), None) = (e.t_end, s.t_end) {
            s.t_end = Some(t);
            s.end_seen = Some(at);
        }
    }

    /// The stops by robot, in order of their start.
    pub fn stops(&self, clock: &Clock) -> BTreeMap<String, Vec<Stop>> {
        let mut out: BTreeMap<String, Vec<Stop>> = BTreeMap::new();
        for ((robot, _), s) in &self.raw {
            out.entry(robot.clone()).or_default().push(Stop {
                robot: robot.clone(),
                start_tick: clock.tick_of_t(s.t_start),
                end_tick: s.t_end.map(|t| clock.tick_of_t(t)),
                start_wall_ns: clock.wall_of_t(s.t_start, s.first_seen),
                end_wall_ns: s
                    .t_end
                    .zip(s.end_seen)
                    .map(|(t, at)| clock.wall_of_t(t, at)),
            });
        }
        for v in out.values_mut() {
            v.sort_by_key(|s| s.start_tick);
        }
        out
    }
}

/// Whether stop `s` began within fault `f`'s window [start, end + 2 s].
pub fn within(f: &Fault, s: &Stop) -> bool {
    s.start_wall_ns >= f.start_unix_ns && s.start_wall_ns <= f.end_unix_ns + EXPLAIN_AFTER_NS
}

/// One expected robot's stop after one fault.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StopAfterFault {
    /// Robot id.
    pub robot: String,
    /// The robot's tick at the fault's start.
    pub fault_tick: Option<u64>,
    /// The stop's first tick (`None`: it did not stop).
    pub stop_tick: Option<u64>,
    /// stop tick − fault tick.
    pub latency_ticks: Option<i64>,
    /// The stop's end − the fault's end (s).
    pub resumed_after_end_s: Option<f64>,
    /// The stop's end − the fault's start (s).
    pub resumed_after_start_s: Option<f64>,
}

/// One fault and what followed.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FaultOutcome {
    /// The fault.
    pub fault: Fault,
    /// Each expected robot's stop.
    pub stops: Vec<StopAfterFault>,
    /// Expected robots with no stop in the window.
    pub not_stopped: Vec<String>,
    /// Robots not expected to stop that stopped in the window.
    pub unexpected: Vec<String>,
}

/// Each fault's outcome; `fault_tick(i, robot)` places fault `i`'s start on robot's ticks.
pub fn outcomes(
    faults: &[Fault],
    topo: &Topology,
    stops: &BTreeMap<String, Vec<Stop>>,
    fault_tick: &dyn Fn(usize, &str) -> Option<u64>,
) -> Vec<FaultOutcome> {
    let none = Vec::new();
    faults
        .iter()
        .enumerate()
        .map(|(i, f)| {
            let expected = topo.stops_expected(f);
            let mut o = FaultOutcome {
                fault: f.clone(),
                stops: Vec::new(),
                not_stopped: Vec::new(),
                unexpected: Vec::new(),
            };
            for r in &expected {
                let s = stops.get(r).unwrap_or(&none).iter().find(|s| within(f, s));
                if s.is_none() {
                    o.not_stopped.push(r.clone());
                }
                o.stops.push(after_fault(f, r, s, fault_tick(i, r)));
            }
            for (r, ss) in stops {
                if !expected.contains(r) && ss.iter().any(|s| within(f, s)) {
                    o.unexpected.push(r.clone());
                }
            }
            o
        })
        .collect()
}

fn after_fault(
    f: &Fault,
    robot: &str,
    s: Option<&Stop>,
    fault_tick: Option<u64>,
) -> StopAfterFault {
    let secs = |a: u64, b: u64| (a as f64 - b as f64) * 1e-9;
    StopAfterFault {
        robot: robot.to_string(),
        fault_tick,
        stop_tick: s.map(|s| s.start_tick),
        latency_ticks: s
            .zip(fault_tick)
            .map(|(s, k)| s.start_tick as i64 - k as i64),
        resumed_after_end_s: s
            .and_then(|s| s.end_wall_ns)
            .map(|e| secs(e, f.end_unix_ns)),
        resumed_after_start_s: s
            .and_then(|s| s.end_wall_ns)
            .map(|e| secs(e, f.start_unix_ns)),
    }
}

/// The stops that began within no window of a fault expected to stop their robot.
pub fn unexplained(
    faults: &[Fault],
    topo: &Topology,
    stops: &BTreeMap<String, Vec<Stop>>,
) -> Vec<Stop> {
    let expected: Vec<Vec<String>> = faults.iter().map(|f| topo.stops_expected(f)).collect();
    stops
        .values()
        .flatten()
        .filter(|s| {
            !faults
                .iter()
                .zip(&expected)
                .any(|(f, e)| e.contains(&s.robot) && within(f, s))
        })
        .cloned()
        .collect()
}

/// Per fault kind: the count and the worst figures.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct KindSummary {
    /// The kind.
    pub kind: FaultKind,
    /// Faults of this kind.
    pub count: usize,
    /// Robot stops expected over all of them.
    pub expected_stops: usize,
    /// The worst safe-stop latency (ticks).
    pub worst_latency_ticks: Option<i64>,
    /// The worst resumption after the fault's end (s).
    pub worst_resumed_after_end_s: Option<f64>,
    /// The worst resumption after the fault's start (s).
    pub worst_resumed_after_start_s: Option<f64>,
    /// `robot (faults.jsonl line N)` of expected robots that did not stop.
    pub not_stopped: Vec<String>,
    /// `robot (line N)` of robots that stopped in a window not expected to stop them.
    pub unexpected: Vec<String>,
}

/// The per-kind summary of `outcomes`, every kind listed.
pub fn by_kind(outcomes: &[FaultOutcome]) -> Vec<KindSummary> {
    let mut m: HashMap<FaultKind, KindSummary> = HashMap::new();
    let kinds = [
        FaultKind::ControllerKill,
        FaultKind::LinkCut,
        FaultKind::CoordinatorRestart,
    ];
    for k in kinds {
        m.insert(
            k,
            KindSummary {
                kind: k,
                count: 0,
                expected_stops: 0,
                worst_latency_ticks: None,
                worst_resumed_after_end_s: None,
                worst_resumed_after_start_s: None,
                not_stopped: Vec::new(),
                unexpected: Vec::new(),
            },
        );
    }
    let maxf = |a: Option<f64>, b: Option<f64>| match (a, b) {
        (Some(a), Some(b)) => Some(a.max(b)),
        (a, b) => a.or(b),
    };
    for o in outcomes {
        let Some(s) = m.get_mut(&o.fault.kind) else {
            continue;
        };
        s.count += 1;
        s.expected_stops += o.stops.len();
        for r in &o.stops {
            s.worst_latency_ticks = s.worst_latency_ticks.max(r.latency_ticks);
            s.worst_resumed_after_end_s = maxf(s.worst_resumed_after_end_s, r.resumed_after_end_s);
            s.worst_resumed_after_start_s =
                maxf(s.worst_resumed_after_start_s, r.resumed_after_start_s);
        }
        let line = o.fault.line;
        s.not_stopped
            .extend(o.not_stopped.iter().map(|r| format!("{r} (line {line})")));
        s.unexpected
            .extend(o.unexpected.iter().map(|r| format!("{r} (line {line})")));
    }
    kinds.iter().filter_map(|k| m.remove(k)).collect()
}
