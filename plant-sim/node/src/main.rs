//! `plant-sim`: hosts one or many simulated robots of a fleet, publishes their state and
//! applies their commands, in lockstep or realtime; a robot with `controller = "in-plant"`
//! has its law run here too, on the tick thread.
//!
//! * [`node`]: the node's steps, from the session to the shutdown;
//! * [`hosting`]: what is declared for the hosted robots, once; [`commands`]: their command
//!   subscribers, into the [`inbox`];
//! * [`run`]: one run's tick thread; [`ticker`]: its lockstep and realtime loops;
//!   [`robot_run`]: one robot during a run; [`publish`]: where a tick's messages go;
//! * [`outbox`]: the tap's thread; [`events`]: the events' thread.

mod commands;
mod events;
mod hosting;
mod inbox;
mod node;
mod outbox;
mod publish;
mod robot_run;
mod run;
mod ticker;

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
