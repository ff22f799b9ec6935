//! `controller`: hosts the controllers of one or many robots of a fleet: subscribes their
//! state, publishes their commands and telemetry.
//!
//! * [`node`]: the node's steps, from the session to the shutdown;
//! * [`robot`]: one hosted robot, its law and publishers (and per-robot subscriber);
//! * [`batch`]: batch mode's one subscriber of the state batches;
//! * [`run_end`]: the end of a run and the count of what was published.

mod batch;
mod node;
mod robot;
mod run_end;

use clap::Parser;
use node_runtime::node::Shutdown;

#[tokio::main]
async fn main() -> anyhow::Result<()> {
    node_runtime::node::init_tracing("info,zenoh=warn");
    let args = node::Args::parse();
    let shutdown = Shutdown::new();
    shutdown.on_signals();
    node::run(args, shutdown).await
}
