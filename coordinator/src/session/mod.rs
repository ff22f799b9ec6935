//! # A fleet run, step by step (`coordinator run`)
//!
//! [`run`] drives a [`RunSession`] through its steps, one module each:
//!
//! 0. [`prepare`]: the fleet with the overrides, its feasibility report, `strict`; then
//!    [`rate`]: the realtime preflight and each robot's rate window (`strict` refuses a
//!    period outside one).
//! 1. [`serve`]: the Zenoh session, every robot's config, the status queryable
//!    ([`status`]), the events and run publishers; the monitors' traffic ([`traffic`]).
//! 2. [`launch`]: the CPU placement, the local nodes ([`spawn`];
//!    their output to files or forwarded, [`node_logs`]).
//! 3. [`alive`]: waiting for every node's liveliness token ([`nodes`]).
//! 4. [`start`]: attaching to a run in progress or starting one; the recorder
//!    ([`recording`]) and the feasibility flags ([`events`]).
//!    The Foxglove view ([`viz`]) starts with the run when it is served or recorded.
//! 5. [`pump`]: the watch loop ([`pump::Watch`]): traffic into the trackers, node events,
//!    stale robots, stalls ([`stall`]), the status, the live view
//!    ([`crate::live_view`]), the end condition ([`ending`]).
//! 6. [`finish`]: closing events, the nodes' reports, the recording's completeness, the
//!    summary ([`crate::run_summary::RunSummary`]), the plots ([`plots`]) and the exit.
//!
//! Errors are [`RunError`]s ([`error`]); options are plain [`RunOptions`] ([`options`]).

pub mod alive;
pub mod ending;
pub mod error;
pub mod events;
pub mod finish;
pub mod launch;
pub mod node_logs;
pub mod nodes;
pub mod options;
pub mod plots;
pub mod prepare;
pub mod pump;
pub mod rate;
pub mod recording;
pub mod serve;
pub mod spawn;
pub mod stall;
pub mod start;
pub mod status;
pub mod traffic;
pub mod viz;

use std::io::IsTerminal;
use std::time::Duration;

use node_runtime::node::Shutdown;

use crate::feasibility::RobotFeasibility;
use crate::fleet::Fleet;
use crate::live_view::LineSink;
use crate::sampled::RobotSampled;

pub use ending::RunExit;
pub use error::RunError;
pub use finish::Outcome;
pub use options::{Pin, RunOptions, VerdictMode};

use serve::Served;
use traffic::TrafficFeed;

/// One run of a fleet: its options, the fleet as run, its feasibility report.
pub struct RunSession {
    opts: RunOptions,
    fleet: Fleet,
    feas: Vec<RobotFeasibility>,
    /// Each robot's sampled-data condition at the run's period (bounds its rate from above).
    sampled: Vec<RobotSampled>,
    shutdown: Shutdown,
    /// Whether stderr is a terminal (the live view redraws in place).
    tty: bool,
    /// Where the run's lines go (above the live view while it is on).
    lines: LineSink,
}

/// Runs a fleet as `opts` say, until it finishes or `shutdown` triggers.
pub async fn run(opts: RunOptions, shutdown: Shutdown) -> Result<RunExit, RunError> {
    match RunSession::prepare(opts, shutdown)? {
        Ok(session) => session.run().await,
        Err(exit) => Ok(exit),
    }
}

impl RunSession {
    /// A session of `fleet` (overrides applied) with its feasibility report and sampled-data
    /// conditions.
    pub fn new(
        opts: RunOptions,
        fleet: Fleet,
        feas: Vec<RobotFeasibility>,
        sampled: Vec<RobotSampled>,
        shutdown: Shutdown,
    ) -> RunSession {
        let mut opts = opts;
        let lines = LineSink::default();
        let above = lines.clone();
        opts.node_log_sink
            .get_or_insert_with(|| node_logs::NodeLogSink::new(move |l| above.print(l)));
        RunSession {
            opts,
            fleet,
            feas,
            sampled,
            shutdown,
            tty: std::io::stderr().is_terminal(),
            lines,
        }
    }

    /// Where the run's lines go: above the live view while it is on a terminal, else to
    /// stderr. A clone can be handed to anything that prints during the run (the spawned
    /// nodes' log lines).
    pub fn lines(&self) -> LineSink {
        self.lines.clone()
    }

    /// Prints `line` above the live view (or on stderr when there is none).
    pub fn print_line(&self, line: &str) {
        self.lines.print(line);
    }

    /// The fleet as run.
    pub fn fleet(&self) -> &Fleet {
        &self.fleet
    }

    /// Checks the rate, serves, launches, watches and finishes the run; the nodes are stopped
    /// and reaped whatever happens once they are launched.
    pub async fn run(self) -> Result<RunExit, RunError> {
        if let Some(refused) = self.rate_check().await? {
            return Ok(refused);
        }
        let served = Served::open(&self.opts, &self.fleet).await?;
        let mut feed = TrafficFeed::subscribe(
            &served.session,
            &self.fleet.keys,
            crate::acl::TapScope::of(&self.fleet),
        )
        .await?;
        let mut nodes = launch::launch(&self.opts, &self.fleet, &served.zenoh).await?;
        let result = self.watch(&served, &mut feed).await;
        if let Ok((run_id, _)) = &result {
            let cap = Duration::from_secs(3);
            nodes::stop_nodes(
                &served.session,
                &self.fleet.keys,
                &served.run_pub,
                *run_id,
                cap,
            )
            .await;
        }
        let grace = Duration::from_secs(5);
        tokio::task::spawn_blocking(move || {
            spawn::reap(&mut nodes, grace);
            spawn::report_exits(&mut nodes);
        })
        .await
        .ok();
        let (run_id, mut outcome) = result?;
        if let Outcome::Finished(f) = &mut outcome {
            f.tracker_lost = feed.lost();
            f.rejected += feed.rejects.total();
        }
        feed.rejects.report();
        served.status.done();
        let _ = served.session.close().await;
        match outcome {
            Outcome::Finished(f) => self.report(run_id, &f),
            Outcome::Interrupted => Ok(RunExit::Interrupted),
        }
    }

    /// Attaches or starts, pumps and finishes: the run's id and how it ended (run 0 when
    /// shut down before the nodes were alive).
    async fn watch(
        &self,
        served: &Served,
        feed: &mut TrafficFeed,
    ) -> Result<(u64, Outcome), RunError> {
        let Some(started) = self.attach_or_start(served, feed).await? else {
            return Ok((0, Outcome::Interrupted));
        };
        let run_id = started.run_id;
        Ok((run_id, self.watch_run(served, feed, started).await?))
    }
}
