//! `coordinator run`: its flags, converted into the library's
//! [`RunOptions`](coordinator::session::RunOptions); the run itself is
//! [`coordinator::session`].

use std::path::PathBuf;

use coordinator::session::{self, RunExit, RunOptions};
use node_runtime::node::Shutdown;
use node_runtime::zenoh_args::CommonArgs;
use protocol::Mode;

use crate::run_values::{CompressionArg, Pin, TimeMode, VerdictMode};
use crate::ExitCode;

/// `coordinator run` arguments.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// The fleet manifest (default: the embedded demo fleet).
    pub manifest: Option<PathBuf>,
    /// Do not spawn local nodes: wait for nodes started elsewhere.
    #[arg(long)]
    pub no_spawn: bool,
    /// Write run.mcap, summary.json and plots into this folder.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Refuse to start (exit 3) when a robot is infeasible, or when the period is outside a
    /// robot's rate window: shorter than this machine holds for its loop (the realtime
    /// preflight), or longer than its sampled loop allows (`check`'s dt_max).
    #[arg(long)]
    pub strict: bool,
    /// Start even when some robot's initial error is outside its funnel (|e(0)| ≥ ρ(0) on
    /// some axis, position or velocity stage), with a warning; refused (exit 3) without it.
    #[arg(long)]
    pub allow_outside_funnel: bool,
    /// Where the controller and plant-sim binaries are (default: next to this one).
    #[arg(long)]
    pub bin_dir: Option<PathBuf>,
    /// Override the manifest's time mode.
    #[arg(long, value_enum)]
    pub time_mode: Option<TimeMode>,
    /// Override the manifest's duration (s).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Override the manifest's period dt (s).
    #[arg(long)]
    pub dt: Option<f64>,
    /// Raise each funnel floor q that lets its sampled loop stop contracting within the run
    /// to the floor that keeps it (1.1 × q_min of `check`'s sampled-data table); the raised
    /// values are printed, served to the nodes and recorded.
    #[arg(long)]
    pub sampled_floor: bool,
    /// How long to wait for every node to be alive (s).
    #[arg(long, default_value_t = 60.0)]
    pub alive_timeout: f64,
    /// Abort when no robot makes progress for this long (s).
    #[arg(long, default_value_t = 30.0)]
    pub stall_timeout: f64,
    /// Chunk compression of the recording.
    #[arg(long, value_enum, default_value_t = CompressionArg::Zstd)]
    pub compression: CompressionArg,
    /// Start a new recording file after this many bytes.
    #[arg(long)]
    pub split_size: Option<u64>,
    /// Start a new recording file after this many seconds (0: one file). The MCAP writer
    /// keeps every chunk's index in memory until its file is finished, so one file of a long
    /// run grows the recorder without bound; a new file every two minutes bounds it
    /// (docs/fleet-scale.md, "Recorder memory"). `analyze`, `export` and the Python
    /// `read_run` read the split files as one run.
    #[arg(long, default_value_t = coordinator::record::writer::DEFAULT_SPLIT_DURATION.as_secs_f64())]
    pub split_duration: f64,
    /// Recorder queue capacity (messages); when full, messages are dropped and counted.
    #[arg(long, default_value_t = 1 << 16)]
    pub record_queue: usize,
    /// What the verdict does: `exit` (default) ends with status 5 when a robot broke its
    /// guarantee; `report` only prints it.
    #[arg(long, value_enum, default_value_t = VerdictMode::Exit)]
    pub verdict: VerdictMode,
    /// Skip the realtime preflight (about a second of probing the tick timer and, for
    /// robots with a controller process, Zenoh's round trip, before the nodes start).
    #[arg(long)]
    pub no_preflight: bool,
    /// CPU placement of a realtime run whose nodes this coordinator spawns: `loop` keeps
    /// the loop's processes (plant-sim and controller) on one CPU and this coordinator on the
    /// others, when there are at least two; `auto` (default) does so when some robot has a
    /// controller process (with every law in its plant it changes nothing measurable); `off`
    /// leaves it to the OS. docs/realtime.md has the figures.
    #[arg(long, value_enum, default_value_t = Pin::Auto)]
    pub pin: Pin,
    /// Keep this coordinator's threads on these CPUs (comma-separated ids), whoever started
    /// the nodes (what `fleet-bench` passes); overrides `--pin`'s choice for the coordinator.
    #[arg(long, value_delimiter = ',')]
    pub cpus: Vec<usize>,
    /// Skip the plots at the end of the run.
    #[arg(long)]
    pub no_plots: bool,
    /// Serve the run to Foxglove (WebSocket, subprotocol foxglove.sdk.v1) on HOST:PORT:
    /// states, commands, telemetry and events on their fleet keys, the robots in 3D
    /// (docs/foxglove.md).
    #[arg(long, num_args = 0..=1, default_missing_value = coordinator::foxglove::DEFAULT_ADDR, value_name = "ADDR")]
    pub foxglove: Option<String>,
    /// Messages per robot and stream per run-time second, live and in the recording's 3D
    /// channels (0: no view at all, the recording without its 3D channels).
    #[arg(long, default_value_t = coordinator::foxglove::DEFAULT_HZ)]
    pub foxglove_hz: f64,
    /// Zenoh flags.
    #[command(flatten)]
    pub zenoh: CommonArgs,
}

impl From<RunArgs> for RunOptions {
    fn from(a: RunArgs) -> RunOptions {
        RunOptions {
            manifest: a.manifest,
            no_spawn: a.no_spawn,
            out: a.out,
            strict: a.strict,
            allow_outside_funnel: a.allow_outside_funnel,
            bin_dir: a.bin_dir,
            time_mode: a.time_mode.map(Mode::from),
            duration: a.duration,
            dt: a.dt,
            sampled_floor: a.sampled_floor,
            alive_timeout: a.alive_timeout,
            stall_timeout: a.stall_timeout,
            compression: a.compression.into(),
            split_size: a.split_size,
            split_duration: Some(a.split_duration).filter(|d| *d > 0.0),
            record_queue: a.record_queue,
            verdict: a.verdict.into(),
            no_preflight: a.no_preflight,
            pin: a.pin.into(),
            cpus: a.cpus,
            no_plots: a.no_plots,
            foxglove: a.foxglove,
            foxglove_hz: a.foxglove_hz,
            zenoh: a.zenoh,
            node_log_sink: None,
        }
    }
}

/// Runs the fleet; the process's exit code.
pub async fn run(args: RunArgs, shutdown: Shutdown) -> anyhow::Result<ExitCode> {
    Ok(match session::run(args.into(), shutdown).await? {
        RunExit::Ok => ExitCode::Ok,
        RunExit::Invalid => ExitCode::Invalid,
        RunExit::Infeasible => ExitCode::Infeasible,
        RunExit::GuaranteeBroken => ExitCode::GuaranteeBroken,
        RunExit::Interrupted => ExitCode::Interrupted,
    })
}
