//! The tick thread's inbox: per hosted robot, the newest command of the run (filled by the
//! command subscribers of [`crate::commands`], never regressing in seq) and the send times of
//! the recent states, for the round trips.

use std::sync::{Condvar, Mutex};
use std::time::Instant;

use protocol::CmdMsg;

/// The latest command per hosted robot, filled by the subscriber callbacks.
#[derive(Debug, Default)]
pub struct Inbox {
    /// Per robot: latest command (never regressing in seq) and when its state was sent.
    pub slots: Mutex<Vec<Slot>>,
    /// Notified on every accepted command.
    pub cv: Condvar,
}

/// How many ticks back a command's round trip can still be measured.
pub const HISTORY: u64 = 16;

/// One robot's inbox slot.
#[derive(Debug, Default, Clone)]
pub struct Slot {
    /// The newest command of the current run.
    pub cmd: Option<CmdMsg>,
    /// When it came.
    pub arrived: Option<Instant>,
    /// Run the slot belongs to.
    pub run_id: u64,
    /// Seq and instant of the last state published.
    pub sent: Option<(u64, Instant)>,
    /// Seq and instant of the last [`HISTORY`] states published, at seq % HISTORY.
    pub history: [Option<(u64, Instant)>; HISTORY as usize],
    /// Round trip of the command answering `sent`, once it arrived (ns).
    pub rtt_ns: Option<u64>,
    /// Round trip of an older command that came after a newer state was published (ns;
    /// the largest since the tick thread last took it).
    pub late_rtt_ns: Option<u64>,
}

/// Takes `cmd` into slot `s` unless it belongs to another run or is not newer than the one
/// held (never apply a stale or reordered command); stamps its arrival and round trip. A
/// command answering an older state than the last one published is late: its round trip
/// goes to `late_rtt_ns`. `true` if taken.
pub fn accept(s: &mut Slot, cmd: CmdMsg, now: Instant) -> bool {
    if cmd.run_id != s.run_id || s.cmd.as_ref().is_some_and(|old| old.seq >= cmd.seq) {
        return false;
    }
    let latest = s.sent.map(|(seq, _)| seq);
    if let Some((seq, at)) = s.history[(cmd.seq % HISTORY) as usize] {
        if seq == cmd.seq {
            let rtt = now.duration_since(at).as_nanos() as u64;
            if latest == Some(cmd.seq) {
                s.rtt_ns = Some(rtt);
            } else {
                s.late_rtt_ns = Some(s.late_rtt_ns.unwrap_or(0).max(rtt));
            }
        }
    }
    s.cmd = Some(cmd);
    s.arrived = Some(now);
    true
}
