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

/// What [`accept`] did with a command.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Taken: the newest command of the run so far. The only verdict whose command is copied
    /// to the tap, so the recording holds each tick's command once and only real ones.
    Taken,
    /// Of this run but not newer than the command held: a controller's answer to a lockstep
    /// re-send of a state it had answered, or a reordered command. Never applied (a stale
    /// command is never applied), not recorded again; not refused either: it may be real.
    Stale,
    /// Of another run than the one this plant is running (an earlier run's late command, or
    /// one sent before this plant started the run): refused and counted. A forger that learns
    /// a run's id from its Start can send before the plant has started it.
    OtherRun,
    /// Answers a state not yet published (`cmd.seq` above the newest sent, or none sent):
    /// refused and counted, so a forged far-future number cannot block the real commands.
    Unpublished {
        /// The newest state published to this robot, if any.
        newest: Option<u64>,
    },
}

impl Verdict {
    /// How a refused verdict's window reads in the log (`None`: not refused).
    pub fn refusal(self, run_id: u64) -> Option<Window> {
        match self {
            Verdict::Taken | Verdict::Stale => None,
            Verdict::OtherRun => Some(Window::Run(run_id)),
            Verdict::Unpublished { newest } => Some(Window::PublishedUpTo(newest)),
        }
    }
}

/// Takes `cmd` into slot `s` if it is of the slot's run, answers a state this plant has
/// published to the robot and is newer than the one held (never apply a stale or reordered
/// command); stamps its arrival and round trip. A command answering an older state than the
/// last one published is late: its round trip goes to `late_rtt_ns`.
pub fn accept(s: &mut Slot, cmd: CmdMsg, now: Instant) -> Verdict {
    if cmd.run_id != s.run_id {
        return Verdict::OtherRun;
    }
    let latest = s.sent.map(|(seq, _)| seq);
    if latest.is_none_or(|newest| cmd.seq > newest) {
        return Verdict::Unpublished { newest: latest };
    }
    if s.cmd.as_ref().is_some_and(|old| old.seq >= cmd.seq) {
        return Verdict::Stale;
    }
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
    Verdict::Taken
}

/// What a slot accepted when it refused a command, as the log reads it.
pub enum Window {
    /// Commands of run `.0` only.
    Run(u64),
    /// Commands for ticks up to the newest state published (`None`: none yet).
    PublishedUpTo(Option<u64>),
}

impl std::fmt::Display for Window {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Window::Run(id) => write!(f, "commands of run {id} (the run this plant is running)"),
            Window::PublishedUpTo(Some(n)) => {
                write!(f, "commands for ticks <= {n} (the newest state published)")
            }
            Window::PublishedUpTo(None) => write!(f, "no command yet (no state published)"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cmd(run_id: u64, seq: u64) -> CmdMsg {
        CmdMsg {
            robot: "a".into(),
            run_id,
            seq,
            t: seq as f64 * 1e-3,
            u: vec![0.5],
        }
    }

    fn slot_sent_up_to(newest: u64) -> Slot {
        let now = Instant::now();
        let mut s = Slot {
            run_id: 7,
            sent: Some((newest, now)),
            ..Slot::default()
        };
        s.history[(newest % HISTORY) as usize] = Some((newest, now));
        s
    }

    #[test]
    fn a_command_for_an_unpublished_tick_is_refused_and_does_not_block_the_real_ones() {
        let now = Instant::now();
        let mut s = slot_sent_up_to(41);
        assert_eq!(
            accept(&mut s, cmd(7, u64::MAX / 2), now),
            Verdict::Unpublished { newest: Some(41) }
        );
        assert_eq!(
            accept(&mut s, cmd(7, 42), now),
            Verdict::Unpublished { newest: Some(41) }
        );
        assert!(s.cmd.is_none(), "nothing taken");
        // the real command of the tick the plant waits for is taken after the forged ones
        assert_eq!(accept(&mut s, cmd(7, 41), now), Verdict::Taken);
        assert!(s.rtt_ns.is_some(), "its round trip is measured");
        assert_eq!(accept(&mut s, cmd(7, 41), now), Verdict::Stale, "once");
        assert_eq!(
            accept(&mut s, cmd(7, 40), now),
            Verdict::Stale,
            "never regresses"
        );
    }

    #[test]
    fn before_any_state_every_command_is_refused_and_other_runs_too() {
        let now = Instant::now();
        let mut s = Slot {
            run_id: 7,
            ..Slot::default()
        };
        assert_eq!(
            accept(&mut s, cmd(7, 0), now),
            Verdict::Unpublished { newest: None }
        );
        // a plant that has not started the run yet (its slot still of run 0, or the last
        // one) refuses a command of the new run: a forger that read the Start is early
        let mut idle = Slot::default();
        assert_eq!(accept(&mut idle, cmd(7, 1 << 40), now), Verdict::OtherRun);
        assert!(idle.cmd.is_none());
        let mut s = slot_sent_up_to(5);
        assert_eq!(accept(&mut s, cmd(6, 3), now), Verdict::OtherRun);
        assert_eq!(accept(&mut s, cmd(8, 900), now), Verdict::OtherRun);
        assert!(Verdict::OtherRun.refusal(7).is_some(), "refused, counted");
        assert_eq!(accept(&mut s, cmd(7, 3), now), Verdict::Taken);
        assert!(
            s.late_rtt_ns.is_none(),
            "tick 3's send time is not in the history"
        );
    }
}
