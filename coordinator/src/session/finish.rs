//! Step 6, finishing: the monitors closed, the nodes' reports awaited, the recording
//! finished and checked for completeness; then the summary printed and written, the plots
//! drawn, and the verdict's exit.

use std::path::Path;
use std::time::{Duration, Instant};

use protocol::{EventMsg, RunMsg, WireMessage};

use super::ending::{exit_of, RunExit};
use super::events::publish_events;
use super::plots::plots_of;
use super::pump::{PumpEnd, Watch};
use super::recording::report_completeness;
use super::serve::Served;
use super::start::Started;
use super::{RunError, RunSession};
use crate::histogram::LatencyHistogram;
use crate::live_view::LiveView;
use crate::record::RecordStats;
use crate::run_summary::RunSummary;
use crate::summary::{table as summary_table, Percentiles, RobotStats};
use crate::verdict::RobotVerdict;

/// What a finished run leaves for its summary.
#[derive(Debug)]
pub struct Finished {
    /// Every robot's statistics.
    pub stats: Vec<RobotStats>,
    /// Whether the run was attached to.
    pub attached: bool,
    /// Payloads that did not decode.
    pub rejected: u64,
    /// From the start of the watch to its end (s).
    pub wall_time_s: f64,
    /// The fleet's state → command round trip.
    pub fleet_rtt: Option<Percentiles>,
    /// Robot-steps seen.
    pub steps: u64,
    /// The recording's counts.
    pub recording: Option<RecordStats>,
    /// The monitors' closed events.
    pub events: Vec<EventMsg>,
    /// Closed events not kept in the list.
    pub events_not_listed: u64,
    /// Messages the monitor's queue dropped.
    pub tracker_lost: u64,
}

/// How the watch ended.
#[derive(Debug)]
pub enum Outcome {
    /// Every robot reached its last tick.
    Finished(Box<Finished>),
    /// Interrupted by a signal.
    Interrupted,
}

/// The trackers' end-of-run figures.
fn finished_of(watch: &mut Watch<'_>, attached: bool, wall_time_s: f64) -> Finished {
    let mut pooled = LatencyHistogram::default();
    for t in watch.trackers.values() {
        pooled.merge(t.rtts());
    }
    let events: Vec<EventMsg> = watch
        .trackers
        .values()
        .flat_map(|t| t.monitor.closed_events())
        .collect();
    let events_not_listed = watch
        .trackers
        .values()
        .map(|t| t.monitor.closed_not_kept)
        .sum();
    let stats: Vec<RobotStats> = watch.trackers.values_mut().map(|t| t.finish()).collect();
    let steps = stats.iter().map(|s| s.ticks_seen).sum();
    Finished {
        stats,
        attached,
        rejected: watch.rejects.total(),
        wall_time_s,
        fleet_rtt: pooled.percentiles(),
        steps,
        recording: None,
        events,
        events_not_listed,
        tracker_lost: 0,
    }
}

