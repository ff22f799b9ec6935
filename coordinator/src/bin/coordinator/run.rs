//! `coordinator run`: serve configs, (spawn and) wait for the nodes, start the run, watch it,
//! stop it, print and write the summary.

use std::collections::{BTreeMap, BTreeSet};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::{bail, Context};
use coordinator::feasibility::{fleet_feasibility, table as feasibility_table, RobotFeasibility};
use coordinator::fleet::Fleet;
use coordinator::summary::{table as summary_table, Percentiles, RobotStats, RobotTracker};
use protocol::node::{unix_now_ns, Shutdown};
use protocol::zenoh_args::CommonArgs;
use protocol::{
    CmdMsg, EventMsg, Mode, RejectCounter, RobotConfig, Role, RunMsg, Severity, StateMsg,
    TelemetryMsg, WireMessage,
};
use serde::Serialize;
use zenoh::qos::CongestionControl;

use crate::spawn::{bin_dir, free_port, reap, spawn, Node};
use crate::ExitCode;

/// `coordinator run` arguments.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// The fleet manifest (default: the embedded demo fleet).
    pub manifest: Option<PathBuf>,
    /// Do not spawn local nodes: wait for nodes started elsewhere.
    #[arg(long)]
    pub no_spawn: bool,
    /// Write summary.json (and later the recording and plots) into this folder.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Refuse to start when a robot is infeasible.
    #[arg(long)]
    pub strict: bool,
    /// Where the controller and plant-sim binaries are (default: next to this one).
    #[arg(long)]
    pub bin_dir: Option<PathBuf>,
    /// Override the manifest's time mode.
    #[arg(long, value_enum)]
    pub time_mode: Option<TimeMode>,
    /// Override the manifest's duration (s).
    #[arg(long)]
    pub duration: Option<f64>,
    /// How long to wait for every node to be alive (s).
    #[arg(long, default_value_t = 60.0)]
    pub alive_timeout: f64,
    /// Abort when no robot makes progress for this long (s).
    #[arg(long, default_value_t = 30.0)]
    pub stall_timeout: f64,
    /// Zenoh flags.
    #[command(flatten)]
    pub zenoh: CommonArgs,
}

/// The manifest's `mode`, on the command line.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum TimeMode {
    Lockstep,
    Realtime,
}

#[derive(Debug, Serialize)]
struct Summary<'a> {
    fleet: &'a str,
    run_id: u64,
    mode: Mode,
    ticks: u64,
    dt: f64,
    attached: bool,
    robots: &'a [RobotStats],
    feasibility: &'a [RobotFeasibility],
    rejected_payloads: u64,
    /// Wall time from the run start to the last robot's last tick (s).
    wall_time_s: f64,
    /// Robot steps per wall second (robots × ticks / wall time).
    robot_steps_per_s: f64,
    /// Round trips of every robot pooled.
    fleet_rtt: Option<Percentiles>,
}

/// What the status queryable answers.
#[derive(Debug, Clone, Default, Serialize)]
struct Status {
    fleet: String,
    phase: String,
    run_id: u64,
    progress: f64,
    robots: Vec<RobotStats>,
}

fn zerr(what: &str) -> impl FnOnce(zenoh::Error) -> anyhow::Error + '_ {
    move |e| anyhow::anyhow!("{what}: {e}")
}

