//! The flooder: runs phases back to back on one Zenoh session, each `phase_secs` long.
//! `denied`: commands put on a key the session's certificate may not put on (the router's
//! ACL drops them); `queries`: status queries the certificate may send; `busy`: no traffic,
//! a busy loop using the CPU share the flooder itself used in its flood phases so far (so a
//! flood's cost to the loop is told apart from the CPU it takes on a small machine);
//! `garbage`: mutated messages on the fleet's loop keys ([`super::garbage`]); `none`.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use node_runtime::ZenohCodec;
use protocol::{CmdMsg, WireMessage};
use serde::{Deserialize, Serialize};
use zenoh::Wait;

use super::FloodError;

/// One phase of the flood.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Phase {
    /// Nothing sent.
    None,
    /// Puts the ACL denies.
    Denied,
    /// Status queries the ACL allows.
    Queries,
    /// A busy loop, no traffic.
    Busy,
    /// Mutated messages on the fleet's loop keys.
    Garbage,
}

impl std::str::FromStr for Phase {
    type Err = FloodError;
    fn from_str(s: &str) -> Result<Phase, FloodError> {
        Ok(match s {
            "none" => Phase::None,
            "denied" => Phase::Denied,
            "queries" => Phase::Queries,
            "busy" => Phase::Busy,
            "garbage" => Phase::Garbage,
            _ => return Err(FloodError::Phase(s.to_string())),
        })
    }
}

/// What to flood with.
#[derive(Debug, Clone)]
pub struct FloodSpec {
    /// The phases, in order.
    pub phases: Vec<Phase>,
    /// Each phase's length.
    pub phase: Duration,
    /// Messages (puts or queries) per second in a flood phase.
    pub rate: f64,
    /// Where `denied` puts go (a robot's command key).
    pub denied_key: String,
    /// What `queries` asks (`ppc/<fleet>/status`).
    pub query_key: String,
    /// Where `garbage` puts go ([`super::garbage::garbage_keys`]).
    pub garbage_keys: Vec<String>,
    /// The router's process, whose CPU time each phase reports.
    pub router_pid: Option<u32>,
}

/// What one phase did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PhaseRecord {
    /// The phase.
    pub phase: Phase,
    /// Its start and end (Unix ns).
    pub start_ns: u64,
    /// Its end (Unix ns).
    pub end_ns: u64,
    /// Puts or queries sent.
    pub sent: u64,
    /// Replies received (queries).
    pub replies: u64,
    /// The flooder's CPU time in the phase (s).
    pub flooder_cpu_s: f64,
    /// The router's CPU time in the phase (s), if its pid was given and readable.
    pub router_cpu_s: Option<f64>,
}

/// A process's user + system CPU time (s) from `/proc/<pid>/stat` (`None`: this process's
/// own via `/proc/self`); `None` when unreadable.
pub fn cpu_seconds(pid: Option<u32>) -> Option<f64> {
    let path = match pid {
        Some(p) => format!("/proc/{p}/stat"),
        None => "/proc/self/stat".to_string(),
    };
    let text = std::fs::read_to_string(path).ok()?;
    // the fields after the command name, which is in parentheses and may contain spaces
    let rest = &text[text.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let (utime, stime) = (
        f.get(11)?.parse::<f64>().ok()?,
        f.get(12)?.parse::<f64>().ok()?,
    );
    Some((utime + stime) / 100.0) // USER_HZ is 100 on Linux
}

/// Runs every phase of `spec` on `session`, calling `done` after each.
pub fn run_phases(
    session: &zenoh::Session,
    spec: &FloodSpec,
    mut done: impl FnMut(&PhaseRecord),
) -> Result<Vec<PhaseRecord>, FloodError> {
    let replies = Arc::new(AtomicU64::new(0));
    let mut flood_share: f64 = 0.0;
    let mut out = Vec::new();
    for &phase in &spec.phases {
        let (cpu0, router0) = (cpu_seconds(None), cpu_seconds(spec.router_pid));
        let replies0 = replies.load(Ordering::Relaxed);
        let start_ns = node_runtime::node::unix_now_ns();
        let until = Instant::now() + spec.phase;
        let sent = match phase {
            Phase::None => {
                std::thread::sleep(spec.phase);
                0
            }
            Phase::Busy => {
                busy(until, flood_share);
                0
            }
            Phase::Denied | Phase::Queries | Phase::Garbage => {
                flood(session, spec, phase, until, &replies)?
            }
        };
        let end_ns = node_runtime::node::unix_now_ns();
        let cpu = cpu_seconds(None).zip(cpu0).map_or(0.0, |(b, a)| b - a);
        if matches!(phase, Phase::Denied | Phase::Queries | Phase::Garbage) {
            flood_share = flood_share.max(cpu / spec.phase.as_secs_f64());
        }
        let rec = PhaseRecord {
            phase,
            start_ns,
            end_ns,
            sent,
            replies: replies.load(Ordering::Relaxed) - replies0,
            flooder_cpu_s: cpu,
            router_cpu_s: cpu_seconds(spec.router_pid)
                .zip(router0)
                .map(|(b, a)| b - a),
        };
        done(&rec);
        out.push(rec);
    }
    Ok(out)
}

/// Sends `spec.rate` messages a second until `until`, in bursts every millisecond.
fn flood(
    session: &zenoh::Session,
    spec: &FloodSpec,
    phase: Phase,
    until: Instant,
    replies: &Arc<AtomicU64>,
) -> Result<u64, FloodError> {
    let zerr = |e: zenoh::Error| FloodError::Zenoh(e.to_string());
    let cmd = CmdMsg {
        robot: "forged".into(),
        run_id: 1,
        seq: 1 << 40,
        t: 0.0,
        u: vec![9.5, -9.5],
    }
    .encode();
    let publisher = session
        .declare_publisher(spec.denied_key.clone())
        .encoding(CmdMsg::encoding())
        .wait()
        .map_err(zerr)?;
    let mut garbage = super::garbage::Garbage::new(spec.garbage_keys.clone(), 0x9e37_79b9);
    let start = Instant::now();
    let mut sent = 0u64;
    while Instant::now() < until {
        let due = (start.elapsed().as_secs_f64() * spec.rate) as u64;
        while sent < due {
            if phase == Phase::Denied {
                publisher.put(cmd.clone()).wait().map_err(zerr)?;
            } else if phase == Phase::Garbage {
                if let Some((key, enc, bytes)) = garbage.next_put() {
                    session.put(key, bytes).encoding(enc).wait().map_err(zerr)?;
                }
            } else {
                let r = replies.clone();
                session
                    .get(spec.query_key.clone())
                    .timeout(Duration::from_secs(2))
                    .callback(move |reply| {
                        if reply.result().is_ok() {
                            r.fetch_add(1, Ordering::Relaxed);
                        }
                    })
                    .wait()
                    .map_err(zerr)?;
            }
            sent += 1;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    Ok(sent)
}

/// Burns `share` of one core (a share above 1: that many cores, the last one partly) until
/// `until`, in 10 ms slices.
fn busy(until: Instant, share: f64) {
    let threads = share.ceil().max(1.0) as usize;
    let each = share / threads as f64;
    let spin = move || {
        while Instant::now() < until {
            let slice = Instant::now();
            while slice.elapsed() < Duration::from_secs_f64(0.01 * each) {
                std::hint::spin_loop();
            }
            std::thread::sleep(Duration::from_secs_f64(0.01 * (1.0 - each)));
        }
    };
    let handles: Vec<_> = (0..threads).map(|_| std::thread::spawn(spin)).collect();
    for h in handles {
        let _ = h.join();
    }
}
