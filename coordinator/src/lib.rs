//! # ppc-coordinator: the fleet's coordinator library
//!
//! ## Layout
//!
//! * [`fleet`]: manifest loading and validation (every problem at once, by robot and field).
//! * [`feasibility`]: the fleet's feasibility report as a table and JSON.
//! * [`summary`]: per-robot run statistics from state and commands (a shadow law, not the
//!   controllers' telemetry).
//! * [`sim`]: the in-process closed-loop simulator (same law and plant code as the nodes).
//! * [`scenario`]: the paper's runs as ready-made configurations.
//!
//! The `coordinator` binary (`src/bin/coordinator/`) wraps these: `run` and `check`.

pub mod feasibility;
pub mod fleet;
pub mod scenario;
pub mod sim;
pub mod summary;
