//! Floods against a fleet's router, in phases, and each phase's cost to the loop read back
//! from the recording (`flood` binary, docs/bench/flood.sh, docs/reliability-security.md
//! "Floods").
//!
//! * [`send`]: the flooder: phases of no flood, denied commands, allowed status queries, and
//!   a busy loop burning the CPU the flooder used (the control), with the router's and the
//!   flooder's CPU time per phase (`/proc`).
//! * [`garbage`]: the garbage phase's keys and payloads (mutants of valid messages).
//! * [`figures`](mod@figures): per phase, the loop's deadline misses, its round-trip p99 and
//!   the CPU shares.

pub mod figures;
pub mod garbage;
pub mod send;

pub use figures::{figures, table, PhaseFigures};
pub use send::{cpu_seconds, run_phases, FloodSpec, Phase, PhaseRecord};

/// Why a flood failed.
#[derive(Debug, thiserror::Error)]
pub enum FloodError {
    /// Zenoh refused an operation.
    #[error("zenoh: {0}")]
    Zenoh(String),
    /// A phase name that is not one of none, denied, queries, busy, garbage.
    #[error("unknown phase `{0}` (none, denied, queries, busy, garbage)")]
    Phase(String),
}
