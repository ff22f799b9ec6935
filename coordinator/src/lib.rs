//! # ppc-coordinator: the fleet's coordinator library
//!
//! ## Layout
//!
//! * [`analyze`]: a run's summary recomputed from its recording alone, and its plots' data.
//! * [`export`]: `coordinator export`, a recording written out plainly (JSON lines per robot
//!   and channel, the metadata) as the Rust reader reads it.
//! * [`bench`](mod@bench): `fleet-bench`'s per-process figures (CPU, memory, threads, growth).
//! * [`batch`]: robot traffic for the trackers: per-robot payloads, batches decoded once.
//! * [`fuzzing`]: fuzz targets of every decoder (wire, recorder, manifest) and a bounded
//!   mutation driver for the test suite (`fuzz/` runs them under libFuzzer).
//! * [`compare`]: the paper's comparison table (bounded law vs classic PPC, PID, MPC).
//! * [`hops`]: the loop's latency budget hop by hop, from the nodes' trace files.
//! * [`histogram`]: constant-memory latency histograms (percentiles within 0.8 %).
//! * [`fleet`]: manifest loading and validation (every problem at once, by robot and field).
//! * [`flood`]: floods against the router in phases, and each phase's cost to the loop.
//! * [`feasibility`]: the fleet's feasibility report as a table and JSON.
//! * [`sampled`]: the sampled-data condition per robot (the velocity stage's gain from the
//!   plant over the reference's tube) and its remedy, funnel floors raised to q_min.
//! * [`joint_limits`]: v̄ and τ̄ against each joint's velocity and torque limits.
//! * [`model_bounds`]: m̲, m̲_i, V_M estimated from the plant models, against the manifest.
//! * [`summary`]: per-robot run statistics from state and commands (a shadow law, not the
//!   controllers' telemetry).
//! * [`monitor`]: edge-triggered runtime monitors (funnels, input bound, ā_r, d̄, stale, deadlines).
//! * [`record`]: the MCAP recorder, lenient reader and recovery.
//! * [`scene`]: the fleet in 3D as pure geometry (each link's frame, reference paths, the
//!   robots' base offsets).
//! * [`foxglove`](mod@foxglove): the live Foxglove server and the recording's 3D channels
//!   (docs/foxglove.md).
//! * [`preflight`]: before a realtime run, whether this machine keeps the period (tick
//!   wake-ups, Zenoh round trips) and which period would.
//! * [`rate_window`]: the control period as a design parameter, per robot: from dt_min (what
//!   the preflight found this machine holds) to dt_max (what the sampled loop allows).
//! * [`sim`]: the in-process closed-loop simulator (same law and plant code as the nodes).
//! * [`soak`]: `coordinator soak-report`: a soak folder's figures (faults' safe-stop latency
//!   and resumption, every recorded state's consistency, memory per process, drops).
//! * [`scenario`]: the paper's runs as ready-made configurations.
//! * [`start_funnel`]: the premise |e(0)| < ρ(0) at t = 0, per robot, axis and stage
//!   (`check` and `run` refuse a start outside its funnel unless `--allow-outside-funnel`).
//! * [`seq_window`]: ticks already seen (commands counted once per tick).
//! * [`acl`]: least-privilege access control per node and robot from `[deploy]` (common
//!   names, the router's ACL, the nodes' client configs).
//! * [`plan`]: `coordinator plan`: per host, the processes of a multi-host run and their
//!   systemd unit instances.
//! * [`verdict`]: a run's verdict per robot (funnels, input bound, deadline budget, safe
//!   stops) and the exit status when a promise broke.
//! * [`plot`]: PNG/SVG figures of a recorded run (funnels, bounds, task space) and comparisons,
//!   one file per part (style, rendering, data preparation, legends, panels, figures, laws).
//! * [`run_summary`]: `summary.json` as a type ([`run_summary::RunSummary`]), written by a
//!   run and read back by fleet-bench and the tests.
//! * [`series`]: one robot's recorded time series, collected by the summary, drawn by the plots.
//! * [`session`]: `coordinator run` as a library: a [`session::RunSession`] and its steps
//!   (serve configs, spawn the nodes, wait for them, attach or start, pump, finish).
//! * [`replay`]: `coordinator replay` (a recording republished on Zenoh with its timing)
//!   and `coordinator record` (a fleet this coordinator does not run, recorded from the wire).
//! * [`live_view`]: the run's live terminal view on ratatui (an inline viewport with the
//!   progress and the per-robot table; lines printed above it through a [`live_view::LineSink`]).
//! * [`tui`]: the per-robot table and its scrolling, shared by the live view and `ppc top`.
//! * [`client`]: the fleet CLI `ppc` as a library (status, top, events, echo, hz, stop), one
//!   module per command.
//!
//! The `coordinator` binary (`src/bin/coordinator/`) wraps these: `run` and `check`; the `ppc`
//! binary (`src/bin/ppc/`) wraps [`client`].

pub mod acl;
pub mod analyze;
pub mod batch;
pub mod bench;
pub mod client;
pub mod compare;
pub mod export;
pub mod feasibility;
pub mod fleet;
pub mod flood;
pub mod foxglove;
pub mod fuzzing;
pub mod histogram;
pub mod hops;
pub mod joint_limits;
pub mod live_view;
pub mod model_bounds;
pub mod monitor;
pub mod plan;
pub mod plot;
pub mod preflight;
pub mod rate_window;
pub mod record;
pub mod replay;
pub mod run_summary;
pub mod sampled;
pub mod scenario;
pub mod scene;
pub mod seq_window;
pub mod series;
pub mod session;
pub mod sim;
pub mod soak;
pub mod start_funnel;
pub mod summary;
pub mod tui;
pub mod verdict;
