//! The command watchdog: libfranka's rule (stop after 20 lost commands) for every robot.
//!
//! Each tick the plant tells the watchdog whether a valid command for that tick arrived. After
//! `limit` ticks in a row without one the robot enters a **safe stop** — zero torque plus a
//! damping brake τ = −K_b v (clamped to the actuator's limit) for torque-driven robots, zero
//! velocity for velocity-driven ones — and leaves it only when a command with a newer
//! sequence number than any applied before arrives. Stale or reordered commands never get
//! here: the plant's inbox keeps only commands newer than the one it holds.
//!
//! [`SafeStop::for_robot`] chooses a robot's safe stop from its config (the plant node and
//! `coordinator soak-report` share it), and [`safe_stop_input`] is the actuator command of a
//! safe stop at a state (x, v) — what [`crate::Plant::safe_stop_input`] applies, and what a
//! recording's states are checked against.

use protocol::RobotConfig;

use crate::PlantModel;

/// What a tick changed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Transition {
    /// Nothing.
    None,
    /// The robot entered its safe stop after `silent_ticks` ticks without a command.
    Stopped {
        /// Consecutive ticks without a command (= the limit).
        silent_ticks: u64,
    },
    /// Commands resumed (with sequence `seq`) after `stopped_ticks` ticks in safe stop.
    Resumed {
        /// The command that ended it.
        seq: u64,
        /// How long the safe stop lasted, in ticks.
        stopped_ticks: u64,
    },
}

/// One robot's watchdog.
#[derive(Debug, Clone)]
pub struct Watchdog {
    limit: u64,
    silent: u64,
    stopped_for: Option<u64>,
    last_seq: Option<u64>,
}

impl Watchdog {
    /// A watchdog that stops after `limit` (≥ 1) ticks without a command.
    pub fn new(limit: u64) -> Self {
        Self {
            limit: limit.max(1),
            silent: 0,
            stopped_for: None,
            last_seq: None,
        }
    }

    /// One tick: `cmd_seq` is the sequence number of the command applied at it, `None` when
    /// none arrived in time. A command not newer than the last one counts as none.
    pub fn tick(&mut self, cmd_seq: Option<u64>) -> Transition {
        let fresh = cmd_seq.filter(|s| self.last_seq.is_none_or(|l| *s > l));
        match fresh {
            Some(seq) => {
                self.last_seq = Some(seq);
                self.silent = 0;
                match self.stopped_for.take() {
                    Some(stopped_ticks) => Transition::Resumed { seq, stopped_ticks },
                    None => Transition::None,
                }
            }
            None => {
                self.silent += 1;
                if let Some(n) = &mut self.stopped_for {
                    *n += 1;
                    return Transition::None;
                }
                if self.silent >= self.limit {
                    self.stopped_for = Some(0);
                    return Transition::Stopped {
                        silent_ticks: self.silent,
                    };
                }
                Transition::None
            }
        }
    }

    /// Whether the robot is in its safe stop.
    pub fn is_stopped(&self) -> bool {
        self.stopped_for.is_some()
    }

    /// Consecutive ticks without a command so far.
    pub fn silent_ticks(&self) -> u64 {
        self.silent
    }
}

/// The safe-stop input of a robot.
#[derive(Debug, Clone, PartialEq)]
pub enum SafeStop {
    /// Torque-driven: generalized force −K_b ⊙ v (per-axis gains, N·m·s/rad or N·s/m).
    Brake(Vec<f64>),
    /// Velocity-driven: command zero velocity.
    ZeroVelocity,
}

impl SafeStop {
    /// The safe stop of robot `cfg` on `model`: zero velocity for a velocity plant; for a
    /// torque plant the brake with `cfg.brake`'s gains, or [`SafeStop::default_gains`] of the
    /// model's input limit and `cfg.v_bar`.
    pub fn for_robot(cfg: &RobotConfig, model: &PlantModel) -> SafeStop {
        match model {
            PlantModel::Velocity(_) => SafeStop::ZeroVelocity,
            PlantModel::El(_) => SafeStop::Brake(
                cfg.brake
                    .clone()
                    .unwrap_or_else(|| SafeStop::default_gains(model.input_limit(), &cfg.v_bar)),
            ),
        }
    }

