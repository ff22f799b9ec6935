//! [`soak_report`]: a soak folder read in two passes over its recordings — run markers and
//! safe-stop events first (the stops must be known before the states are checked against
//! them), then every state — into a [`SoakReport`].

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use plant_sim::watchdog::SafeStop;
use protocol::RunMsg;

use super::clock::Clock;
use super::consistency::{merge_windows, LockstepTicks, RobotCheck, StopInput};
use super::faults::{parse_faults, Fault, FaultKind, Topology};
use super::report::{DropRow, SoakReport};
use super::stops::{self, StopCollector};
use super::stream::{files_of, stream_files, FileRead, Item};
use super::{memory, read_text, SoakError};
use crate::fleet::Fleet;
use crate::run_summary::RunSummary;

/// How the report is made.
#[derive(Debug, Clone, PartialEq)]
pub struct SoakOptions {
    /// Slack (s) added on both sides of a window that explains missing states.
    pub slack_s: f64,
}

impl Default for SoakOptions {
    fn default() -> Self {
        Self { slack_s: 0.5 }
    }
}

/// What the first pass found.
#[derive(Debug, Default)]
struct FirstPass {
    start: Option<(protocol::Mode, u64, u64)>,
    stops: StopCollector,
    first_run2_state: Option<u64>,
    files: Vec<FileRead>,
}

fn first_pass(run1: &[PathBuf], run2: &[PathBuf]) -> Result<FirstPass, SoakError> {
    let mut p = FirstPass::default();
    for (i, files) in [run1, run2].into_iter().enumerate() {
        let mut seen_state = None;
        let reads = stream_files(files, false, &mut |item, at| match item {
            Item::Run(RunMsg::Start {
                mode,
                t0_unix_ns,
                ticks,
                ..
            }) => {
                p.start.get_or_insert((mode, t0_unix_ns, ticks));
            }
            Item::Event(e) => p.stops.event(&e, at),
            Item::StateSkipped | Item::State(_) => {
                seen_state.get_or_insert(at);
            }
            Item::Run(_) => {}
        })?;
        if i == 1 {
            p.first_run2_state = seen_state;
        }
        p.files.extend(reads);
    }
    Ok(p)
}

/// The wall windows that explain robot `id`'s missing states: its plant host's link cuts,
/// and the coordinator's restart up to the new coordinator's first recorded state.
fn gap_windows(
    topo: &Topology,
    faults: &[Fault],
    id: &str,
    first_run2: Option<u64>,
) -> Vec<(u64, u64)> {
    faults
        .iter()
        .filter(|f| topo.explains_gap(f, id))
        .map(|f| match (f.kind, first_run2) {
            (FaultKind::CoordinatorRestart, Some(s)) if s > f.start_unix_ns => {
                (f.start_unix_ns, f.end_unix_ns.max(s))
            }
            _ => (f.start_unix_ns, f.end_unix_ns),
        })
        .collect()
}

/// One check per robot of the manifest.
fn robot_checks(
    fleet: &Fleet,
    manifest: &Path,
    clock: Clock,
    topo: &Topology,
    faults: &[Fault],
    p: &FirstPass,
    slack_ns: u64,
) -> Result<BTreeMap<String, RobotCheck>, SoakError> {
    let mut stops = p.stops.stops(&clock);
    let mut checks = BTreeMap::new();
    for cfg in &fleet.robots {
        let model = plant_sim::build::model_for(cfg)
            .map_err(|e| SoakError::file(manifest, format!("robots[{}]: {e}", cfg.id)))?;
        let stop = SafeStop::for_robot(cfg, &model);
        let windows = gap_windows(topo, faults, &cfg.id, p.first_run2_state);
        let check = RobotCheck::new(
            &cfg.id,
            clock,
            StopInput { model, stop },
            stops.remove(&cfg.id).unwrap_or_default(),
            merge_windows(windows, slack_ns),
        );
        checks.insert(cfg.id.clone(), check);
    }
    Ok(checks)
}

