//! Putting a [`Timeline`] on Zenoh: one publisher per key (reliable, blocking rather than
//! dropping, one priority, so a subscriber receives the messages in the order put), each
//! message at its run time divided by the speed (or at once with speed 0), the status
//! board following.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use node_runtime::node::Shutdown;
use node_runtime::zenoh_args::CommonArgs;
use protocol::{FleetKeys, RunMsg, WireMessage};
use zenoh::pubsub::Publisher;
use zenoh::qos::CongestionControl;

use super::error::zerr;
use super::serve::{serve, Board, ReplayStatus};
use super::timeline::{fleet_of, plan, read_run, Skip, Timeline};
use super::{guard, ReplayError};
use crate::record::schema::Kind;

/// What a replay is asked to do (`coordinator replay`'s flags).
#[derive(Debug, Clone)]
pub struct ReplayOptions {
    /// The recording (its split files `stem.1.ext`, … follow it).
    pub file: PathBuf,
    /// Run time per wall time; 0 puts every message at once.
    pub speed: f64,
    /// Put the recorded commands too.
    pub commands: bool,
    /// The replay fleet's name (default `<recorded fleet>-replay`).
    pub fleet: Option<String>,
    /// Wait up to this long for a subscriber on every key before putting anything.
    pub wait_subscribers: Duration,
    /// How long to listen for a live fleet of the replay's name.
    pub live_timeout: Duration,
    /// Zenoh settings.
    pub zenoh: CommonArgs,
}

/// What a replay did.
#[derive(Debug, Clone, Default)]
pub struct ReplayReport {
    /// The replay fleet's name.
    pub fleet: String,
    /// The recorded fleet's name.
    pub recorded_fleet: String,
    /// The files read.
    pub files: Vec<PathBuf>,
    /// Messages put, per type.
    pub put: BTreeMap<String, u64>,
    /// Messages skipped, per topic and reason.
    pub skipped: BTreeMap<(String, Skip), u64>,
    /// Keys that had no subscriber when the replay began (with `wait_subscribers`).
    pub unmatched: usize,
    /// Wall time of the replay (s).
    pub wall_s: f64,
    /// Interrupted before the end (a `Stop` was put for the run).
    pub interrupted: bool,
    /// Set when a file ended early.
    pub truncated: Option<String>,
    /// The recording had a `Start` and no `Stop`; the replay put the `Stop` at its end.
    pub added_stop: bool,
}

/// Replays `opts.file` as `opts` say, until its end or `shutdown`.
pub async fn replay(
    opts: &ReplayOptions,
    shutdown: &Shutdown,
) -> Result<ReplayReport, ReplayError> {
    let recs = read_run(&opts.file)?;
    let recorded = fleet_of(&recs)?;
    let name = opts
        .fleet
        .clone()
        .unwrap_or_else(|| format!("{recorded}-replay"));
    let keys = FleetKeys::new(&name).map_err(|e| ReplayError::BadName {
        name: name.clone(),
        message: e.to_string(),
    })?;
    let tl = plan(&recs, &name, opts.commands)?;
    drop(recs);
    let session = zenoh::open(opts.zenoh.to_config()?)
        .await
        .map_err(zerr("opening the Zenoh session"))?;
    guard::check_name(&session, &recorded, &keys, opts.live_timeout).await?;
    let board = Board::new(ReplayStatus {
        fleet: name.clone(),
        phase: "waiting".into(),
        run_id: tl.run_id,
        replay: opts.file.display().to_string(),
        speed: opts.speed,
        ..ReplayStatus::default()
    });
    let _served = serve(&session, &keys, &tl.configs, board.clone()).await?;
    let pubs = publishers(&session, &tl).await?;
    let unmatched = wait_subscribers(&pubs, opts.wait_subscribers, shutdown).await;
    let mut report = ReplayReport {
        fleet: name,
        recorded_fleet: recorded,
        files: tl.files.clone(),
        skipped: tl.skipped.clone(),
        unmatched,
        truncated: tl.truncated.clone(),
        added_stop: tl.added_stop,
        ..ReplayReport::default()
    };
    let started = Instant::now();
    put_all(&tl, &pubs, opts.speed, &board, shutdown, &mut report).await?;
    if report.interrupted && report.put.contains_key(&format!("{:?}", Kind::Run)) {
        let stop = RunMsg::Stop { run_id: tl.run_id }.encode();
        if let Some(p) = pubs.get(&keys.run()) {
            let _ = p.put(stop).await;
        }
    }
    report.wall_s = started.elapsed().as_secs_f64();
    board.with(|s| s.phase = "done".into());
    // let the last puts leave before the session closes
    tokio::time::sleep(Duration::from_millis(500)).await;
    let _ = session.close().await;
    Ok(report)
}

/// One publisher per key of the timeline, with its type's encoding.
async fn publishers(
    session: &zenoh::Session,
    tl: &Timeline,
) -> Result<BTreeMap<String, Publisher<'static>>, ReplayError> {
    let mut pubs = BTreeMap::new();
    for m in &tl.messages {
        if pubs.contains_key(&m.key) {
            continue;
        }
        let p = session
            .declare_publisher(m.key.clone())
            .encoding(m.wire.encoding.clone())
            .congestion_control(CongestionControl::Block)
            .await
            .map_err(zerr("declaring a replay publisher"))?;
        pubs.insert(m.key.clone(), p);
    }
    Ok(pubs)
}

/// Waits up to `timeout` until every publisher has a matching subscriber; the number that
/// have none then.
async fn wait_subscribers(
    pubs: &BTreeMap<String, Publisher<'static>>,
    timeout: Duration,
    shutdown: &Shutdown,
) -> usize {
    let until = Instant::now() + timeout;
    loop {
        let mut unmatched = 0;
        for p in pubs.values() {
            let matching = p.matching_status().await.is_ok_and(|s| s.matching());
            unmatched += usize::from(!matching);
        }
        if unmatched == 0 || Instant::now() >= until || shutdown.is_triggered() {
            return if timeout.is_zero() { 0 } else { unmatched };
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}

/// Puts every message at its time; stops early on `shutdown`.
async fn put_all(
    tl: &Timeline,
    pubs: &BTreeMap<String, Publisher<'static>>,
    speed: f64,
    board: &Board,
    shutdown: &Shutdown,
    report: &mut ReplayReport,
) -> Result<(), ReplayError> {
    let t0 = tokio::time::Instant::now();
    let end = tl.end_ns().max(1) as f64;
    board.with(|s| s.phase = "running".into());
    for (i, m) in tl.messages.iter().enumerate() {
        if speed > 0.0 {
            let due = t0 + Duration::from_secs_f64(m.at_ns as f64 * 1e-9 / speed);
            tokio::select! {
                _ = tokio::time::sleep_until(due) => {}
                _ = shutdown.wait() => {}
            }
        }
        if shutdown.is_triggered() {
            report.interrupted = true;
            return Ok(());
        }
        let Some(p) = pubs.get(&m.key) else { continue };
        p.put(m.wire.bytes.clone())
            .await
            .map_err(zerr("putting a replayed message"))?;
        *report.put.entry(format!("{:?}", m.kind)).or_default() += 1;
        if i % 256 == 0 || i + 1 == tl.messages.len() {
            board.with(|s| {
                s.progress = m.at_ns as f64 / end;
                s.t = m.at_ns as f64 * 1e-9;
            });
        }
    }
    Ok(())
}
