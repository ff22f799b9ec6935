//! The workspace's integration tests: one binary, one module per capability.

mod acl;
mod baselines;
mod control_core;
mod export;
mod feasibility;
mod fleet;
mod fleet_cli;
mod forged_seq;
mod foxglove;
mod harness;
mod hostile;
mod models;
mod multihost;
mod netns;
mod node_logs;
mod rate;
mod recording;
mod reliability;
mod replay;
mod resend;
mod scale;
mod security;
mod soak;
mod start;
mod topology;
