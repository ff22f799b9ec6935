//! Which states a separate controller answers: a window on the sequence number, anchored on
//! the run's clock, so that a well-formed forged state with a far-future number is refused
//! and counted, instead of being answered and making every real state look older than the
//! one answered (the controller would then go silent and the plant's watchdog stop the
//! robot).
//!
//! No real state of the run is newer than:
//!
//! * realtime, the run's Start seen: tick k is published at t0 + k·dt on the plant's clock,
//!   so ⌊(now − t0)/dt⌋ plus [`CLOCK_SLACK`] for the clocks of two hosts;
//! * lockstep: the plant publishes tick k + 1 only once it has command k, or, while this
//!   robot's controller stays silent, after at least [`LOCKSTEP_RESEND`] per tick (its
//!   re-send of the unanswered state), so the last tick answered + 1 + ⌊elapsed /
//!   [`LOCKSTEP_RESEND`]⌋ (from the Start before the first answer of a run), plus
//!   [`SLACK_TICKS`];
//! * realtime without the Start (a controller restarted mid-run): the plant's schedule as
//!   the answered states show it — the earliest `answered at − seq·dt` seen, which the least
//!   delayed state gives — plus one tick per dt since, plus the clock slack. A state that came
//!   late (a stalled host, a congested link) moves nothing, so the on-time ones after it are
//!   admitted; anchoring on the last answer instead refused every state for good once the
//!   answer it was anchored on had come late (found by the soak: a restarted controller's
//!   robots stayed in their safe stop). The anchor moves earlier by at most
//!   [`ANCHOR_DRIFT_MAX`] in all, so forged states admitted at the window's edge cannot
//!   widen it step by step.
//!
//! Before anything of a run is known (a controller restarted in the middle of a lockstep
//! run, or of a realtime run before its first answer) the first state is believed: the gap
//! the access control has to close.

use std::time::{Duration, Instant};

use protocol::Mode;

/// How far two hosts' clocks may disagree (realtime): a state is admitted up to this much
/// ahead of the tick this controller's clock says is due.
pub const CLOCK_SLACK: Duration = Duration::from_millis(5);

/// The least time a lockstep plant spends on a tick while a robot's controller is silent
/// (its re-send period, `plant-sim`'s lockstep wait).
pub const LOCKSTEP_RESEND: Duration = Duration::from_millis(50);

/// Ticks admitted beyond the bound, for rounding.
pub const SLACK_TICKS: u64 = 2;

/// How much earlier than the first answer's, in all, the schedule of a realtime run whose
/// Start this controller did not see may be put by later answers: the most a state answered
/// first may have been delayed by (a stall, a congested link). A forger can take the window
/// this far ahead of the schedule, and no further.
pub const ANCHOR_DRIFT_MAX: Duration = Duration::from_millis(500);

/// What this controller saw of a run's Start (`ppc/<fleet>/run`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RunStart {
    /// The run.
    pub run_id: u64,
    /// Its time mode.
    pub mode: Mode,
    /// Wall-clock instant of t = 0, ns since the Unix epoch (realtime).
    pub t0_unix_ns: u64,
    /// When this controller saw the Start.
    pub seen: Instant,
}

/// One robot's window: the run's period, its configured mode (the Start's, once seen, wins),
/// and the last tick it answered.
#[derive(Debug, Clone)]
pub struct StateWindow {
    dt: Duration,
    mode: Mode,
    last: Option<(u64, u64, Instant)>,
    /// Realtime without the Start: run id, the first answer's `at − seq·dt`, the earliest.
    schedule: Option<(u64, Instant, Instant)>,
}

/// The clock of one check: this host's monotonic and Unix time, read once.
#[derive(Debug, Clone, Copy)]
pub struct Now {
    /// Monotonic.
    pub instant: Instant,
    /// ns since the Unix epoch.
    pub unix_ns: u64,
}

impl Now {
    /// The time now.
    pub fn read() -> Self {
        let unix_ns = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos() as u64)
            .unwrap_or(0);
        Now {
            instant: Instant::now(),
            unix_ns,
        }
    }
}

impl StateWindow {
    /// The window of a robot run at period `dt` (s) in `mode`.
    pub fn new(dt: f64, mode: Mode) -> Self {
        StateWindow {
            dt: Duration::from_secs_f64(dt.max(1e-9)),
            mode,
            last: None,
            schedule: None,
        }
    }

