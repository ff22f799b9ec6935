//! `coordinator`: loads and validates a fleet manifest, serves each robot's config, starts
//! and watches runs, and checks feasibility.

mod analyze_cmd;
mod check;
mod compare_cmd;
mod export_cmd;
mod plan_cmd;
mod replay_cmd;
mod run;
mod run_values;
mod soak_cmd;

use clap::{Parser, Subcommand};
use node_runtime::node::Shutdown;

/// The process's allocator is jemalloc, for C code too (`unprefixed_malloc`): under the
/// bursts that follow a link cut, glibc's arenas kept the pages a burst had used and the
/// resident set crept up for good, `malloc_trim` notwithstanding; jemalloc gives them back
/// within seconds (docs/soak.md, "Memory").
#[global_allocator]
static ALLOCATOR: tikv_jemallocator::Jemalloc = tikv_jemallocator::Jemalloc;

/// Process exit codes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ExitCode {
    /// Success (for `check`: every robot feasible).
    Ok = 0,
    /// A runtime failure.
    Failed = 1,
    /// The manifest is invalid.
    Invalid = 2,
    /// Some robot is infeasible (`check`, or `run --strict`), or starts outside its funnel,
    /// |e(0)| ≥ ρ(0) (`check`, `run`; not with `--allow-outside-funnel`).
    Infeasible = 3,
    /// `check --estimate-bounds`: feasible as declared, but some declared model bound is
    /// more optimistic than the plant model allows.
    Optimistic = 4,
    /// `run`: some robot broke its guarantee (funnels of a feasible robot, input bound,
    /// deadline budget, safe stop; [`coordinator::verdict`]).
    GuaranteeBroken = 5,
    /// `check`: feasible in continuous time, but some robot's sampled loop stops contracting
    /// within the run ([`coordinator::sampled`]).
    SampledLimit = 6,
    /// Interrupted by a signal.
    Interrupted = 130,
}

#[derive(Debug, Parser)]
#[command(
    name = "coordinator",
    about = "Coordinator of a PPC robot fleet",
    version
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Debug, Subcommand)]
enum Cmd {
    /// Run a fleet: serve configs, spawn (or wait for) the nodes, start, watch, summarise.
    Run(run::RunArgs),
    /// Validate a manifest and print its feasibility report and start check; exit 0 feasible,
    /// 3 infeasible or a start outside its funnel, 2 invalid,
    /// 4 declared bounds optimistic (with --estimate-bounds).
    Check(check::CheckArgs),
    /// The paper's comparison table: bounded PPC vs classic PPC, PID and MPC, in process.
    Compare(compare_cmd::CompareArgs),
    /// Recompute a run's summary from its recording; plots; compare two runs.
    Analyze(analyze_cmd::AnalyzeArgs),
    /// Rewrite a recording left by a killed recorder with a proper summary.
    Recover(analyze_cmd::RecoverArgs),
    /// Write a recording out plainly, as the reader reads it: per robot
    /// `<robot>/{state,cmd,telemetry}.jsonl`, `events.jsonl`, `metadata.json`.
    Export(export_cmd::ExportArgs),
    /// Print, per host of the manifest's [deploy] section, the commands to start there (and
    /// write systemd unit instances with --systemd DIR).
    Plan(plan_cmd::PlanArgs),
    /// Republish a recorded run on Zenoh with its original timing, under a fleet name of
    /// its own (never on a live fleet's keys).
    Replay(replay_cmd::ReplayArgs),
    /// Record a fleet this coordinator does not run (a replay, or another coordinator's
    /// run) into DIR/run.mcap and DIR/summary.json.
    Record(replay_cmd::RecordArgs),
    /// A soak run's figures from its folder (faults' safe-stop latency and resumption,
    /// every recorded state's consistency, memory, drops); exit 1 when the check fails.
    SoakReport(soak_cmd::SoakReportArgs),
}

#[tokio::main]
async fn main() -> std::process::ExitCode {
    // a Foxglove viewer that leaves without closing its socket is not the run's error: the
    // server's per-client poller would log one line per message still queued for it
    node_runtime::node::init_tracing("warn,foxglove::websocket::connected_client::poller=off");
    let cli = Cli::parse();
    let shutdown = Shutdown::new();
    shutdown.on_signals();
    let code = match cli.cmd {
        Cmd::Run(a) => run::run(a, shutdown).await,
        Cmd::Check(a) => check::check(a),
        Cmd::Compare(a) => compare_cmd::compare_cmd(a),
        Cmd::Analyze(a) => analyze_cmd::analyze_cmd(a),
        Cmd::Recover(a) => analyze_cmd::recover_cmd(a),
        Cmd::Export(a) => export_cmd::export_cmd(a),
        Cmd::Plan(a) => plan_cmd::plan_cmd(a),
        Cmd::Replay(a) => replay_cmd::replay_cmd(a, shutdown).await,
        Cmd::Record(a) => replay_cmd::record_cmd(a, shutdown).await,
        Cmd::SoakReport(a) => soak_cmd::soak_report_cmd(a),
    };
    match code {
        Ok(c) => std::process::ExitCode::from(c as u8),
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::from(ExitCode::Failed as u8)
        }
    }
}