/// The recorder's counts of each run folder that has a `summary.json`.
fn drops(dir: &Path) -> Result<Vec<DropRow>, SoakError> {
    let mut rows = Vec::new();
    for run in ["run-1", "run-2"] {
        let d = dir.join(run);
        if !d.join(RunSummary::FILE).exists() {
            continue;
        }
        let s = RunSummary::read(&d)
            .map_err(|e| SoakError::file(&d.join(RunSummary::FILE), e.to_string()))?;
        let t = s.recording.as_ref().map(|r| r.total()).unwrap_or_default();
        rows.push(DropRow {
            run: run.to_string(),
            received: t.received,
            written: t.written,
            dropped: t.dropped,
            rejected: t.rejected,
            rejected_payloads: s.rejected_payloads,
        });
    }
    Ok(rows)
}

/// The report of soak folder `dir` (the contract: docs/soak.md).
pub fn soak_report(dir: &Path, o: &SoakOptions) -> Result<SoakReport, SoakError> {
    let manifest = dir.join("fleet.toml");
    let fleet = Fleet::load_file(&manifest)?;
    let topo = Topology::of_fleet(&fleet, &manifest)?;
    let fpath = dir.join("faults.jsonl");
    let faults = parse_faults(&fpath, &read_text(&fpath)?, &topo)?;
    let rpath = dir.join("rss.tsv");
    let rss = memory::parse_rss(&rpath, &read_text(&rpath)?)?;
    let (run1, run2) = (files_of(&dir.join("run-1")), files_of(&dir.join("run-2")));
    if run2.is_empty() {
        let p = dir.join("run-2").join("run.mcap");
        return Err(SoakError::file(&p, "missing: the coordinator's recording"));
    }
    let p = first_pass(&run1, &run2)?;
    let (mode, t0_unix_ns, ticks) = p.start.ok_or_else(|| {
        SoakError::file(
            &run2[0],
            "no Start run marker recorded here nor in run-1 (an attached coordinator records none)",
        )
    })?;
    let clock = Clock {
        mode,
        t0_unix_ns,
        dt: fleet.run().dt,
        ticks,
    };
    let slack_ns = (o.slack_s.max(0.0) * 1e9) as u64;
    let mut checks = robot_checks(&fleet, &manifest, clock, &topo, &faults, &p, slack_ns)?;
    let mut lock = LockstepTicks::new(faults.iter().map(|f| f.start_unix_ns).collect());
    let lockstep = mode == protocol::Mode::Lockstep;
    let mut unknown = 0u64;
    let all: Vec<PathBuf> = run1.iter().chain(&run2).cloned().collect();
    stream_files(&all, true, &mut |item, at| {
        if let Item::State(s) = item {
            if lockstep {
                lock.state(&s.robot, s.seq, at);
            }
            match checks.get_mut(&s.robot) {
                Some(c) => c.push(s, at),
                None => unknown += 1,
            }
        }
    })?;
    let stops = p.stops.stops(&clock);
    let tick = |i: usize, r: &str| match lockstep {
        true => lock.tick(i, r),
        false => faults
            .get(i)
            .and_then(|f| clock.tick_of_wall(f.start_unix_ns)),
    };
    let outcomes = stops::outcomes(&faults, &topo, &stops, &tick);
    Ok(SoakReport {
        dir: dir.to_path_buf(),
        clock,
        slack_s: o.slack_s,
        files: p.files,
        by_kind: stops::by_kind(&outcomes),
        unexplained_stops: stops::unexplained(&faults, &topo, &stops),
        faults: outcomes,
        robots: checks.into_values().map(RobotCheck::finish).collect(),
        unknown_robot_states: unknown,
        memory: memory::memory_rows(&rss),
        drops: drops(dir)?,
        passed: false,
        reasons: Vec::new(),
    }
    .judged())
}
