//! `rss.tsv` (`minute<TAB>name<TAB>pid<TAB>rss_kib`, sampled every minute): the resident
//! memory of each process over the run, one row per process life (a restarted process keeps
//! its name with a new pid, and each life is measured from its own first minute).

use std::collections::BTreeMap;
use std::path::Path;

use serde::Serialize;

use super::SoakError;

/// Growth from the first minute allowed (issue 19: within 5 %).
pub const FLAT: f64 = 0.05;

/// One line of `rss.tsv`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Sample {
    /// The minute of the run.
    pub minute: u64,
    /// The process id.
    pub pid: u32,
    /// Resident memory (KiB).
    pub rss_kib: u64,
}

/// Parses `rss.tsv` into samples by process name. Errors name the file and line.
pub fn parse_rss(path: &Path, text: &str) -> Result<BTreeMap<String, Vec<Sample>>, SoakError> {
    let mut out: BTreeMap<String, Vec<Sample>> = BTreeMap::new();
    for (i, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let bad = |why: String| SoakError::line(path, i + 1, why);
        let f: Vec<&str> = line.split('\t').collect();
        let [minute, name, pid, rss] = f.as_slice() else {
            return Err(bad(format!(
                "{} fields, want minute, name, pid, rss_kib",
                f.len()
            )));
        };
        let num = |field: &str, v: &str| {
            v.trim()
                .parse::<u64>()
                .map_err(|e| bad(format!("{field} {v:?}: {e}")))
        };
        let pid = num("pid", pid)?;
        out.entry(name.trim().to_string())
            .or_default()
            .push(Sample {
                minute: num("minute", minute)?,
                pid: u32::try_from(pid).map_err(|e| bad(format!("pid {pid}: {e}")))?,
                rss_kib: num("rss_kib", rss)?,
            });
    }
    Ok(out)
}

/// One process life's memory.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MemoryRow {
    /// The process name.
    pub name: String,
    /// Its pid in this life.
    pub pid: u32,
    /// Whether the name had more than one life (restarted mid-run).
    pub restarted: bool,
    /// The life's first and last minute sampled (from its baseline, for a life begun
    /// mid-run).
    pub minutes: (u64, u64),
    /// The baseline: (minute, KiB) at minute 1, or the life's first sample after it; for a
    /// life begun mid-run, its second sample (the first may catch the process starting).
    pub base: (u64, u64),
    /// (minute, KiB) at minutes 10 and 30 (the last sample at or before each, within the
    /// life; `None` before the life began or when it is the baseline itself).
    pub at_10: Option<(u64, u64)>,
    /// See `at_10`.
    pub at_30: Option<(u64, u64)>,
    /// (last − base) / base.
    pub growth: f64,
    /// max over the life of (rss − base) / base.
    pub worst_growth: f64,
    /// worst_growth ≤ 5 %.
    pub flat: bool,
}

/// The rows of every process life, by name then first minute.
pub fn memory_rows(samples: &BTreeMap<String, Vec<Sample>>) -> Vec<MemoryRow> {
    let mut rows = Vec::new();
    for (name, ss) in samples {
        let mut lives: Vec<(u32, Vec<Sample>)> = Vec::new();
        for s in ss {
            match lives.iter_mut().find(|(p, _)| *p == s.pid) {
                Some((_, v)) => v.push(*s),
                None => lives.push((s.pid, vec![*s])),
            }
        }
        let restarted = lives.len() > 1;
        let first = ss.iter().map(|s| s.minute).min().unwrap_or(0);
        for (pid, mut life) in lives {
            life.sort_by_key(|s| s.minute);
            // a life begun mid-run: its first sample may catch the process starting (the
            // soak restarts a controller 1 s after the kill), so its baseline is the next
            let late = life.first().is_some_and(|s| s.minute > first) && life.len() > 1;
            rows.push(row(name, pid, restarted, &life[usize::from(late)..]));
        }
    }
    rows
}

fn row(name: &str, pid: u32, restarted: bool, life: &[Sample]) -> MemoryRow {
    let base = life
        .iter()
        .find(|s| s.minute >= 1)
        .or(life.first())
        .copied()
        .unwrap_or(Sample {
            minute: 0,
            pid,
            rss_kib: 0,
        });
    let at = |m: u64| {
        life.iter()
            .rev()
            .find(|s| s.minute <= m && s.minute > base.minute)
            .map(|s| (s.minute, s.rss_kib))
    };
    let rel = |kib: u64| {
        if base.rss_kib == 0 {
            0.0
        } else {
            (kib as f64 - base.rss_kib as f64) / base.rss_kib as f64
        }
    };
    let after: Vec<&Sample> = life.iter().filter(|s| s.minute >= base.minute).collect();
    let last = after.last().map_or(base.rss_kib, |s| s.rss_kib);
    let worst = after.iter().map(|s| rel(s.rss_kib)).fold(0.0, f64::max);
    MemoryRow {
        name: name.to_string(),
        pid,
        restarted,
        minutes: (
            life.first().map_or(0, |s| s.minute),
            life.last().map_or(0, |s| s.minute),
        ),
        base: (base.minute, base.rss_kib),
        at_10: at(10),
        at_30: at(30),
        growth: rel(last),
        worst_growth: worst,
        flat: worst <= FLAT,
    }
}
