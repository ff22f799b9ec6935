//! What a run is asked to do: the plain options the `coordinator run` flags convert into.

use std::path::PathBuf;

use node_runtime::zenoh_args::CommonArgs;

use super::node_logs::NodeLogSink;
use crate::record::Compression;

/// The options of one run (`coordinator run`'s flags, without the flag parser).
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// The fleet manifest (none: the embedded demo fleet).
    pub manifest: Option<PathBuf>,
    /// Do not spawn local nodes: wait for nodes started elsewhere.
    pub no_spawn: bool,
    /// Write run.mcap, summary.json and plots into this folder.
    pub out: Option<PathBuf>,
    /// Refuse to start when a robot is infeasible, or its period is outside its rate window.
    pub strict: bool,
    /// Start even when some initial error is outside its funnel (|e(0)| ≥ ρ(0)), with a
    /// warning; by default such a run is refused ([`crate::start_funnel`]).
    pub allow_outside_funnel: bool,
    /// Where the controller and plant-sim binaries are (none: next to this executable).
    pub bin_dir: Option<PathBuf>,
    /// Override the manifest's time mode.
    pub time_mode: Option<protocol::Mode>,
    /// Override the manifest's duration (s).
    pub duration: Option<f64>,
    /// Override the manifest's period dt (s).
    pub dt: Option<f64>,
    /// Raise every funnel floor that lets its sampled loop stop contracting within the run to
    /// the sampling floor ([`crate::fleet::Fleet::raise_sampled_floors`]).
    pub sampled_floor: bool,
    /// How long to wait for every node to be alive (s).
    pub alive_timeout: f64,
    /// Abort when no robot makes progress for this long (s).
    pub stall_timeout: f64,
    /// Chunk compression of the recording.
    pub compression: Compression,
    /// Start a new recording file after this many bytes.
    pub split_size: Option<u64>,
    /// Start a new recording file after this many seconds (`None`: one file; the command
    /// line's default is [`crate::record::writer::DEFAULT_SPLIT_DURATION`]).
    pub split_duration: Option<f64>,
    /// Recorder queue capacity (messages).
    pub record_queue: usize,
    /// What the verdict does.
    pub verdict: VerdictMode,
    /// Skip the realtime preflight.
    pub no_preflight: bool,
    /// CPU placement of a realtime run whose nodes this coordinator spawns.
    pub pin: Pin,
    /// Keep this coordinator's threads on these CPUs (overrides `pin`'s choice for it).
    pub cpus: Vec<usize>,
    /// Skip the plots at the end of the run.
    pub no_plots: bool,
    /// Serve the run to Foxglove on this `HOST:PORT` ([`crate::foxglove`]).
    pub foxglove: Option<String>,
    /// The view's rate: messages per robot and stream per run-time second, live and in the
    /// recording's 3D channels.
    pub foxglove_hz: f64,
    /// Zenoh settings.
    pub zenoh: CommonArgs,
    /// Where the spawned nodes' output lines go without `out` (prefixed with the node's
    /// name; with `out` they go to `out/logs/<node>.log`); `None`: above the session's live
    /// view (`RunSession::lines`).
    pub node_log_sink: Option<NodeLogSink>,
}

/// What the verdict does at the end of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VerdictMode {
    /// End with [`RunExit::GuaranteeBroken`](super::RunExit::GuaranteeBroken) when a robot
    /// broke its guarantee.
    Exit,
    /// Print the verdict only.
    Report,
}

/// Where a realtime run's processes go.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pin {
    /// `Loop` when some robot has a controller process, else `Off`.
    Auto,
    /// The loop's nodes on the last allowed CPU, the coordinator on the others.
    Loop,
    /// Wherever the OS puts them.
    Off,
}
