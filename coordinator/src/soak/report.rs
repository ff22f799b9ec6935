//! The soak's figures as one [`SoakReport`]: serialized as the `--json` file, rendered as
//! Markdown ([`SoakReport::markdown`]), and judged ([`SoakReport::judged`]): it passes when
//! no state is missing outside the faults, no command was applied during a stop, every
//! robot a fault should stop stopped, and every recorded value is finite and consistent.

use std::fmt::Write;
use std::path::PathBuf;

use serde::Serialize;

use super::clock::Clock;
use super::consistency::{Gap, RobotFigures};
use super::memory::MemoryRow;
use super::stops::{FaultOutcome, KindSummary, Stop};
use super::stream::FileRead;

/// Gaps outside the faults listed (the longest).
pub const WORST_GAPS: usize = 10;

/// The recorder's counts of one coordinator (its `summary.json`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DropRow {
    /// `run-1` or `run-2`.
    pub run: String,
    /// Messages the recorder received.
    pub received: u64,
    /// Written.
    pub written: u64,
    /// Dropped (queue full).
    pub dropped: u64,
    /// Refused by the recorder.
    pub rejected: u64,
    /// Payloads the coordinator refused (wrong encoding, malformed, non-finite).
    pub rejected_payloads: u64,
}

/// Every figure of a soak folder.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SoakReport {
    /// The folder.
    pub dir: PathBuf,
    /// The run's clock.
    pub clock: Clock,
    /// Slack around the windows explaining gaps (s).
    pub slack_s: f64,
    /// The recordings read, in order.
    pub files: Vec<FileRead>,
    /// Per fault kind.
    pub by_kind: Vec<KindSummary>,
    /// Per fault.
    pub faults: Vec<FaultOutcome>,
    /// Safe stops no fault explains.
    pub unexplained_stops: Vec<Stop>,
    /// Per robot: the consistency check.
    pub robots: Vec<RobotFigures>,
    /// States of robots the manifest does not have.
    pub unknown_robot_states: u64,
    /// Memory per process life.
    pub memory: Vec<MemoryRow>,
    /// The recorders' counts.
    pub drops: Vec<DropRow>,
    /// Whether the consistency check passed.
    pub passed: bool,
    /// Why not.
    pub reasons: Vec<String>,
}

impl SoakReport {
    /// The report with its verdict (`passed`, `reasons`) set.
    pub fn judged(mut self) -> Self {
        let mut why = Vec::new();
        let gaps = self.worst_gaps();
        if let Some(g) = gaps.first() {
            let missing: u64 = self.robots.iter().map(|r| r.missing_outside).sum();
            why.push(format!(
                "{missing} state(s) missing outside the faults in {} gap(s); the longest: {}",
                self.robots
                    .iter()
                    .map(|r| r.gaps_outside.len())
                    .sum::<usize>(),
                gap_line(g)
            ));
        }
        for r in self.robots.iter().filter(|r| r.violation_count > 0) {
            let first = &r.violations[0];
            why.push(format!(
                "{}: {} violation(s); the first at seq {}: {}",
                r.robot, r.violation_count, first.seq, first.what
            ));
        }
        for k in self.by_kind.iter().filter(|k| !k.not_stopped.is_empty()) {
            why.push(format!(
                "{}: did not safe-stop: {}",
                k.kind.as_str(),
                k.not_stopped.join(", ")
            ));
        }
        if self.unknown_robot_states > 0 {
            why.push(format!(
                "{} state(s) of robots not in the manifest",
                self.unknown_robot_states
            ));
        }
        for f in self.files.iter().filter(|f| f.undecodable > 0) {
            why.push(format!(
                "{}: {} message(s) did not decode",
                f.path.display(),
                f.undecodable
            ));
        }
        self.passed = why.is_empty();
        self.reasons = why;
        self
    }

