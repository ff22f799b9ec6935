//! `coordinator record`: recording a fleet this coordinator does not run — a replay, or a
//! fleet another coordinator runs — into the same MCAP as `coordinator run --out` writes
//! (channels, JSON, the `ppc.fleet`, `ppc.robots` and `ppc.feasibility` metadata, so
//! `coordinator analyze` reads it), from its `Start` marker (or, joining late, the status
//! queryable's run) until its `Stop`, `--duration` or Ctrl-C; then `summary.json`.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

use node_runtime::node::{fetch_configs, Shutdown};
use node_runtime::zenoh_args::CommonArgs;
use protocol::{FleetKeys, Mode, RobotConfig, RunMsg};
use tokio::sync::mpsc::UnboundedReceiver;

use super::error::zerr;
use super::sink::{subscribe, Sink};
use super::ReplayError;
use crate::analyze::meta;
use crate::record::{Compression, RecordStats, Recorder, RecorderOptions};
use crate::run_summary::RunSummary;

/// What `coordinator record` is asked to do.
#[derive(Debug, Clone)]
pub struct FleetRecordOptions {
    /// The fleet to record.
    pub fleet: String,
    /// Where `run.mcap` and `summary.json` go.
    pub out: PathBuf,
    /// Stop this long after the run started, if its `Stop` has not come.
    pub duration: Option<Duration>,
    /// Give up when no run started within this long (none: wait until Ctrl-C).
    pub wait: Option<Duration>,
    /// How long to go on after the `Stop`, for messages still in flight.
    pub linger: Duration,
    /// Chunk compression.
    pub compression: Compression,
    /// Zenoh settings.
    pub zenoh: CommonArgs,
}

/// How the recording ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ended {
    /// The run's `Stop`.
    Stop,
    /// `--duration` passed.
    Duration,
    /// Ctrl-C.
    Interrupted,
}

/// A finished recording of a fleet.
#[derive(Debug, Clone)]
pub struct FleetRecording {
    /// The file written.
    pub file: PathBuf,
    /// The run recorded.
    pub run_id: u64,
    /// How it ended.
    pub ended: Ended,
    /// The recorder's counts.
    pub stats: RecordStats,
    /// Payloads dropped before the run started (too many held).
    pub dropped_early: u64,
}

/// The run found: (id, mode, ticks, whether it was in progress already).
type Run = (u64, Option<Mode>, u64, bool);

/// Records fleet `opts.fleet`; `None` when no run started (within `opts.wait`, or before
/// Ctrl-C).
pub async fn record_fleet(
    opts: &FleetRecordOptions,
    shutdown: &Shutdown,
) -> Result<Option<FleetRecording>, ReplayError> {
    let keys = FleetKeys::new(&opts.fleet).map_err(|e| ReplayError::BadName {
        name: opts.fleet.clone(),
        message: e.to_string(),
    })?;
    std::fs::create_dir_all(&opts.out).map_err(|source| ReplayError::Io {
        path: opts.out.clone(),
        source,
    })?;
    let session = zenoh::open(opts.zenoh.to_config()?)
        .await
        .map_err(zerr("opening the Zenoh session"))?;
    let sink = Arc::new(Sink::default());
    let (subs, mut runs) = subscribe(&session, &keys, sink.clone()).await?;
    eprintln!(
        "record: subscribed to fleet {}; waiting for its run",
        opts.fleet
    );
    let Some(run) = wait_start(&session, &keys, &mut runs, opts.wait, shutdown).await else {
        return Ok(None);
    };
    let secs = 10.0;
    let configs = fetch_configs(
        &session,
        &keys,
        None,
        Duration::from_secs_f64(secs),
        shutdown,
    )
    .await
    .map_err(|_| ReplayError::NoConfigs {
        fleet: opts.fleet.clone(),
        secs,
    })?;
    let file = opts.out.join("run.mcap");
    let recorder = Recorder::start(&file, &opts.fleet, recorder_options(opts, &configs, run)?)?;
    sink.go_live(recorder.input());
    eprintln!(
        "record: recording run {} of fleet {} into {}",
        run.0,
        opts.fleet,
        file.display()
    );
    let started = Instant::now();
    let ended = wait_end(&mut runs, run.0, opts.duration, shutdown).await;
    if ended == Ended::Stop {
        tokio::time::sleep(opts.linger).await;
    }
    sink.close();
    drop(subs);
    let stats = tokio::task::spawn_blocking(move || recorder.finish())
        .await
        .map_err(|_| crate::record::RecordError::Thread)??;
    let _ = session.close().await;
    let rec = FleetRecording {
        file,
        run_id: run.0,
        ended,
        stats,
        dropped_early: sink.dropped(),
    };
    write_summary(opts, &configs, run, &rec, started.elapsed().as_secs_f64())?;
    Ok(Some(rec))
}