    /// The newest tick of run `run_id` a real state can have now, `None` when nothing of
    /// the run is known yet (anything is admitted). `start`: the run's Start, if seen.
    pub fn newest(&self, run_id: u64, start: Option<RunStart>, now: Now) -> Option<u64> {
        let start = start.filter(|s| s.run_id == run_id);
        let last = self.last.filter(|l| l.0 == run_id);
        let slack = SLACK_TICKS + ticks_in(CLOCK_SLACK, self.dt);
        // the Start's mode is the run's (`coordinator run --time-mode` overrides the manifest)
        let mode = start.map_or(self.mode, |s| s.mode);
        match (mode, start, last) {
            (Mode::Realtime, Some(s), _) => {
                let since_t0 = Duration::from_nanos(now.unix_ns.saturating_sub(s.t0_unix_ns));
                Some(ticks_in(since_t0, self.dt) + slack)
            }
            (Mode::Realtime, None, Some((_, seq, at))) => {
                match self.schedule.filter(|a| a.0 == run_id) {
                    Some((_, _, t0)) => {
                        let since = now.instant.saturating_duration_since(t0);
                        Some(ticks_in(since, self.dt) + 1 + slack)
                    }
                    // `at − seq·dt` before this process's clock began: from the last answer
                    None => {
                        let ahead = ticks_in(now.instant.saturating_duration_since(at), self.dt);
                        Some(seq.saturating_add(ahead + 1 + slack))
                    }
                }
            }
            (Mode::Lockstep, _, Some((_, seq, at))) => {
                let silent = now.instant.saturating_duration_since(at);
                let ahead = ticks_in(silent, LOCKSTEP_RESEND);
                Some(seq.saturating_add(1 + ahead + SLACK_TICKS))
            }
            (Mode::Lockstep, Some(s), None) => {
                let since = now.instant.saturating_duration_since(s.seen);
                Some(ticks_in(since, LOCKSTEP_RESEND) + SLACK_TICKS)
            }
            (_, None, None) => None,
        }
    }

    /// Whether state `seq` of run `run_id` is admitted now: `Err(newest)` when it is newer
    /// than any real state can be.
    pub fn admits(
        &self,
        run_id: u64,
        seq: u64,
        start: Option<RunStart>,
        now: Now,
    ) -> Result<(), u64> {
        match self.newest(run_id, start, now) {
            Some(newest) if seq > newest => Err(newest),
            _ => Ok(()),
        }
    }

    /// Tick `seq` of run `run_id` was answered at `at`.
    pub fn answered(&mut self, run_id: u64, seq: u64, at: Instant) {
        let newer = self.last.is_none_or(|(r, s, _)| r != run_id || seq >= s);
        if newer {
            self.last = Some((run_id, seq, at));
        }
        let Some(t0) = self
            .dt
            .checked_mul(u32::try_from(seq).unwrap_or(u32::MAX))
            .and_then(|d| at.checked_sub(d))
        else {
            return;
        };
        self.schedule = match self.schedule.filter(|a| a.0 == run_id) {
            None => Some((run_id, t0, t0)),
            Some((_, first, earliest)) => {
                let floor = first.checked_sub(ANCHOR_DRIFT_MAX).unwrap_or(first);
                Some((run_id, first, earliest.min(t0).max(floor)))
            }
        };
    }
}