impl RunSession {
    /// After the watch: `Stop` when interrupted, the monitors' closing events, the nodes'
    /// reports, the recording finished and checked.
    pub async fn finish(
        &self,
        served: &Served,
        started: Started,
        (mut watch, viz): (Watch<'_>, Option<crate::foxglove::Viz>),
        interrupted: bool,
        wall_time_s: f64,
    ) -> Result<Outcome, RunError> {
        let run_id = started.run_id;
        let mut closing = Vec::new();
        for t in watch.trackers.values_mut() {
            closing.extend(t.close_monitors());
        }
        publish_events(served, &closing, &self.lines).await;
        watch.offer_events(&closing);
        if !interrupted && started.recorder.is_some() {
            started.reports.wait_for_all(&self.fleet, run_id).await;
        }
        // let the last messages (and our own closing events) reach the recorder
        tokio::time::sleep(Duration::from_millis(300)).await;
        watch.take_viz();
        super::viz::finish_viz(viz).await;
        drop(started.rec_subs);
        let mut recording = match started.recorder {
            Some(r) => Some(
                tokio::task::spawn_blocking(move || r.finish())
                    .await
                    .map_err(|_| RunError::Failed("recorder thread".into()))??,
            ),
            None => None,
        };
        if let (Some(rec), false) = (&mut recording, interrupted) {
            let ids: Vec<String> = self.fleet.robots.iter().map(|r| r.id.clone()).collect();
            let c = crate::record::published::check(rec, &started.reports.got(), run_id, &ids);
            report_completeness(&c);
            rec.completeness = Some(c);
        }
        if interrupted {
            return Ok(Outcome::Interrupted);
        }
        let mut f = finished_of(&mut watch, started.attached, wall_time_s);
        f.recording = recording;
        Ok(Outcome::Finished(Box::new(f)))
    }

    /// Pumps a started run to its end and finishes it.
    pub async fn watch_run(
        &self,
        served: &Served,
        feed: &mut super::traffic::TrafficFeed,
        started: Started,
    ) -> Result<Outcome, RunError> {
        let stall = self.opts.stall_timeout;
        let viz = super::viz::start_viz(&self.opts, &self.fleet, started.recorder.as_ref())?;
        let robots = self.fleet.robots.len();
        let view = LiveView::open(self.lines.clone(), self.tty, robots);
        let mut watch = Watch::new(&self.fleet, started.run_id, stall, view)
            .with_viz(viz.as_ref().and_then(|v| v.input()));
        let run_started = Instant::now();
        let end = watch.pump(served, feed, &self.shutdown).await;
        watch.close_view(served);
        let end = match end {
            Ok(end) => end,
            Err(e) => {
                watch.take_viz();
                super::viz::finish_viz(viz).await;
                return Err(e);
            }
        };
        if end == PumpEnd::Stopped {
            let (_, t) = served.status.run_and_t();
            self.print_line(&format!(
                "stop requested (ppc stop): run {} ends at t = {t:.3} s",
                started.run_id
            ));
        }
        let interrupted = end == PumpEnd::Interrupted;
        if end != PumpEnd::Finished {
            let _ = served
                .run_pub
                .put(
                    RunMsg::Stop {
                        run_id: started.run_id,
                    }
                    .encode(),
                )
                .await;
        }
        let wall_time_s = run_started.elapsed().as_secs_f64();
        self.finish(served, started, (watch, viz), interrupted, wall_time_s)
            .await
    }

    /// The run's `summary.json`.
    pub fn summary(&self, run_id: u64, f: &Finished, verdicts: &[RobotVerdict]) -> RunSummary {
        let (fleet, run) = (&self.fleet, &self.fleet.manifest.run);
        RunSummary {
            fleet: fleet.name().to_string(),
            run_id,
            mode: run.mode,
            ticks: run.ticks(),
            dt: run.dt,
            attached: f.attached,
            robots: f.stats.clone(),
            feasibility: self.feas.clone(),
            rejected_payloads: f.rejected,
            wall_time_s: f.wall_time_s,
            robot_steps_per_s: f.steps as f64 / f.wall_time_s.max(1e-9),
            fleet_rtt: f.fleet_rtt,
            recording: f.recording.clone(),
            events: f.events.clone(),
            events_not_listed: f.events_not_listed,
            coordinator_usage: node_runtime::node::process_usage("self"),
            tracker_lost: f.tracker_lost,
            verdicts: verdicts.to_vec(),
        }
    }

    /// Prints the summary, the verdicts and the recording's counts; writes summary.json and
    /// the plots into `out`; the exit the verdicts call for.
    pub fn report(&self, run_id: u64, f: &Finished) -> Result<RunExit, RunError> {
        println!("{}", summary_table(&f.stats));
        println!("{}", crate::summary::q_level::table(&f.stats));
        let ticks = self.fleet.manifest.run.ticks();
        let verdicts = crate::verdict::verdicts(&f.stats, &self.fleet.robots, &self.feas, ticks);
        println!("{}", crate::verdict::table(&verdicts));
        if let Some(rs) = &f.recording {
            println!("{}", rs.table());
        }
        if let Some(dir) = &self.opts.out {
            let path = self.summary(run_id, f, &verdicts).write(dir)?;
            eprintln!("wrote {}", path.display());
            if !self.opts.no_plots {
                write_plots(f.recording.as_ref(), dir);
            }
        }
        let exit = exit_of(self.opts.verdict, &verdicts);
        if exit == RunExit::GuaranteeBroken {
            eprintln!(
                "a robot broke its guarantee: exit status 5 (--verdict report only prints it)"
            );
        }
        Ok(exit)
    }
}

/// Draws the plots of the recording (its split files read after the first) into
/// `dir/plots` (a failure is printed, not fatal).
fn write_plots(recording: Option<&RecordStats>, dir: &Path) {
    let Some(first) = recording.and_then(|rs| rs.files.first()) else {
        return;
    };
    let plots = dir.join("plots");
    match plots_of(first, &plots) {
        Ok(files) => eprintln!(
            "wrote {} plot file(s) into {}",
            files.len(),
            plots.display()
        ),
        Err(e) => eprintln!("plots: {}", super::error::chain(&e)),
    }
}