/// Waits for the run's `Start`, or finds it in progress on the status queryable.
async fn wait_start(
    session: &zenoh::Session,
    keys: &FleetKeys,
    runs: &mut UnboundedReceiver<RunMsg>,
    wait: Option<Duration>,
    shutdown: &Shutdown,
) -> Option<Run> {
    let until = wait.map(|w| tokio::time::Instant::now() + w);
    let mut poll = tokio::time::interval(Duration::from_secs(1));
    loop {
        let give_up = async {
            match until {
                Some(u) => tokio::time::sleep_until(u).await,
                None => std::future::pending().await,
            }
        };
        tokio::select! {
            m = runs.recv() => match m {
                Some(RunMsg::Start { run_id, mode, ticks, .. }) => {
                    return Some((run_id, Some(mode), ticks, false))
                }
                Some(RunMsg::Stop { .. }) => {}
                None => return None,
            },
            _ = poll.tick() => {
                if let Some(run_id) = running_run(session, keys).await {
                    return Some((run_id, None, 0, true));
                }
            }
            _ = give_up => return None,
            _ = shutdown.wait() => return None,
        }
    }
}

/// The run id the status queryable reports as running.
async fn running_run(session: &zenoh::Session, keys: &FleetKeys) -> Option<u64> {
    let replies = session
        .get(keys.status())
        .timeout(Duration::from_millis(500))
        .await
        .ok()?;
    while let Ok(r) = replies.recv_async().await {
        let Ok(s) = r.result() else { continue };
        let v: serde_json::Value = serde_json::from_slice(&s.payload().to_bytes()).ok()?;
        let id = v["run_id"].as_u64().filter(|id| *id > 0);
        if v["phase"] == "running" && id.is_some() {
            return id;
        }
    }
    None
}

/// Waits for run `run_id`'s `Stop`, `duration`, or `shutdown`.
async fn wait_end(
    runs: &mut UnboundedReceiver<RunMsg>,
    run_id: u64,
    duration: Option<Duration>,
    shutdown: &Shutdown,
) -> Ended {
    let until = duration.map(|d| tokio::time::Instant::now() + d);
    loop {
        let time_up = async {
            match until {
                Some(u) => tokio::time::sleep_until(u).await,
                None => std::future::pending().await,
            }
        };
        tokio::select! {
            m = runs.recv() => match m {
                Some(RunMsg::Stop { run_id: id }) if id == run_id => return Ended::Stop,
                Some(_) => {}
                None => return Ended::Interrupted,
            },
            _ = time_up => return Ended::Duration,
            _ = shutdown.wait() => return Ended::Interrupted,
        }
    }
}

/// The recorder's options with the metadata `coordinator run` writes: the fleet (its
/// manifest is not on the wire: empty), every robot's config, their feasibility report.
fn recorder_options(
    opts: &FleetRecordOptions,
    configs: &[RobotConfig],
    (run_id, mode, _, _): Run,
) -> Result<RecorderOptions, ReplayError> {
    let mode = mode
        .or(configs.first().map(|c| c.run.mode))
        .unwrap_or_default();
    let fleet_meta: BTreeMap<String, String> = [
        ("name", opts.fleet.clone()),
        (
            "source",
            format!("coordinator record --fleet {}", opts.fleet),
        ),
        ("manifest", String::new()),
        ("run_id", run_id.to_string()),
        ("mode", format!("{mode:?}").to_lowercase()),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v))
    .collect();
    let robots = configs
        .iter()
        .map(|c| {
            (
                c.id.clone(),
                String::from_utf8_lossy(&protocol::WireMessage::encode(c)).to_string(),
            )
        })
        .collect();
    let feas: Vec<_> = configs
        .iter()
        .filter_map(crate::feasibility::robot_feasibility)
        .collect();
    let feasibility = BTreeMap::from([("json".to_string(), serde_json::to_string(&feas)?)]);
    Ok(RecorderOptions {
        compression: opts.compression,
        metadata: vec![
            (meta::FLEET.into(), fleet_meta),
            (meta::ROBOTS.into(), robots),
            (meta::FEASIBILITY.into(), feasibility),
        ],
        ..RecorderOptions::default()
    })
}

/// `summary.json` from the written file's analysis (robots, events, verdicts), the configs'
/// feasibility report and the recorder's counts.
fn write_summary(
    opts: &FleetRecordOptions,
    configs: &[RobotConfig],
    (run_id, mode, ticks, attached): Run,
    rec: &FleetRecording,
    wall_time_s: f64,
) -> Result<(), ReplayError> {
    let a = crate::session::plots::load(&rec.file)?;
    let (cfg_mode, cfg_ticks, dt) = configs.first().map_or((Mode::default(), 0, 0.0), |c| {
        (c.run.mode, c.run.ticks(), c.run.dt)
    });
    let steps: u64 = a.robots.iter().map(|r| r.ticks_seen).sum();
    let ticks = if ticks > 0 { ticks } else { cfg_ticks };
    let feasibility: Vec<_> = configs
        .iter()
        .filter_map(crate::feasibility::robot_feasibility)
        .collect();
    let verdicts = crate::verdict::verdicts(&a.robots, configs, &feasibility, ticks);
    let summary = RunSummary {
        fleet: opts.fleet.clone(),
        run_id,
        mode: mode.unwrap_or(cfg_mode),
        ticks,
        dt,
        attached,
        robots: a.robots,
        feasibility,
        rejected_payloads: rec.stats.total().rejected,
        wall_time_s,
        robot_steps_per_s: steps as f64 / wall_time_s.max(1e-9),
        fleet_rtt: None,
        recording: Some(rec.stats.clone()),
        events: a.events,
        events_not_listed: 0,
        coordinator_usage: None,
        tracker_lost: 0,
        verdicts,
    };
    summary.write(&opts.out)?;
    Ok(())
}
