//! `zenoh-router`: a Zenoh router for the fleet — a session in router mode with the common
//! Zenoh flags (`-c CONFIG`, `-l`, `-e`, `--cfg`), running until SIGINT/SIGTERM. Where
//! `zenohd` is installed it does the same job; this one needs nothing beyond the workspace
//! (the shipped `deploy/security/router.json5` works with either). Its allocator is jemalloc,
//! as the coordinator's is.

use clap::Parser;
use node_runtime::node::Shutdown;
use node_runtime::zenoh_args::{CommonArgs, SessionMode};

/// The process's allocator is jemalloc, for C code too (`unprefixed_malloc`): under the
/// bursts that follow a link cut, glibc's arenas kept the pages a burst had used and the
/// resident set crept up for good, `malloc_trim` notwithstanding; jemalloc gives them back
/// within seconds (docs/soak.md, "Memory").
#[global_allocator]
static ALLOCATOR: tikv_jemallocator::Jemalloc = tikv_jemallocator::Jemalloc;

#[derive(Debug, Parser)]
#[command(name = "zenoh-router", about = "A Zenoh router for the PPC fleet")]
struct Args {
    /// Put the threads that route the loops' messages (Zenoh's `rx-*`, `tx-*`) under
    /// SCHED_FIFO at this priority, as the nodes' `--loop-priority` does: a router on a loop's
    /// path is a hop of that loop. Re-applied every second (the threads come with the first
    /// link); a refusal is logged once and the router goes on at normal priority.
    #[arg(long)]
    loop_priority: Option<i32>,
    #[command(flatten)]
    zenoh: CommonArgs,
}

#[tokio::main]
async fn main() -> anyhow::Result<()> {
    node_runtime::node::init_tracing("info,zenoh=warn");
    let mut args = Args::parse();
    args.zenoh.mode.get_or_insert(SessionMode::Router);
    let shutdown = Shutdown::new();
    shutdown.on_signals();
    let session = zenoh::open(args.zenoh.to_config()?)
        .await
        .map_err(|e| anyhow::anyhow!("opening the router session: {e}"))?;
    tracing::info!(zid = %session.zid(), "router up");
    if let Some(p) = args.loop_priority {
        std::thread::Builder::new()
            .name("loop-priority".into())
            .spawn(move || keep_loop_priority(p))?;
    }
    eprintln!("router {} up", session.zid());
    shutdown.wait().await;
    session
        .close()
        .await
        .map_err(|e| anyhow::anyhow!("closing the router session: {e}"))?;
    Ok(())
}

/// Every second, the routing threads that are not yet under SCHED_FIFO `prio` are put there;
/// stops (logging why) on the first refusal.
fn keep_loop_priority(prio: i32) {
    let mut applied = 0;
    loop {
        match node_runtime::rt_priority::set_named_threads_fifo(
            &node_runtime::rt_priority::LOOP_THREADS,
            prio,
        ) {
            Ok(n) if n != applied => {
                tracing::info!(
                    priority = prio,
                    threads = n,
                    "routing threads under SCHED_FIFO"
                );
                applied = n;
            }
            Ok(_) => {}
            Err(e) => {
                tracing::warn!("{e}: the router runs at normal priority");
                return;
            }
        }
        std::thread::sleep(std::time::Duration::from_secs(1));
    }
}
