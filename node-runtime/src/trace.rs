//! Hop-by-hop timestamps of the control loop, for the latency budget (`--trace FILE` on
//! plant-sim and controller; `fleet-bench --hops` joins the files).
//!
//! Each mark is (robot, seq, stage, CLOCK_MONOTONIC ns). CLOCK_MONOTONIC is one clock for
//! every process of a Linux machine, so marks of different processes on one host compare
//! directly. The rows go into a buffer allocated once (a full buffer drops further marks)
//! and are written as CSV, `robot,seq,stage,t_ns`, when the node exits. Off (one atomic
//! load per mark) unless a node was started with `--trace`.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::{Mutex, OnceLock};

/// Where on the loop a mark is taken.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// plant: state k about to be built and encoded.
    StateBuilt,
    /// plant: the state's put returned.
    StatePut,
    /// controller: the state's callback began.
    StateRx,
    /// controller (or plant, in-plant): the law's command is ready.
    LawDone,
    /// controller: the command's put returned.
    CmdPut,
    /// plant: the command's callback began.
    CmdRx,
    /// plant: the tick that applies the command (on time) began.
    Applied,
}

impl Stage {
    /// Every stage, in loop order.
    pub const ALL: [Stage; 7] = [
        Stage::StateBuilt,
        Stage::StatePut,
        Stage::StateRx,
        Stage::LawDone,
        Stage::CmdPut,
        Stage::CmdRx,
        Stage::Applied,
    ];

    /// The stage's CSV name.
    pub fn as_str(self) -> &'static str {
        match self {
            Stage::StateBuilt => "state_built",
            Stage::StatePut => "state_put",
            Stage::StateRx => "state_rx",
            Stage::LawDone => "law_done",
            Stage::CmdPut => "cmd_put",
            Stage::CmdRx => "cmd_rx",
            Stage::Applied => "applied",
        }
    }

    /// The stage named `s`.
    pub fn parse(s: &str) -> Option<Stage> {
        Stage::ALL.into_iter().find(|st| st.as_str() == s)
    }
}

struct Tracer {
    path: PathBuf,
    ids: Vec<String>,
    rows: Mutex<Vec<(u32, u64, Stage, u64)>>,
    cap: usize,
}

static TRACER: OnceLock<Tracer> = OnceLock::new();

/// CLOCK_MONOTONIC now (ns).
pub fn mono_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes the timespec it is given; CLOCK_MONOTONIC always exists.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// Turns tracing on for this process: marks of robots `ids` (by index), at most `cap` rows,
/// written to `path` by [`finish`]. A second call is ignored.
pub fn init(path: &Path, ids: Vec<String>, cap: usize) {
    let _ = TRACER.set(Tracer {
        path: path.to_path_buf(),
        ids,
        rows: Mutex::new(Vec::with_capacity(cap)),
        cap,
    });
}

/// Whether tracing is on.
pub fn enabled() -> bool {
    TRACER.get().is_some()
}

/// CLOCK_MONOTONIC now when tracing is on, else `None`: the stamp a subscription takes on a
/// sample's arrival, marked once the sample decoded ([`mark_ns`]).
pub fn stamp() -> Option<u64> {
    enabled().then(mono_ns)
}

/// Marks `stage` of robot `robot` (index into the ids given to [`init`]) at tick `seq`, now.
pub fn mark(robot: usize, seq: u64, stage: Stage) {
    if let Some(t) = TRACER.get() {
        mark_at(t, robot, seq, stage, mono_ns());
    }
}

/// As [`mark`], at CLOCK_MONOTONIC time `t_ns` taken earlier.
pub fn mark_ns(robot: usize, seq: u64, stage: Stage, t_ns: u64) {
    if let Some(t) = TRACER.get() {
        mark_at(t, robot, seq, stage, t_ns);
    }
}

fn mark_at(t: &Tracer, robot: usize, seq: u64, stage: Stage, t_ns: u64) {
    let mut rows = t.rows.lock().unwrap_or_else(|e| e.into_inner());
    if rows.len() < t.cap {
        rows.push((robot as u32, seq, stage, t_ns));
    }
}

/// Writes the marks as CSV (when tracing is on); returns how many rows were written.
pub fn finish() -> std::io::Result<usize> {
    let Some(t) = TRACER.get() else {
        return Ok(0);
    };
    let rows = t.rows.lock().unwrap_or_else(|e| e.into_inner());
    let mut w = std::io::BufWriter::new(std::fs::File::create(&t.path)?);
    writeln!(w, "robot,seq,stage,t_ns")?;
    for (r, seq, st, ns) in rows.iter() {
        let id = t.ids.get(*r as usize).map(String::as_str).unwrap_or("?");
        writeln!(w, "{id},{seq},{},{ns}", st.as_str())?;
    }
    w.flush()?;
    Ok(rows.len())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stage_names_round_trip_and_the_clock_moves_forward() {
        for s in Stage::ALL {
            assert_eq!(Stage::parse(s.as_str()), Some(s));
        }
        assert_eq!(Stage::parse("nope"), None);
        let a = mono_ns();
        std::thread::sleep(std::time::Duration::from_millis(2));
        let b = mono_ns();
        assert!(b >= a + 2_000_000, "{a} {b}");
    }
}
