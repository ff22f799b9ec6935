//! The workspace's integration tests: one binary, one module per capability.

mod baselines;
mod control_core;
mod feasibility;
mod fleet;
mod foxglove;
mod harness;
mod hostile;
mod models;
mod multihost;
mod netns;
mod recording;
mod reliability;
mod scale;
mod security;
mod start;
mod topology;
