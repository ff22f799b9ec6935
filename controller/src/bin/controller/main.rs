//! `controller`: hosts the controllers of one or many robots of a fleet: subscribes their
//! state, publishes their commands and telemetry.

mod node;

use clap::Parser;
use protocol::node::Shutdown;

#[tokio::main]
async fn main() -> anyhow::Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| "info,zenoh=warn".into()),
        )
        .with_writer(std::io::stderr)
        .init();
    let args = node::Args::parse();
    let shutdown = Shutdown::new();
    shutdown.on_signals();
    node::run(args, shutdown).await
}