pub async fn run(args: RunArgs, shutdown: Shutdown) -> anyhow::Result<ExitCode> {
    let loaded = match &args.manifest {
        Some(p) => Fleet::load_file(p),
        None => Fleet::default_fleet(),
    };
    let mut fleet = match loaded {
        Ok(f) => f,
        Err(e) => {
            eprintln!("{e}");
            return Ok(ExitCode::Invalid);
        }
    };
    if let Some(m) = args.time_mode {
        fleet.manifest.run.mode = match m {
            TimeMode::Lockstep => Mode::Lockstep,
            TimeMode::Realtime => Mode::Realtime,
        };
    }
    if let Some(d) = args.duration {
        if !(d.is_finite() && d > 0.0) {
            bail!("--duration {d}: must be finite and > 0");
        }
        fleet.manifest.run.duration = d;
    }
    let run = fleet.manifest.run.clone();
    for r in fleet.robots.iter_mut() {
        r.run = run.clone();
    }
    let feas = fleet_feasibility(&fleet);
    eprint!("{}", feasibility_table(&feas));
    let infeasible: Vec<&RobotFeasibility> = feas.iter().filter(|f| !f.report.feasible).collect();
    if args.strict && !infeasible.is_empty() {
        eprintln!("--strict: refusing to start with infeasible robots");
        return Ok(ExitCode::Infeasible);
    }

    // Zenoh: when spawning locally with no endpoints given, peers on loopback with multicast off.
    let mut zargs = args.zenoh.clone();
    let spawning = !args.no_spawn;
    if spawning && zargs.listen.is_empty() && zargs.connect.is_empty() && zargs.config.is_none() {
        zargs.listen = vec![format!("tcp/127.0.0.1:{}", free_port()?)];
        zargs.no_multicast_scouting = true;
    }
    let session = zenoh::open(zargs.to_config()?)
        .await
        .map_err(zerr("opening the Zenoh session"))?;
    let keys = fleet.keys.clone();

    // configs, on one queryable for every robot
    let configs: Arc<Vec<(String, Vec<u8>)>> = Arc::new(
        fleet
            .robots
            .iter()
            .map(|c| (keys.config(&c.id), c.encode()))
            .collect(),
    );
    let cfgs = configs.clone();
    let _config_q = session
        .declare_queryable(keys.every_config())
        .callback(move |query| {
            for (key, bytes) in cfgs.iter() {
                let matches = zenoh::key_expr::KeyExpr::try_from(key.as_str())
                    .map(|k| query.key_expr().intersects(&k))
                    .unwrap_or(false);
                if matches {
                    if let Err(e) = zenoh::Wait::wait(
                        query
                            .reply(key.clone(), bytes.clone())
                            .encoding(RobotConfig::encoding()),
                    ) {
                        tracing::warn!("config reply: {e}");
                    }
                }
            }
        })
        .await
        .map_err(zerr("declaring the config queryable"))?;
    let status = Arc::new(Mutex::new(Status {
        fleet: fleet.name().to_string(),
        phase: "waiting".into(),
        ..Status::default()
    }));
    let st2 = status.clone();
    let _status_q = session
        .declare_queryable(keys.status())
        .callback(move |query| {
            let body = serde_json::to_vec(&*st2.lock().unwrap_or_else(|e| e.into_inner()))
                .unwrap_or_default();
            let _ = zenoh::Wait::wait(
                query
                    .reply(query.key_expr().clone(), body)
                    .encoding(zenoh::bytes::Encoding::APPLICATION_JSON),
            );
        })
        .await
        .map_err(zerr("declaring the status queryable"))?;
    let events = session
        .declare_publisher(keys.events())
        .encoding(EventMsg::encoding())
        .congestion_control(CongestionControl::Block)
        .await
        .map_err(zerr("declaring the events publisher"))?;
    let run_pub = session
        .declare_publisher(keys.run())
        .encoding(RunMsg::encoding())
        .congestion_control(CongestionControl::Block)
        .await
        .map_err(zerr("declaring the run publisher"))?;
    let _token = session
        .liveliness()
        .declare_token(keys.alive(Role::Coordinator, &format!("c{}", std::process::id())))
        .await
        .map_err(zerr("liveliness token"))?;
    for f in &infeasible {
        let axes: Vec<String> = f
            .report
            .failing_axes()
            .map(|a| a.axis.to_string())
            .collect();
        let ev = EventMsg {
            kind: "infeasible".into(),
            robot: Some(f.robot.clone()),
            axis: f.report.failing_axes().next().map(|a| a.axis),
            severity: Severity::Warning,
            t_start: 0.0,
            t_end: None,
            value: None,
            message: format!(
                "feasibility conditions fail on axes {}: no funnel guarantee",
                axes.join(",")
            ),
        };
        events
            .put(ev.encode())
            .await
            .map_err(zerr("publishing an event"))?;
    }

    // robot traffic → one channel
    let sub = session
        .declare_subscriber(format!("ppc/{}/robot/*/*", fleet.name()))
        .with(zenoh::handlers::FifoChannel::new(1 << 16))
        .await
        .map_err(zerr("subscribing to robot traffic"))?;

    let mut nodes: Vec<Node> = Vec::new();
    if spawning {
        let dir = bin_dir(args.bin_dir.as_deref())?;
        let coord_ep = zargs
            .listen
            .first()
            .cloned()
            .or_else(|| zargs.connect.first().cloned());
        let plant_ep = format!("tcp/127.0.0.1:{}", free_port()?);
        let ctl_ep = format!("tcp/127.0.0.1:{}", free_port()?);
        let base = |listen: &str, connect: Vec<String>| {
            let mut a = vec![
                "--fleet".to_string(),
                fleet.name().to_string(),
                "--exit-on-stop".into(),
            ];
            let mut z = CommonArgs {
                listen: vec![listen.to_string()],
                connect,
                no_multicast_scouting: zargs.no_multicast_scouting,
                ..CommonArgs::default()
            };
            if zargs.config.is_some() || !args.zenoh.connect.is_empty() {
                z = args.zenoh.clone();
            }
            a.extend(z.to_args());
            a
        };
        nodes.push(spawn(
            &dir,
            "plant-sim",
            "plant-sim",
            &base(&plant_ep, coord_ep.iter().cloned().collect()),
        )?);
        nodes.push(spawn(
            &dir,
            "controller",
            "controller",
            &base(
                &ctl_ep,
                coord_ep.iter().cloned().chain([plant_ep.clone()]).collect(),
            ),
        )?);
    }

    let result = watch(
        &args, &fleet, &session, &sub, &run_pub, &status, &shutdown, &feas,
    )
    .await;
    if let Ok((run_id, _)) = &result {
        let _ = run_pub.put(RunMsg::Stop { run_id: *run_id }.encode()).await;
    }
    let grace = Duration::from_secs(5);
    tokio::task::spawn_blocking(move || {
        reap(&mut nodes, grace);
    })
    .await
    .ok();
    let (run_id, outcome) = result?;
    status.lock().unwrap_or_else(|e| e.into_inner()).phase = "done".into();
    let _ = session.close().await;
    match outcome {
        Outcome::Finished(Finished {
            stats,
            attached,
            rejected,
            wall_time_s,
            fleet_rtt,
            steps,
        }) => {
            println!("{}", summary_table(&stats));
            if let Some(dir) = &args.out {
                std::fs::create_dir_all(dir)
                    .with_context(|| format!("creating {}", dir.display()))?;
                let s = Summary {
                    fleet: fleet.name(),
                    run_id,
                    mode: run.mode,
                    ticks: run.ticks(),
                    dt: run.dt,
                    attached,
                    robots: &stats,
                    feasibility: &feas,
                    rejected_payloads: rejected,
                    wall_time_s,
                    robot_steps_per_s: steps as f64 / wall_time_s.max(1e-9),
                    fleet_rtt,
                };
                let path = dir.join("summary.json");
                std::fs::write(&path, serde_json::to_vec_pretty(&s)?)
                    .with_context(|| format!("writing {}", path.display()))?;
                eprintln!("wrote {}", path.display());
            }
            Ok(ExitCode::Ok)
        }
        Outcome::Interrupted => Ok(ExitCode::Interrupted),
    }
}

