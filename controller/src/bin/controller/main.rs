//! `controller`: hosts the controllers of one or many robots of a fleet: subscribes their
//! state, publishes their commands and telemetry.

mod node;

use clap::Parser;
use protocol::node::Shutdown;

#[tokio::main]
async fn main() -> anyhow::Result<()> {
    protocol::node::init_tracing("info,zenoh=warn");
    let args = node::Args::parse();
    let shutdown = Shutdown::new();
    shutdown.on_signals();
    node::run(args, shutdown).await
}