    /// The longest gaps outside the faults, all robots.
    pub fn worst_gaps(&self) -> Vec<Gap> {
        let mut g: Vec<Gap> = self
            .robots
            .iter()
            .flat_map(|r| r.gaps_outside.iter().cloned())
            .collect();
        g.sort_by(|a, b| b.len.cmp(&a.len).then(a.from_seq.cmp(&b.from_seq)));
        g.truncate(WORST_GAPS);
        g
    }

    /// The report as Markdown.
    pub fn markdown(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(s, "# Soak report: {}\n", self.dir.display());
        let _ = writeln!(
            s,
            "{:?}, dt = {} s, {} ticks; {} recording file(s){}.\n",
            self.clock.mode,
            self.clock.dt,
            self.clock.ticks,
            self.files.len(),
            self.torn_note()
        );
        self.faults_md(&mut s);
        self.consistency_md(&mut s);
        self.memory_md(&mut s);
        self.drops_md(&mut s);
        let _ = writeln!(
            s,
            "## Verdict\n\n{}",
            if self.passed { "PASSED" } else { "FAILED" }
        );
        for r in &self.reasons {
            let _ = writeln!(s, "- {r}");
        }
        s
    }

    fn torn_note(&self) -> String {
        let torn: Vec<String> = self
            .files
            .iter()
            .filter_map(|f| {
                f.truncated
                    .as_ref()
                    .map(|w| format!("{} ({w})", f.path.display()))
            })
            .collect();
        match torn.is_empty() {
            true => String::new(),
            false => format!(
                "; read up to their last complete chunk: {}",
                torn.join("; ")
            ),
        }
    }