struct Finished {
    stats: Vec<RobotStats>,
    attached: bool,
    rejected: u64,
    wall_time_s: f64,
    fleet_rtt: Option<Percentiles>,
    steps: u64,
}

enum Outcome {
    Finished(Finished),
    Interrupted,
}

#[allow(clippy::too_many_arguments)]
async fn watch(
    args: &RunArgs,
    fleet: &Fleet,
    session: &zenoh::Session,
    sub: &zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>,
    run_pub: &zenoh::pubsub::Publisher<'_>,
    status: &Arc<Mutex<Status>>,
    shutdown: &Shutdown,
    _feas: &[RobotFeasibility],
) -> anyhow::Result<(u64, Outcome)> {
    let keys = &fleet.keys;
    let run = &fleet.manifest.run;
    let ticks = run.ticks();
    // 1. every node alive
    let expected: BTreeSet<(Role, String)> = fleet
        .robots
        .iter()
        .flat_map(|r| {
            [
                (Role::Plant, r.id.clone()),
                (Role::Controller, r.id.clone()),
            ]
        })
        .collect();
    let started = Instant::now();
    loop {
        if shutdown.is_triggered() {
            return Ok((0, Outcome::Interrupted));
        }
        let mut alive = BTreeSet::new();
        if let Ok(replies) = session
            .liveliness()
            .get(keys.every_alive())
            .timeout(Duration::from_millis(500))
            .await
        {
            while let Ok(r) = replies.recv_async().await {
                if let Ok(s) = r.result() {
                    if let Some((role, id)) = keys.parse_alive(s.key_expr().as_str()) {
                        alive.insert((role, id.to_string()));
                    }
                }
            }
        }
        let missing: Vec<String> = expected
            .difference(&alive)
            .map(|(r, id)| format!("{}/{id}", r.as_str()))
            .collect();
        if missing.is_empty() {
            break;
        }
        if started.elapsed().as_secs_f64() > args.alive_timeout {
            bail!(
                "timed out after {:.0} s waiting for nodes; missing: {}",
                args.alive_timeout,
                missing.join(", ")
            );
        }
        tokio::time::sleep(Duration::from_millis(250)).await;
    }
    eprintln!(
        "all {} node(s) alive for {} robot(s)",
        expected.len(),
        fleet.robots.len()
    );

    // 2. a run in progress? (a restarted coordinator attaches instead of restarting it)
    let mut trackers: BTreeMap<String, RobotTracker> = fleet
        .robots
        .iter()
        .filter_map(|c| RobotTracker::new(c).map(|t| (c.id.clone(), t)))
        .collect();
    let rejects = RejectCounter::default();
    let mut run_id = None;
    let probe_until = Instant::now() + Duration::from_millis(700);
    while Instant::now() < probe_until {
        match tokio::time::timeout(Duration::from_millis(100), sub.recv_async()).await {
            Ok(Ok(sample)) => {
                if let Some((_, "state")) = keys.parse_robot(sample.key_expr().as_str()) {
                    if let Ok(s) = StateMsg::decode(sample.encoding(), &sample.payload().to_bytes())
                    {
                        if s.seq < ticks {
                            run_id = Some(s.run_id);
                            break;
                        }
                    }
                }
            }
            Ok(Err(_)) => bail!("robot subscription closed"),
            Err(_) => {}
        }
    }
    let attached = run_id.is_some();
    let run_id = match run_id {
        Some(id) => {
            eprintln!("attached to run {id} already in progress");
            id
        }
        None => {
            let run_id = unix_now_ns();
            let t0 = unix_now_ns()
                + if run.mode == Mode::Realtime {
                    300_000_000
                } else {
                    0
                };
            run_pub
                .put(
                    RunMsg::Start {
                        run_id,
                        mode: run.mode,
                        t0_unix_ns: t0,
                        ticks,
                    }
                    .encode(),
                )
                .await
                .map_err(|e| anyhow::anyhow!("publishing the run start: {e}"))?;
            eprintln!(
                "run {run_id} started: {} ticks of {} s, {:?}",
                ticks, run.dt, run.mode
            );
            run_id
        }
    };
    {
        let mut s = status.lock().unwrap_or_else(|e| e.into_inner());
        s.phase = "running".into();
        s.run_id = run_id;
    }

    // 3. watch until every robot reached its last tick
    let run_started = Instant::now();
    let tty = std::io::stderr().is_terminal();
    let mut last_progress = Instant::now();
    let mut last_print = Instant::now();
    let mut printed_pct = -1i64;
    loop {
        if shutdown.is_triggered() {
            let _ = run_pub.put(RunMsg::Stop { run_id }.encode()).await;
            return Ok((run_id, Outcome::Interrupted));
        }
        let done = trackers
            .values()
            .all(|t| t.stats.last_seq.is_some_and(|s| s >= ticks));
        if done {
            break;
        }
        match tokio::time::timeout(Duration::from_millis(200), sub.recv_async()).await {
            Ok(Ok(sample)) => {
                let key = sample.key_expr().as_str().to_string();
                let Some((id, leaf)) = keys.parse_robot(&key) else {
                    continue;
                };
                let Some(tr) = trackers.get_mut(id) else {
                    continue;
                };
                let bytes = sample.payload().to_bytes();
                match leaf {
                    "state" => match StateMsg::decode(sample.encoding(), &bytes) {
                        Ok(s) if s.run_id == run_id && s.robot == id => {
                            tr.on_state(&s);
                            last_progress = Instant::now();
                        }
                        Ok(_) => {}
                        Err(e) => rejects.record(&key, &e),
                    },
                    "cmd" => match CmdMsg::decode(sample.encoding(), &bytes) {
                        Ok(c) if c.run_id == run_id => tr.on_cmd(&c),
                        Ok(_) => {}
                        Err(e) => rejects.record(&key, &e),
                    },
                    "telemetry" => match TelemetryMsg::decode(sample.encoding(), &bytes) {
                        Ok(t) if t.run_id == run_id => tr.on_telemetry(&t),
                        Ok(_) => {}
                        Err(e) => rejects.record(&key, &e),
                    },
                    _ => {}
                }
            }
            Ok(Err(_)) => bail!("robot subscription closed"),
            Err(_) => {}
        }
        if last_progress.elapsed().as_secs_f64() > args.stall_timeout {
            let behind: Vec<String> = trackers
                .values()
                .filter(|t| t.stats.last_seq.is_none_or(|s| s < ticks))
                .map(|t| {
                    format!(
                        "{} (at tick {})",
                        t.stats.robot,
                        t.stats
                            .last_seq
                            .map(|s| s.to_string())
                            .unwrap_or_else(|| "none".into())
                    )
                })
                .collect();
            bail!(
                "no progress for {:.0} s; robots not finished: {}",
                args.stall_timeout,
                behind.join(", ")
            );
        }
        if last_print.elapsed() > Duration::from_millis(if tty { 200 } else { 2000 }) {
            last_print = Instant::now();
            let min_seq = trackers
                .values()
                .map(|t| t.stats.last_seq.unwrap_or(0))
                .min()
                .unwrap_or(0);
            let pct = (min_seq * 100).checked_div(ticks).unwrap_or(100) as i64;
            let worst = trackers
                .values()
                .map(|t| t.stats.worst_ex_ratio)
                .fold(0.0, f64::max);
            let misses: u64 = trackers.values().map(|t| t.stats.deadline_misses).sum();
            {
                let mut s = status.lock().unwrap_or_else(|e| e.into_inner());
                s.progress = pct as f64 / 100.0;
                s.robots = trackers.values().map(|t| t.stats.clone()).collect();
            }
            if tty || pct != printed_pct {
                printed_pct = pct;
                let bar: String = (0..30)
                    .map(|i| if i * 100 < pct * 30 { '#' } else { '.' })
                    .collect();
                let line = format!("[{bar}] {pct:3}%  t = {:.2}/{:.2} s  worst |e_x|/rho_x = {worst:.3}  deadline misses = {misses}", min_seq as f64 * run.dt, run.duration);
                if tty {
                    eprint!("\r{line}");
                } else {
                    eprintln!("{line}");
                }
            }
        }
    }
    if tty {
        eprintln!();
    }
    let wall_time_s = run_started.elapsed().as_secs_f64();
    let pooled: Vec<u64> = trackers
        .values()
        .flat_map(|t| t.rtts().iter().copied())
        .collect();
    let stats: Vec<RobotStats> = trackers.values_mut().map(|t| t.finish()).collect();
    let steps = stats.iter().map(|s| s.ticks_seen).sum();
    let rejected = rejects.wrong_encoding() + rejects.malformed();
    Ok((
        run_id,
        Outcome::Finished(Finished {
            stats,
            attached,
            rejected,
            wall_time_s,
            fleet_rtt: Percentiles::of(&pooled),
            steps,
        }),
    ))
}
