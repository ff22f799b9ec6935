//! When a run's watch ends, and how the run ends: the end condition, and the exit the
//! outcome and verdicts call for.

use std::time::{Duration, Instant};

use crate::verdict::RobotVerdict;

use super::VerdictMode;

/// How long to wait for the last commands once every robot's last state arrived.
const LAST_COMMANDS_GRACE: Duration = Duration::from_secs(1);

/// Done when every robot's last state arrived and its last command too (or a second has
/// passed since the last state).
#[derive(Debug, Default)]
pub struct EndCondition {
    states_done: Option<Instant>,
}

impl EndCondition {
    /// Whether the watch is done at `now`, given whether every robot's last state
    /// (`states_done`) and last command (`cmds_done`) arrived.
    pub fn done(&mut self, now: Instant, states_done: bool, cmds_done: bool) -> bool {
        if self.states_done.is_none() && states_done {
            self.states_done = Some(now);
        }
        match self.states_done {
            Some(at) => now.saturating_duration_since(at) > LAST_COMMANDS_GRACE || cmds_done,
            None => false,
        }
    }
}

/// How a run ended, for the process's exit status.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunExit {
    /// Finished, every guarantee kept (or the verdict only reported).
    Ok,
    /// The manifest is invalid.
    Invalid,
    /// `strict` and some robot is infeasible.
    Infeasible,
    /// Some robot broke its guarantee and the verdict mode is [`VerdictMode::Exit`].
    GuaranteeBroken,
    /// Interrupted by a signal.
    Interrupted,
}

/// The exit of a finished run with these verdicts.
pub fn exit_of(mode: VerdictMode, verdicts: &[RobotVerdict]) -> RunExit {
    if mode == VerdictMode::Exit && verdicts.iter().any(|v| !v.kept) {
        RunExit::GuaranteeBroken
    } else {
        RunExit::Ok
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_watch_waits_for_the_last_commands_at_most_a_second() {
        let t0 = Instant::now();
        let mut e = EndCondition::default();
        assert!(!e.done(t0, false, true), "commands alone do not end it");
        assert!(!e.done(t0 + Duration::from_millis(10), true, false));
        assert!(
            !e.done(t0 + Duration::from_millis(1010), false, false),
            "the states stay done"
        );
        assert!(e.done(t0 + Duration::from_millis(1011), false, false));
        let mut e = EndCondition::default();
        assert!(e.done(t0, true, true), "states and commands done: at once");
    }

    fn verdict(kept: bool) -> RobotVerdict {
        RobotVerdict {
            robot: "arm-0".into(),
            funnels_promised: true,
            not_promised_because: None,
            funnels_kept: kept,
            input_bound_kept: true,
            miss_share: 0.0,
            miss_budget: 0.01,
            safe_stops: 0,
            kept,
            broken: Vec::new(),
        }
    }

    #[test]
    fn a_broken_guarantee_exits_5_only_in_exit_mode() {
        let broken = [verdict(true), verdict(false)];
        assert_eq!(
            exit_of(VerdictMode::Exit, &broken),
            RunExit::GuaranteeBroken
        );
        assert_eq!(exit_of(VerdictMode::Report, &broken), RunExit::Ok);
        assert_eq!(exit_of(VerdictMode::Exit, &[verdict(true)]), RunExit::Ok);
        assert_eq!(exit_of(VerdictMode::Exit, &[]), RunExit::Ok);
    }
}
