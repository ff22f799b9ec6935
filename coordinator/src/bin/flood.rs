//! `flood send`: floods a fleet's router in phases (none, denied commands, allowed status
//! queries, a busy-loop control, garbage on the loop keys), one JSON line per phase on stdout; `flood table`: each
//! phase's loop misses, round-trip p99 and CPU shares from the run's recording, as Markdown.
//! docs/bench/flood.sh runs both; the library is `coordinator::flood`.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::Context;
use clap::{Parser, Subcommand};
use coordinator::flood::{figures, run_phases, table, FloodSpec, Phase, PhaseRecord};
use node_runtime::zenoh_args::CommonArgs;
use zenoh::Wait;

#[derive(Parser)]
#[command(about = "Floods a fleet's router in phases and reports each phase's cost")]
struct Args {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Flood in phases; one JSON line per phase on stdout.
    Send {
        /// Fleet name.
        #[arg(long)]
        fleet: String,
        /// The robot whose command key the denied puts go to.
        #[arg(long)]
        robot: String,
        /// Phases in order (none, denied, queries, busy, garbage), comma-separated.
        #[arg(
            long,
            value_delimiter = ',',
            default_value = "none,denied,queries,busy"
        )]
        phases: Vec<Phase>,
        /// Seconds per phase.
        #[arg(long, default_value_t = 10.0)]
        phase_secs: f64,
        /// Messages (puts or queries) per second in a flood phase.
        #[arg(long, default_value_t = 10_000.0)]
        rate: f64,
        /// The robots whose loop keys the garbage phase puts on (comma-separated; default:
        /// --robot).
        #[arg(long, value_delimiter = ',')]
        garbage_robots: Vec<String>,
        /// The router's pid (its CPU time per phase is reported).
        #[arg(long)]
        router_pid: Option<u32>,
        #[command(flatten)]
        zenoh: CommonArgs,
    },
    /// The per-phase table from `send`'s JSON lines and the run's recording.
    Table {
        /// The JSON lines `send` printed.
        #[arg(long)]
        phases: PathBuf,
        /// The run (its folder or run.mcap; split files are read as one run).
        #[arg(long)]
        run: PathBuf,
    },
}

fn main() -> anyhow::Result<()> {
    match Args::parse().cmd {
        Cmd::Send {
            fleet,
            robot,
            phases,
            phase_secs,
            rate,
            garbage_robots,
            router_pid,
            zenoh,
        } => {
            let config = zenoh.to_config()?;
            let session = zenoh::open(config)
                .wait()
                .map_err(|e| anyhow::anyhow!("zenoh session: {e}"))?;
            let keys =
                protocol::FleetKeys::new(&fleet).map_err(|e| anyhow::anyhow!("--fleet: {e}"))?;
            let garbage_robots = if garbage_robots.is_empty() {
                vec![robot.clone()]
            } else {
                garbage_robots
            };
            let spec = FloodSpec {
                phases,
                phase: Duration::from_secs_f64(phase_secs),
                rate,
                denied_key: protocol::keys::robot_key(&fleet, &robot, protocol::RobotLeaf::Cmd),
                query_key: keys.status(),
                garbage_keys: coordinator::flood::garbage::garbage_keys(&keys, &garbage_robots),
                router_pid,
            };
            run_phases(&session, &spec, |r| {
                println!("{}", serde_json::to_string(r).unwrap_or_default())
            })?;
            Ok(())
        }
        Cmd::Table { phases, run } => {
            let text = std::fs::read_to_string(&phases)
                .with_context(|| format!("{}", phases.display()))?;
            let recs: Vec<PhaseRecord> = text
                .lines()
                .filter(|l| !l.trim().is_empty())
                .enumerate()
                .map(|(i, l)| {
                    serde_json::from_str(l)
                        .with_context(|| format!("{} line {}", phases.display(), i + 1))
                })
                .collect::<anyhow::Result<_>>()?;
            let (_, rec) = coordinator::export::read_run(&run)
                .with_context(|| format!("{}", run.display()))?;
            print!("{}", table(&figures(&rec, &recs)));
            Ok(())
        }
    }
}
