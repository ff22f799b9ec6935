//! Wall time ↔ ticks. In realtime tick k is due at t₀ + k·dt (t₀ from the run's Start
//! marker); in lockstep the plant waits for its commands, so run time does not follow the
//! wall clock, and a wall instant is placed by the coordinator's receipts instead (the
//! tick of a robot at wall time w is the last of its states received by w; an event's wall
//! time is its receipt).

use protocol::Mode;
use serde::Serialize;

/// The run's clock, from its Start marker and the manifest's dt.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Clock {
    /// Lockstep or realtime.
    pub mode: Mode,
    /// t = 0 on the wall clock (Unix ns).
    pub t0_unix_ns: u64,
    /// The control period (s).
    pub dt: f64,
    /// Ticks of the run (states 0..=ticks).
    pub ticks: u64,
}

impl Clock {
    /// The tick of run time `t` (s).
    pub fn tick_of_t(&self, t: f64) -> u64 {
        (t / self.dt).round().max(0.0) as u64
    }

    /// The wall instant (Unix ns) of run time `t`: t₀ + t in realtime, `receipt` (when the
    /// coordinator received the message saying so) in lockstep.
    pub fn wall_of_t(&self, t: f64, receipt: u64) -> u64 {
        match self.mode {
            Mode::Realtime => self.t0_unix_ns + (t.max(0.0) * 1e9).round() as u64,
            Mode::Lockstep => receipt,
        }
    }

    /// The wall instant at which tick `k` is due (realtime only).
    pub fn wall_of_tick(&self, k: u64) -> Option<u64> {
        (self.mode == Mode::Realtime).then(|| self.wall_of_t(k as f64 * self.dt, 0))
    }

    /// The tick due at wall instant `w` (realtime only): ⌊(w − t₀)/dt⌋.
    pub fn tick_of_wall(&self, w: u64) -> Option<u64> {
        (self.mode == Mode::Realtime)
            .then(|| (w.saturating_sub(self.t0_unix_ns) as f64 * 1e-9 / self.dt).floor() as u64)
    }
}
