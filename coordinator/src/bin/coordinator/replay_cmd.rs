//! `coordinator replay` and `coordinator record`: their flags, converted into
//! [`coordinator::replay`]'s options; the work is the library's.

use std::path::PathBuf;
use std::time::Duration;

use coordinator::replay::{self, Ended, FleetRecordOptions, ReplayOptions};
use node_runtime::node::Shutdown;
use node_runtime::zenoh_args::CommonArgs;

use crate::run_values::CompressionArg;
use crate::ExitCode;

/// `coordinator replay` arguments.
#[derive(Debug, clap::Args)]
pub struct ReplayArgs {
    /// The recording (run.mcap; its split files run.1.mcap, … follow it).
    pub file: PathBuf,
    /// Run time per wall time: 2 plays twice as fast; 0 puts everything at once.
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
    /// No waiting between messages (the same as --speed 0).
    #[arg(long)]
    pub as_fast_as_possible: bool,
    /// Put the recorded commands too (robot/<id>/cmd, batch/<plant>/cmd/<controller>).
    #[arg(long)]
    pub commands: bool,
    /// The replay's fleet name (default: <recorded fleet>-replay). Refused when it is the
    /// recorded fleet's own, or a fleet of that name is live.
    #[arg(long)]
    pub fleet: Option<String>,
    /// Wait up to this many seconds for a subscriber on every replayed key before starting.
    #[arg(long, default_value_t = 0.0)]
    pub wait_subscribers: f64,
    /// How long to listen for a live fleet of the replay's name (s).
    #[arg(long, default_value_t = 2.0)]
    pub live_timeout: f64,
    /// Zenoh flags.
    #[command(flatten)]
    pub zenoh: CommonArgs,
}

/// `coordinator record` arguments.
#[derive(Debug, clap::Args)]
pub struct RecordArgs {
    /// The fleet to record (a replay's name, or a fleet another coordinator runs).
    #[arg(long)]
    pub fleet: String,
    /// Where run.mcap and summary.json go.
    #[arg(long)]
    pub out: PathBuf,
    /// Stop this many seconds after the run started, if its Stop has not come.
    #[arg(long)]
    pub duration: Option<f64>,
    /// Give up when no run starts within this many seconds (default: wait until Ctrl-C).
    #[arg(long)]
    pub wait: Option<f64>,
    /// Chunk compression of the recording.
    #[arg(long, value_enum, default_value_t = CompressionArg::Zstd)]
    pub compression: CompressionArg,
    /// Zenoh flags.
    #[command(flatten)]
    pub zenoh: CommonArgs,
}

fn secs(field: &str, s: f64) -> anyhow::Result<Duration> {
    Duration::try_from_secs_f64(s)
        .map_err(|_| anyhow::anyhow!("{field} {s}: not a duration in seconds"))
}

pub async fn replay_cmd(a: ReplayArgs, shutdown: Shutdown) -> anyhow::Result<ExitCode> {
    if !(a.speed.is_finite() && a.speed >= 0.0) {
        anyhow::bail!("--speed {}: must be a finite number ≥ 0", a.speed);
    }
    let opts = ReplayOptions {
        file: a.file,
        speed: if a.as_fast_as_possible { 0.0 } else { a.speed },
        commands: a.commands,
        fleet: a.fleet,
        wait_subscribers: secs("--wait-subscribers", a.wait_subscribers)?,
        live_timeout: secs("--live-timeout", a.live_timeout)?,
        zenoh: a.zenoh,
    };
    let r = replay::replay(&opts, &shutdown).await?;
    let put: u64 = r.put.values().sum();
    eprintln!(
        "replayed {put} message(s) of {} (fleet {}) as fleet {} in {:.2} s",
        opts.file.display(),
        r.recorded_fleet,
        r.fleet,
        r.wall_s
    );
    for (kind, n) in &r.put {
        eprintln!("  {kind:<16} {n:>9}");
    }
    for ((topic, why), n) in &r.skipped {
        eprintln!(
            "  skipped {n} on {topic} ({})",
            serde_json::to_string(why)?.trim_matches('"')
        );
    }
    if r.added_stop {
        eprintln!("  the recording holds the run's Start only: the replay put its Stop at the end");
    }
    if r.unmatched > 0 {
        eprintln!(
            "  {} key(s) had no subscriber when the replay began",
            r.unmatched
        );
    }
    if let Some(why) = &r.truncated {
        eprintln!("  the file ended early ({why}): replayed up to its last complete chunk");
    }
    Ok(if r.interrupted {
        ExitCode::Interrupted
    } else {
        ExitCode::Ok
    })
}

pub async fn record_cmd(a: RecordArgs, shutdown: Shutdown) -> anyhow::Result<ExitCode> {
    let opts = FleetRecordOptions {
        fleet: a.fleet,
        out: a.out,
        duration: a.duration.map(|d| secs("--duration", d)).transpose()?,
        wait: a.wait.map(|w| secs("--wait", w)).transpose()?,
        linger: Duration::from_millis(500),
        compression: a.compression.into(),
        zenoh: a.zenoh,
    };
    let Some(r) = replay::record_fleet(&opts, &shutdown).await? else {
        if shutdown.is_triggered() {
            return Ok(ExitCode::Interrupted);
        }
        anyhow::bail!("fleet {}: no run started (nothing recorded)", opts.fleet);
    };
    print!("{}", r.stats.table());
    let how = match r.ended {
        Ended::Stop => "its Stop",
        Ended::Duration => "--duration",
        Ended::Interrupted => "an interrupt",
    };
    eprintln!(
        "record: run {} of fleet {} recorded into {} until {how}; summary in {}",
        r.run_id,
        opts.fleet,
        r.file.display(),
        opts.out.join("summary.json").display()
    );
    if r.dropped_early > 0 {
        eprintln!(
            "WARNING record: {} message(s) before the run started were dropped",
            r.dropped_early
        );
    }
    Ok(if r.ended == Ended::Interrupted {
        ExitCode::Interrupted
    } else {
        ExitCode::Ok
    })
}