    fn faults_md(&self, s: &mut String) {
        let _ = writeln!(
            s,
            "## Faults\n\n| kind | count | robot stops expected | worst latency (ticks) | worst resumption after end (s) | after start (s) | did not stop | stopped, not expected |\n|---|---|---|---|---|---|---|---|"
        );
        for k in &self.by_kind {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {} | {} | {} | {} |",
                k.kind.as_str(),
                k.count,
                k.expected_stops,
                opt(k.worst_latency_ticks.map(|v| v.to_string())),
                opt(k.worst_resumed_after_end_s.map(|v| format!("{v:.3}"))),
                opt(k.worst_resumed_after_start_s.map(|v| format!("{v:.3}"))),
                list(&k.not_stopped),
                list(&k.unexpected)
            );
        }
        let _ = writeln!(s, "\n| line | kind | host | robot | fault tick | stop tick | latency (ticks) | resumed after end (s) | after start (s) |\n|---|---|---|---|---|---|---|---|---|");
        for o in &self.faults {
            for r in &o.stops {
                let _ = writeln!(
                    s,
                    "| {} | {} | {} | {} | {} | {} | {} | {} | {} |",
                    o.fault.line,
                    o.fault.kind.as_str(),
                    o.fault.host,
                    r.robot,
                    opt(r.fault_tick.map(|v| v.to_string())),
                    opt(r.stop_tick.map(|v| v.to_string())),
                    opt(r.latency_ticks.map(|v| v.to_string())),
                    opt(r.resumed_after_end_s.map(|v| format!("{v:.3}"))),
                    opt(r.resumed_after_start_s.map(|v| format!("{v:.3}")))
                );
            }
        }
        let _ = writeln!(
            s,
            "\nSafe stops no fault explains (began outside [start, end + 2 s] of every fault expected to stop the robot): {}\n",
            match self.unexplained_stops.is_empty() {
                true => "none".to_string(),
                false => self
                    .unexplained_stops
                    .iter()
                    .map(|u| format!("{} at tick {}", u.robot, u.start_tick))
                    .collect::<Vec<_>>()
                    .join(", "),
            }
        );
    }

    fn consistency_md(&self, s: &mut String) {
        let _ = writeln!(
            s,
            "## Consistency of every recorded state\n\nGaps are explained by a cut of the robot's plant host or by the coordinator's restart (kill to the new coordinator's first recorded state), each window widened by {} s on both sides.\n\n| robot | states | seqs | duplicates | gaps in faults (missing) | gaps outside (missing) | stop ticks checked | unclosed stops cut at a gap | violations |\n|---|---|---|---|---|---|---|---|---|",
            self.slack_s
        );
        for r in &self.robots {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {} ({}) | {} ({}) | {} | {} | {} |",
                r.robot,
                r.states,
                opt(r.seqs.map(|(a, b)| format!("{a}..={b}"))),
                r.duplicates,
                r.gaps_in_faults,
                r.missing_in_faults,
                r.gaps_outside.len(),
                r.missing_outside,
                r.stop_ticks_checked,
                r.unclosed_cut_at_gap,
                r.violation_count
            );
        }
        let total = |f: fn(&RobotFigures) -> u64| self.robots.iter().map(f).sum::<u64>();
        let _ = writeln!(
            s,
            "\n{} states checked, {} stop ticks checked, {} violation(s), {} missing outside the faults.",
            total(|r| r.states),
            total(|r| r.stop_ticks_checked),
            total(|r| r.violation_count),
            total(|r| r.missing_outside)
        );
        for g in self.worst_gaps() {
            let _ = writeln!(s, "- gap outside the faults: {}", gap_line(&g));
        }
        for v in self.robots.iter().flat_map(|r| r.violations.iter().take(3)) {
            let _ = writeln!(s, "- {} seq {}: {}", v.robot, v.seq, v.what);
        }
        s.push('\n');
    }

    fn memory_md(&self, s: &mut String) {
        let _ = writeln!(s, "## Memory (KiB)\n\nThe resident set (RSS) and its anonymous part (RssAnon: heap and stacks); the rest is file-backed (RssFile: the binary's and libraries' pages).\n\n| process | pid | restarted | minutes | RSS base (minute) | minute 10 | minute 30 | growth | worst growth | within 5 % | RssAnon base → last | worst growth | within 5 % | RssFile base → last |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
        let at = |v: Option<(u64, u64)>| opt(v.map(|(m, k)| format!("{k} ({m})")));
        let yes = |b: bool| if b { "yes" } else { "no" };
        for m in &self.memory {
            let anon = m.anon.as_ref().map_or_else(
                || "– | – | –".to_string(),
                |a| {
                    format!(
                        "{} → {} | {:+.1} % | {}",
                        a.base_kib,
                        a.last_kib,
                        a.worst_growth * 100.0,
                        yes(a.flat)
                    )
                },
            );
            let _ = writeln!(
                s,
                "| {} | {} | {} | {}..={} | {} ({}) | {} | {} | {:+.1} % | {:+.1} % | {} | {anon} | {} |",
                m.name,
                m.pid,
                yes(m.restarted),
                m.minutes.0,
                m.minutes.1,
                m.base.1,
                m.base.0,
                at(m.at_10),
                at(m.at_30),
                m.growth * 100.0,
                m.worst_growth * 100.0,
                yes(m.flat),
                opt(m.file.map(|(b, l)| format!("{b} → {l}"))),
            );
        }
        s.push('\n');
    }

    fn drops_md(&self, s: &mut String) {
        let _ = writeln!(s, "## Drops\n\n| recording | received | written | dropped | rejected | payloads refused |\n|---|---|---|---|---|---|");
        for d in &self.drops {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {} | {} |",
                d.run, d.received, d.written, d.dropped, d.rejected, d.rejected_payloads
            );
        }
        let missing: u64 = self.robots.iter().map(|r| r.missing_outside).sum();
        let _ = writeln!(s, "\nStates missing outside the faults: {missing}.\n");
    }
}

fn gap_line(g: &Gap) -> String {
    format!("{} from seq {}, {} missing", g.robot, g.from_seq, g.len)
}

fn opt(v: Option<String>) -> String {
    v.unwrap_or_else(|| "-".into())
}

fn list(v: &[String]) -> String {
    if v.is_empty() {
        "none".into()
    } else {
        v.join(", ")
    }
}
