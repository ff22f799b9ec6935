//! `rss.tsv` (`minute<TAB>name<TAB>pid<TAB>rss_kib[<TAB>anon_kib<TAB>file_kib]`, sampled
//! every minute): the resident memory of each process over the run, one row per process life
//! (a restarted process keeps its name with a new pid, and each life is measured from its own
//! first minute). The resident set (`VmRSS`) is the sum of its anonymous part (`RssAnon`:
//! heap, stacks, what the process allocated) and its file-backed part (`RssFile`: pages of
//! the executable and libraries, mapped from disk, shared and evictable, which grow as code
//! runs for the first time); both are judged.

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
    /// Its anonymous and file-backed parts (KiB), when sampled.
    pub parts: Option<(u64, u64)>,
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
        let (minute, name, pid, rss, parts) = match f.as_slice() {
            [m, n, p, r] => (m, n, p, r, None),
            [m, n, p, r, a, fb] => (m, n, p, r, Some((a, fb))),
            _ => {
                return Err(bad(format!(
                    "{} fields, want minute, name, pid, rss_kib[, anon_kib, file_kib]",
                    f.len()
                )))
            }
        };
        let num = |field: &str, v: &str| {
            v.trim()
                .parse::<u64>()
                .map_err(|e| bad(format!("{field} {v:?}: {e}")))
        };
        let parts = match parts {
            Some((a, fb)) => Some((num("anon_kib", a)?, num("file_kib", fb)?)),
            None => None,
        };
        let pid = num("pid", pid)?;
        out.entry(name.trim().to_string())
            .or_default()
            .push(Sample {
                minute: num("minute", minute)?,
                pid: u32::try_from(pid).map_err(|e| bad(format!("pid {pid}: {e}")))?,
                rss_kib: num("rss_kib", rss)?,
                parts,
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
    /// The anonymous part (`RssAnon`), over the same samples, when sampled.
    pub anon: Option<Growth>,
    /// The file-backed part (`RssFile`): (base, last) KiB, when sampled.
    pub file: Option<(u64, u64)>,
}

/// How one measure of a life's memory grew from its baseline sample.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Growth {
    /// At the baseline (KiB).
    pub base_kib: u64,
    /// At the last sample (KiB).
    pub last_kib: u64,
    /// (last − base) / base.
    pub growth: f64,
    /// max over the life of (value − base) / base.
    pub worst_growth: f64,
    /// worst_growth ≤ 5 %.
    pub flat: bool,
}

impl Growth {
    /// The growth of `values` (the baseline first).
    fn of(values: &[u64]) -> Self {
        let base = values.first().copied().unwrap_or(0);
        let last = values.last().copied().unwrap_or(base);
        let rel = |kib: u64| {
            if base == 0 {
                0.0
            } else {
                (kib as f64 - base as f64) / base as f64
            }
        };
        let worst = values.iter().map(|v| rel(*v)).fold(0.0, f64::max);
        Growth {
            base_kib: base,
            last_kib: last,
            growth: rel(last),
            worst_growth: worst,
            flat: worst <= FLAT,
        }
    }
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
            parts: None,
        });
    let at = |m: u64| {
        life.iter()
            .rev()
            .find(|s| s.minute <= m && s.minute > base.minute)
            .map(|s| (s.minute, s.rss_kib))
    };
    let after: Vec<&Sample> = life.iter().filter(|s| s.minute >= base.minute).collect();
    let rss = Growth::of(&after.iter().map(|s| s.rss_kib).collect::<Vec<_>>());
    let parts: Option<Vec<(u64, u64)>> = after.iter().map(|s| s.parts).collect();
    let parts = parts.filter(|p| !p.is_empty());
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
        growth: rss.growth,
        worst_growth: rss.worst_growth,
        flat: rss.flat,
        anon: parts
            .as_ref()
            .map(|p| Growth::of(&p.iter().map(|(a, _)| *a).collect::<Vec<_>>())),
        file: parts
            .as_ref()
            .and_then(|p| Some((p.first()?.1, p.last()?.1))),
    }
}