/// Whole periods `period` in `d` (rounded down).
fn ticks_in(d: Duration, period: Duration) -> u64 {
    (d.as_nanos() / period.as_nanos().max(1)) as u64
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(base: Now, ms: u64) -> Now {
        Now {
            instant: base.instant + Duration::from_millis(ms),
            unix_ns: base.unix_ns + ms * 1_000_000,
        }
    }

    fn start(base: Now, mode: Mode, t0_after_ms: u64) -> RunStart {
        RunStart {
            run_id: 7,
            mode,
            t0_unix_ns: base.unix_ns + t0_after_ms * 1_000_000,
            seen: base.instant,
        }
    }

    #[test]
    fn realtime_admits_the_tick_due_on_the_clock_and_refuses_far_ahead() {
        let base = Now::read();
        let w = StateWindow::new(0.001, Mode::Realtime);
        let s = Some(start(base, Mode::Realtime, 100));
        // before t0 only the first ticks' slack; 50 ms after t0: tick 50 (+ 5 ms + 2)
        assert_eq!(w.newest(7, s, at(base, 20)), Some(7));
        let now = at(base, 150);
        assert_eq!(w.newest(7, s, now), Some(57));
        assert_eq!(w.admits(7, 50, s, now), Ok(()));
        assert_eq!(w.admits(7, 57, s, now), Ok(()));
        assert_eq!(w.admits(7, 58, s, now), Err(57));
        assert_eq!(w.admits(7, 1 << 40, s, now), Err(57));
        // another run's Start does not anchor this one, nor does an answer of another run
        assert_eq!(w.newest(8, s, now), None);
    }

    #[test]
    fn realtime_without_the_start_counts_from_the_answered_schedule() {
        let base = at(Now::read(), 10_000);
        let mut w = StateWindow::new(0.002, Mode::Realtime);
        assert_eq!(
            w.newest(7, None, base),
            None,
            "a restarted controller believes the first"
        );
        w.answered(7, 1000, base.instant);
        // 20 ms later: 10 ticks of 2 ms, one more, the 2 ms-ticks of the 5 ms slack, 2
        assert_eq!(w.newest(7, None, at(base, 20)), Some(1000 + 10 + 1 + 2 + 2));
        assert!(w.admits(7, 1 << 40, None, at(base, 20)).is_err());
    }

    #[test]
    fn realtime_without_the_start_a_late_answer_does_not_shut_out_the_on_time_states() {
        // tick 1000 answered on time; tick 1001 came 40 ms late (a stall), and then tick 1030
        // on time: anchored on the late answer, 1030 was refused, and so was every tick after
        let base = at(Now::read(), 10_000);
        let mut w = StateWindow::new(0.002, Mode::Realtime);
        w.answered(7, 1000, base.instant);
        w.answered(7, 1001, at(base, 2 + 40).instant);
        assert_eq!(w.admits(7, 1030, None, at(base, 60)), Ok(()));
        assert!(w.admits(7, 1040, None, at(base, 60)).is_err());
    }

    #[test]
    fn realtime_without_the_start_forged_edges_move_the_schedule_at_most_the_drift_bound() {
        // the first answer came 200 ms late; on-time states pull the schedule 200 ms earlier,
        // forged states at the window's edge pull it no further than ANCHOR_DRIFT_MAX in all
        let base = at(Now::read(), 10_000);
        let mut w = StateWindow::new(0.001, Mode::Realtime);
        w.answered(7, 1000, base.instant);
        for k in 1..=2000u64 {
            let now = at(base, k);
            let edge = w.newest(7, None, now).expect("anchored");
            w.answered(7, edge, now.instant);
        }
        let now = at(base, 2000);
        let drift = ticks_in(ANCHOR_DRIFT_MAX, Duration::from_millis(1));
        let newest = w.newest(7, None, now).expect("anchored");
        assert_eq!(newest, 1000 + 2000 + drift + 1 + 5 + 2);
    }

    #[test]
    fn lockstep_admits_the_next_tick_and_the_plants_pace_without_us() {
        let base = Now::read();
        let mut w = StateWindow::new(0.001, Mode::Lockstep);
        let s = Some(start(base, Mode::Lockstep, 0));
        assert_eq!(
            w.newest(7, s, base),
            Some(2),
            "tick 0 (and rounding) after the Start"
        );
        w.answered(7, 41, base.instant);
        assert_eq!(w.admits(7, 42, s, at(base, 1)), Ok(()));
        assert_eq!(w.admits(7, 45, s, at(base, 1)), Err(44));
        // silent for 1 s: the plant may have gone on at one tick per 50 ms re-send
        assert_eq!(w.newest(7, s, at(base, 1000)), Some(41 + 1 + 20 + 2));
        assert!(w.admits(7, 1 << 40, s, at(base, 1000)).is_err());
    }

    #[test]
    fn an_older_answer_does_not_move_the_anchor_back_and_a_new_run_resets_it() {
        let base = Now::read();
        let mut w = StateWindow::new(0.001, Mode::Lockstep);
        w.answered(7, 41, base.instant);
        w.answered(7, 30, base.instant);
        assert_eq!(w.newest(7, None, base), Some(44));
        w.answered(8, 0, base.instant);
        assert_eq!(w.newest(8, None, base), Some(3));
        assert_eq!(w.newest(7, None, base), None);
    }
}
