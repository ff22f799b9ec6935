//! # ppc-coordinator: the fleet's coordinator library
//!
//! ## Layout
//!
//! * [`sim`]: the in-process closed-loop simulator (same law and plant code as the nodes).
//! * [`scenario`]: the paper's runs as ready-made configurations.

pub mod scenario;
pub mod sim;
