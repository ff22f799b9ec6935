//! The workspace's integration tests: one binary, one module per capability.

mod control_core;
mod fleet;
mod harness;
mod models;
mod recording;