    /// The default brake gains: K_b,i = τ_max,i / v̄_i, so the brake reaches the actuator
    /// limit exactly at the velocity bound of the funnel design.
    pub fn default_gains(tau_max: &[f64], v_bar: &[f64]) -> Vec<f64> {
        tau_max
            .iter()
            .zip(
                v_bar
                    .iter()
                    .chain(std::iter::repeat(v_bar.last().unwrap_or(&1.0))),
            )
            .map(|(t, v)| if *v > 0.0 { t / v } else { 0.0 })
            .collect()
    }

    /// The generalized safe-stop force for velocity `v` (zero for `ZeroVelocity`).
    pub fn generalized(&self, v: &[f64], out: &mut [f64]) {
        match self {
            SafeStop::Brake(k) => {
                for ((o, v), k) in out.iter_mut().zip(v).zip(k) {
                    *o = -k * v;
                }
            }
            SafeStop::ZeroVelocity => out.iter_mut().for_each(|o| *o = 0.0),
        }
    }
}

/// The actuator command of safe stop `stop` at state (`x`, `v`) of `model`: zero velocity
/// for a velocity plant; the brake's generalized force −K_b v mapped to the actuators
/// (u = B(x)⁻¹ τ) and clamped to their limits for a torque plant. Always finite.
pub fn safe_stop_input(model: &PlantModel, stop: &SafeStop, x: &[f64], v: &[f64]) -> Vec<f64> {
    let n = model.dof();
    match model {
        PlantModel::Velocity(_) => vec![0.0; n],
        PlantModel::El(m) => {
            let mut tau = vec![0.0; n];
            stop.generalized(v, &mut tau);
            let mut u = vec![0.0; n];
            m.actuator_input(x, &tau, &mut u);
            for (u, lim) in u.iter_mut().zip(m.tau_limit()) {
                *u = if u.is_finite() {
                    u.clamp(-lim, *lim)
                } else {
                    0.0
                };
            }
            u
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn stops_after_exactly_the_limit_and_resumes_only_on_a_newer_command() {
        let mut w = Watchdog::new(20);
        for k in 0..5 {
            assert_eq!(w.tick(Some(k)), Transition::None);
        }
        for i in 1..20 {
            assert_eq!(w.tick(None), Transition::None, "silent tick {i}");
        }
        assert!(!w.is_stopped());
        assert_eq!(w.tick(None), Transition::Stopped { silent_ticks: 20 });
        assert!(w.is_stopped());
        // a replay of an old command does not end it
        assert_eq!(w.tick(Some(4)), Transition::None);
        assert_eq!(w.tick(Some(2)), Transition::None);
        assert!(w.is_stopped());
        assert_eq!(
            w.tick(Some(30)),
            Transition::Resumed {
                seq: 30,
                stopped_ticks: 2
            }
        );
        assert!(!w.is_stopped());
        assert_eq!(w.silent_ticks(), 0);
    }

    #[test]
    fn the_brake_opposes_velocity_and_zero_velocity_is_zero() {
        let k = SafeStop::default_gains(&[10.0, 4.0], &[5.0, 2.0]);
        assert_eq!(k, vec![2.0, 2.0]);
        let mut u = [0.0; 2];
        SafeStop::Brake(k).generalized(&[1.5, -0.5], &mut u);
        assert_eq!(u, [-3.0, 1.0]);
        SafeStop::ZeroVelocity.generalized(&[1.5, -0.5], &mut u);
        assert_eq!(u, [0.0, 0.0]);
    }

    proptest! {
        /// Against a direct model of the rule: stopped ⇔ the last `limit` ticks had no fresh
        /// command since the stop began, and a stop ends exactly at a fresh command.
        #[test]
        fn matches_the_rule_on_random_command_patterns(
            limit in 1u64..30,
            pattern in proptest::collection::vec(proptest::option::of(0u64..200), 1..400),
        ) {
            let mut w = Watchdog::new(limit);
            let (mut last, mut silent, mut stopped) = (None::<u64>, 0u64, false);
            for p in pattern {
                let fresh = p.filter(|s| last.is_none_or(|l| *s > l));
                let t = w.tick(p);
                if let Some(s) = fresh {
                    last = Some(s);
                    silent = 0;
                    prop_assert_eq!(matches!(t, Transition::Resumed { .. }), stopped);
                    stopped = false;
                } else {
                    silent += 1;
                    let now = stopped || silent >= limit;
                    prop_assert_eq!(matches!(t, Transition::Stopped { .. }), now && !stopped);
                    stopped = now;
                }
                prop_assert_eq!(w.is_stopped(), stopped);
            }
        }
    }
}
