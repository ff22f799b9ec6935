//! `coordinator run`: serve configs, (spawn and) wait for the nodes, start the run, record
//! it, watch it with the runtime monitors, stop it, print and write the summary and plots.

use std::collections::{BTreeMap, BTreeSet};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::{bail, Context};
use coordinator::analyze::meta;
use coordinator::batch::{self, Traffic};
use coordinator::feasibility::{fleet_feasibility, table as feasibility_table, RobotFeasibility};
use coordinator::fleet::Fleet;
use coordinator::record::{Compression, RecordStats, Recorder, RecorderOptions};
use coordinator::run_summary::RunSummary;
use coordinator::summary::{table as summary_table, Percentiles, RobotStats, RobotTracker};
use protocol::node::{unix_now_ns, Shutdown};
use protocol::zenoh_args::CommonArgs;
use protocol::{EventMsg, Mode, RejectCounter, RobotConfig, Role, RunMsg, Severity, WireMessage};
use serde::Serialize;
use zenoh::qos::CongestionControl;

use crate::nodes::{alive_nodes, stop_nodes};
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
    /// Write run.mcap, summary.json and plots into this folder.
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
    /// Chunk compression of the recording.
    #[arg(long, value_enum, default_value_t = Compression::Zstd)]
    pub compression: Compression,
    /// Start a new recording file after this many bytes.
    #[arg(long)]
    pub split_size: Option<u64>,
    /// Start a new recording file after this many seconds.
    #[arg(long)]
    pub split_duration: Option<f64>,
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
    /// Zenoh flags.
    #[command(flatten)]
    pub zenoh: CommonArgs,
}

/// Spawned nodes exit once no coordinator has been alive for this long (s).
const ORPHAN_GRACE_S: f64 = 10.0;

/// How often the watch loop drains the robot traffic (see `watch`).
const MONITOR_PACE: Duration = Duration::from_millis(5);

/// `--verdict`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum VerdictMode {
    /// Exit with status 5 when a robot broke its guarantee.
    Exit,
    /// Print the verdict only.
    Report,
}

/// The manifest's `mode`, on the command line.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum TimeMode {
    Lockstep,
    Realtime,
}

/// What the status queryable answers.
#[derive(Debug, Clone, Default, Serialize)]
struct Status {
    fleet: String,
    phase: String,
    run_id: u64,
    progress: f64,
    t: f64,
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
    let mut run = fleet.run().clone();
    if let Some(m) = args.time_mode {
        run.mode = match m {
            TimeMode::Lockstep => Mode::Lockstep,
            TimeMode::Realtime => Mode::Realtime,
        };
    }
    if let Some(d) = args.duration {
        if !(d.is_finite() && d > 0.0) {
            bail!("--duration {d}: must be finite and > 0");
        }
        run.duration = d;
    }
    fleet.set_run(run.clone());
    let feas = fleet_feasibility(&fleet);
    eprint!("{}", feasibility_table(&feas));
    let infeasible: Vec<&RobotFeasibility> = feas.iter().filter(|f| !f.report.feasible).collect();
    if args.strict && !infeasible.is_empty() {
        eprintln!("--strict: refusing to start with infeasible robots");
        return Ok(ExitCode::Infeasible);
    }
    if let Some(dir) = &args.out {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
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

    // robot traffic (per-robot keys as received, batches decoded once into their messages),
    // one channel item per Zenoh message (a batch of 500 robots is one item, not 500),
    // stamped with its receipt → one channel for the trackers; a full channel drops and counts
    let (traffic_tx, mut traffic) = tokio::sync::mpsc::channel::<(u64, Vec<Traffic>)>(1 << 16);
    let traffic_lost = Arc::new(std::sync::atomic::AtomicU64::new(0));
    let offer = {
        let (tx, lost) = (traffic_tx.clone(), traffic_lost.clone());
        move |items: Vec<Traffic>| {
            if tx.try_send((unix_now_ns(), items)).is_err() {
                lost.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            }
        }
    };
    // no subscriber on a loop key (it would be a second destination of every put on it):
    // telemetry directly, states and commands from the plants' taps (`protocol::tap`)
    let batch_rejects = Arc::new(RejectCounter::default());
    let mut _traffic_subs = Vec::new();
    for key in [keys.every_robot("telemetry"), keys.off_loop()[1].clone()] {
        let (offer, keys2, br) = (offer.clone(), keys.clone(), batch_rejects.clone());
        let sub = session
            .declare_subscriber(key)
            .callback(move |s| {
                let bytes = s.payload().to_bytes();
                match batch::traffic_of(&keys2, s.key_expr().as_str(), s.encoding(), &bytes) {
                    Ok(items) if !items.is_empty() => offer(items),
                    Ok(_) => {}
                    Err((key, e)) => br.record(&key, &e),
                }
            })
            .await
            .map_err(zerr("subscribing to robot traffic"))?;
        _traffic_subs.push(sub);
    }
    let (keys2, br) = (keys.clone(), batch_rejects.clone());
    let _tap_sub = session
        .declare_subscriber(keys.every_tap())
        .callback(move |s| {
            let bytes = s.payload().to_bytes();
            let items = match batch::tap_items(s.encoding(), &bytes) {
                Ok(items) => items,
                Err(e) => return br.record(s.key_expr().as_str(), &e),
            };
            let mut all = Vec::new();
            for (key, enc, bytes) in items {
                match batch::traffic_of(&keys2, &key, &enc, &bytes) {
                    Ok(t) => all.extend(t),
                    Err((key, e)) => br.record(&key, &e),
                }
            }
            if !all.is_empty() {
                offer(all);
            }
        })
        .await
        .map_err(zerr("subscribing to the plants' taps"))?;
    drop(traffic_tx);

    // events the nodes publish (a plant's joint-range events); a ring, so our own burst of
    // closing events (which it also receives) can never block the events publisher
    let node_events = session
        .declare_subscriber(keys.events())
        .with(zenoh::handlers::RingChannel::new(1 << 12))
        .await
        .map_err(zerr("subscribing to node events"))?;

    let mut nodes: Vec<Node> = Vec::new();
    if spawning && run.mode == Mode::Realtime && !args.no_preflight {
        let dir = bin_dir(args.bin_dir.as_deref())?;
        preflight(&fleet, &dir).await;
    }
    let separate = fleet.robots.iter().any(|r| !r.in_plant());
    let pin = match args.pin {
        Pin::Loop => true,
        Pin::Auto => separate,
        Pin::Off => false,
    };
    let placement = (spawning && run.mode == Mode::Realtime && pin)
        .then(protocol::affinity::loop_and_rest)
        .flatten()
        .map(|(last, rest)| (vec![last], rest));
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
                // never outlive this coordinator; the grace lets a new one attach
                "--orphan-timeout".into(),
                ORPHAN_GRACE_S.to_string(),
            ];
            if let Some((loop_cpus, _)) = &placement {
                a.push("--cpus".into());
                a.push(cpu_list(loop_cpus));
            }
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
        if fleet.robots.iter().any(|r| !r.in_plant()) {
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
    }

    let ours = match (&placement, args.cpus.is_empty()) {
        (_, false) => Some(args.cpus.clone()),
        (Some((_, ours)), true) => Some(ours.clone()),
        (None, true) => None,
    };
    if let Some(ours) = ours {
        // refused before any run starts: a wrong --cpus names the CPU
        protocol::affinity::pin_all_threads(&ours)?;
        match &placement {
            Some((loop_cpus, _)) => eprintln!(
                "placement: the loop's nodes on CPU {}, the coordinator on CPU {} (--pin off to leave it to the OS)",
                cpu_list(loop_cpus),
                cpu_list(&ours)
            ),
            None => eprintln!("placement: the coordinator on CPU {}", cpu_list(&ours)),
        }
    }

    let ctx = Ctx {
        args: &args,
        fleet: &fleet,
        session: &session,
        events: &events,
        run_pub: &run_pub,
        status: &status,
        shutdown: &shutdown,
        feas: &feas,
        traffic_lost: &traffic_lost,
    };
    let result = watch(&ctx, &mut traffic, &node_events, &infeasible).await;
    if let Ok((run_id, _)) = &result {
        stop_nodes(
            &session,
            &fleet.keys,
            &run_pub,
            *run_id,
            Duration::from_secs(3),
        )
        .await;
    }
    let grace = Duration::from_secs(5);
    tokio::task::spawn_blocking(move || reap(&mut nodes, grace))
        .await
        .ok();
    let (run_id, mut outcome) = result?;
    if let Outcome::Finished(f) = &mut outcome {
        f.tracker_lost = traffic_lost.load(std::sync::atomic::Ordering::Relaxed);
        f.rejected += batch_rejects.total();
    }
    batch_rejects.report();
    status.lock().unwrap_or_else(|e| e.into_inner()).phase = "done".into();
    let _ = session.close().await;
    match outcome {
        Outcome::Finished(f) => {
            println!("{}", summary_table(&f.stats));
            let verdicts =
                coordinator::verdict::verdicts(&f.stats, &fleet.robots, &feas, run.ticks());
            println!("{}", coordinator::verdict::table(&verdicts));
            if let Some(rs) = &f.recording {
                println!("{}", rs.table());
            }
            if let Some(dir) = &args.out {
                let s = RunSummary {
                    fleet: fleet.name().to_string(),
                    run_id,
                    mode: run.mode,
                    ticks: run.ticks(),
                    dt: run.dt,
                    attached: f.attached,
                    robots: f.stats.clone(),
                    feasibility: feas.clone(),
                    rejected_payloads: f.rejected,
                    wall_time_s: f.wall_time_s,
                    robot_steps_per_s: f.steps as f64 / f.wall_time_s.max(1e-9),
                    fleet_rtt: f.fleet_rtt,
                    recording: f.recording.clone(),
                    events: f.events.clone(),
                    events_not_listed: f.events_not_listed,
                    coordinator_usage: protocol::node::process_usage("self"),
                    tracker_lost: f.tracker_lost,
                    verdicts: verdicts.clone(),
                };
                let path = s.write(dir)?;
                eprintln!("wrote {}", path.display());
                if !args.no_plots {
                    if let Some(rs) = &f.recording {
                        if let Some(first) = rs.files.first() {
                            match crate::analyze_cmd::plots_of(first, &dir.join("plots")) {
                                Ok(files) => eprintln!(
                                    "wrote {} plot file(s) into {}",
                                    files.len(),
                                    dir.join("plots").display()
                                ),
                                Err(e) => eprintln!("plots: {e:#}"),
                            }
                        }
                    }
                }
            }
            if args.verdict == VerdictMode::Exit && verdicts.iter().any(|v| !v.kept) {
                eprintln!(
                    "a robot broke its guarantee: exit status 5 (--verdict report only prints it)"
                );
                return Ok(ExitCode::GuaranteeBroken);
            }
            Ok(ExitCode::Ok)
        }
        Outcome::Interrupted => Ok(ExitCode::Interrupted),
    }
}

/// Probes this machine for the run's period and says what to expect (nothing is refused).
async fn preflight(fleet: &Fleet, bin_dir: &std::path::Path) {
    use coordinator::preflight::{probe_ticks, probe_zenoh, Probe};
    let (dt, budget) = (fleet.manifest.run.dt, fleet.manifest.run.miss_budget);
    let in_plant = fleet.robots.iter().any(|r| r.in_plant());
    let separate = fleet.robots.iter().any(|r| !r.in_plant());
    let dir = bin_dir.to_path_buf();
    let probes = tokio::task::spawn_blocking(move || {
        let mut v = Vec::new();
        if in_plant {
            v.extend(Probe::of(
                "tick (laws in the plant)",
                probe_ticks(dt, 1.0, 20.0),
                dt,
                budget,
            ));
        }
        if separate {
            v.extend(Probe::of(
                "loop (controller process)",
                probe_zenoh(&dir, dt, 1.0),
                dt,
                budget,
            ));
        }
        v
    })
    .await
    .unwrap_or_default();
    for p in &probes {
        eprintln!("{}", p.line(dt, budget));
    }
    if probes.iter().any(|p| p.expected_miss_share > budget) {
        eprintln!(
            "preflight: this machine is not expected to keep the {:.1} ms period within the miss budget; the run goes on (--no-preflight skips the probe)",
            dt * 1e3
        );
    }
}

struct Ctx<'a> {
    args: &'a RunArgs,
    fleet: &'a Fleet,
    session: &'a zenoh::Session,
    events: &'a zenoh::pubsub::Publisher<'a>,
    run_pub: &'a zenoh::pubsub::Publisher<'a>,
    status: &'a Arc<Mutex<Status>>,
    shutdown: &'a Shutdown,
    feas: &'a [RobotFeasibility],
    /// Messages the monitor's queue dropped (the recorder has a queue of its own).
    traffic_lost: &'a std::sync::atomic::AtomicU64,
}

struct Finished {
    stats: Vec<RobotStats>,
    attached: bool,
    rejected: u64,
    wall_time_s: f64,
    fleet_rtt: Option<Percentiles>,
    steps: u64,
    recording: Option<RecordStats>,
    events: Vec<EventMsg>,
    events_not_listed: u64,
    tracker_lost: u64,
}

enum Outcome {
    Finished(Box<Finished>),
    Interrupted,
}

async fn publish_events(ctx: &Ctx<'_>, evs: &[EventMsg], tty: bool) {
    for e in evs {
        if let Err(err) = ctx.events.put(e.encode()).await {
            tracing::warn!("publishing an event: {err}");
        }
        if e.t_end.is_none() || e.kind == "stale" {
            let line = format!("EVENT [{:?}] {}", e.severity, e.message);
            if tty {
                eprint!("\r\x1b[2K{line}\n");
            } else {
                eprintln!("{line}");
            }
        }
    }
}

async fn wait_alive(ctx: &Ctx<'_>) -> anyhow::Result<bool> {
    let keys = &ctx.fleet.keys;
    let expected: BTreeSet<(Role, String)> = ctx
        .fleet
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
        if ctx.shutdown.is_triggered() {
            return Ok(false);
        }
        let alive = alive_nodes(ctx.session, keys, Duration::from_millis(500)).await;
        let host = |role: Role, id: &str| -> String {
            let d = ctx.fleet.manifest.deploy.as_ref();
            let r = ctx.fleet.manifest.robots.iter().find(|r| r.id == id);
            match (d, r) {
                (Some(d), Some(r)) => {
                    let h = if role == Role::Plant {
                        &r.plant_host
                    } else {
                        &r.controller_host
                    };
                    coordinator::plan::expected_host(d, h)
                        .map(|h| format!(" (on host {h})"))
                        .unwrap_or_default()
                }
                _ => String::new(),
            }
        };
        let missing: Vec<String> = expected
            .difference(&alive)
            .map(|(r, id)| format!("{}/{id}{}", r.as_str(), host(*r, id)))
            .collect();
        if missing.is_empty() {
            eprintln!(
                "all {} node(s) alive for {} robot(s)",
                expected.len(),
                ctx.fleet.robots.len()
            );
            return Ok(true);
        }
        if started.elapsed().as_secs_f64() > ctx.args.alive_timeout {
            bail!(
                "timed out after {:.0} s waiting for nodes; missing: {}",
                ctx.args.alive_timeout,
                missing.join(", ")
            );
        }
        tokio::time::sleep(Duration::from_millis(250)).await;
    }
}

/// The recorder's subscribers: every key of the fleet off the loop, and the plants' taps,
/// whose items it records on the channel of their own key. Batches are recorded as sent (one
/// MCAP message each); the reader splits them into the per-robot channels. The receive path
/// only copies bytes.
async fn recorder_subscribers(
    session: &zenoh::Session,
    keys: &protocol::FleetKeys,
    r: &Recorder,
) -> anyhow::Result<Vec<zenoh::pubsub::Subscriber<()>>> {
    let mut subs = Vec::new();
    for key in keys.off_loop() {
        let input = r.input();
        let sub = session
            .declare_subscriber(key)
            .callback(move |s| {
                input.offer(
                    s.key_expr().as_str(),
                    s.encoding(),
                    s.payload().to_bytes().to_vec(),
                )
            })
            .await
            .map_err(zerr("subscribing the recorder"))?;
        subs.push(sub);
    }
    let input = r.input();
    let sub = session
        .declare_subscriber(keys.every_tap())
        .callback(move |s| {
            // a tap that does not decode is counted by the monitor's subscriber
            let Ok(items) = batch::tap_items(s.encoding(), &s.payload().to_bytes()) else {
                return;
            };
            for (key, enc, bytes) in items {
                input.offer(&key, &enc, bytes);
            }
        })
        .await
        .map_err(zerr("subscribing the recorder to the taps"))?;
    subs.push(sub);
    Ok(subs)
}

fn start_recorder(ctx: &Ctx<'_>, run_id: u64) -> anyhow::Result<Option<Recorder>> {
    let Some(dir) = &ctx.args.out else {
        return Ok(None);
    };
    let fleet = ctx.fleet;
    let mut fleet_meta = BTreeMap::new();
    fleet_meta.insert("name".to_string(), fleet.name().to_string());
    fleet_meta.insert("source".to_string(), fleet.source.clone());
    fleet_meta.insert("manifest".to_string(), fleet.text.clone());
    fleet_meta.insert("run_id".to_string(), run_id.to_string());
    fleet_meta.insert(
        "mode".to_string(),
        format!("{:?}", fleet.manifest.run.mode).to_lowercase(),
    );
    let robots: BTreeMap<String, String> = fleet
        .robots
        .iter()
        .map(|r| {
            (
                r.id.clone(),
                String::from_utf8_lossy(&r.encode()).to_string(),
            )
        })
        .collect();
    let mut feas = BTreeMap::new();
    feas.insert("json".to_string(), serde_json::to_string(ctx.feas)?);
    let opts = RecorderOptions {
        compression: ctx.args.compression,
        split_size: ctx.args.split_size,
        split_duration: ctx.args.split_duration.map(Duration::from_secs_f64),
        queue: ctx.args.record_queue,
        metadata: vec![
            (meta::FLEET.into(), fleet_meta),
            (meta::ROBOTS.into(), robots),
            (meta::FEASIBILITY.into(), feas),
        ],
        ..RecorderOptions::default()
    };
    Ok(Some(Recorder::start(
        &dir.join("run.mcap"),
        fleet.name(),
        opts,
    )?))
}

async fn watch(
    ctx: &Ctx<'_>,
    sub: &mut tokio::sync::mpsc::Receiver<(u64, Vec<Traffic>)>,
    node_events: &zenoh::pubsub::Subscriber<
        zenoh::handlers::RingChannelHandler<zenoh::sample::Sample>,
    >,
    infeasible: &[&RobotFeasibility],
) -> anyhow::Result<(u64, Outcome)> {
    let (fleet, keys) = (ctx.fleet, &ctx.fleet.keys);
    let run = &fleet.manifest.run;
    let ticks = run.ticks();
    if !wait_alive(ctx).await? {
        return Ok((0, Outcome::Interrupted));
    }
    let tty = std::io::stderr().is_terminal();

    // a run in progress? (a restarted coordinator attaches instead of restarting it)
    let mut trackers: BTreeMap<String, RobotTracker> = fleet
        .robots
        .iter()
        .filter_map(|c| RobotTracker::new(c).map(|t| (c.id.clone(), t)))
        .collect();
    let rejects = RejectCounter::default();
    let mut attach_to = None;
    let probe_until = Instant::now() + Duration::from_millis(700);
    while Instant::now() < probe_until {
        match tokio::time::timeout(Duration::from_millis(100), sub.recv()).await {
            Ok(Some((_, items))) => {
                let running = items.into_iter().find_map(|t| match t.decoded(keys) {
                    Ok(Some(Traffic::State(s))) if s.seq < ticks => Some(s.run_id),
                    _ => None,
                });
                if running.is_some() {
                    attach_to = running;
                    break;
                }
            }
            Ok(None) => bail!("robot subscription closed"),
            Err(_) => {}
        }
    }
    let attached = attach_to.is_some();
    let run_id = attach_to.unwrap_or_else(unix_now_ns);

    // record everything of the fleet from here on (the receive path only copies bytes)
    let recorder = start_recorder(ctx, run_id)?;
    let _rec_subs = match &recorder {
        Some(r) => recorder_subscribers(ctx.session, keys, r).await?,
        None => Vec::new(),
    };
    // the nodes' end-of-run counts of what they published, for recorded = published
    let reports: Arc<Mutex<Vec<protocol::PublishedMsg>>> = Arc::default();
    let _reports_sub = {
        let reports = reports.clone();
        ctx.session
            .declare_subscriber(keys.every_published())
            .callback(move |s| {
                let bytes = s.payload().to_bytes();
                if let Ok(m) = protocol::PublishedMsg::decode(s.encoding(), &bytes) {
                    reports.lock().unwrap_or_else(|e| e.into_inner()).push(m);
                }
            })
            .await
            .map_err(zerr("subscribing to the nodes' counts"))?
    };
    // feasibility flags
    let mut flags = Vec::new();
    for f in infeasible {
        let axes: Vec<String> = f
            .report
            .failing_axes()
            .map(|a| a.axis.to_string())
            .collect();
        flags.push(EventMsg {
            kind: "infeasible".into(),
            robot: Some(f.robot.clone()),
            axis: f.report.failing_axes().next().map(|a| a.axis),
            severity: Severity::Warning,
            t_start: 0.0,
            t_end: None,
            value: None,
            message: format!(
                "{}: feasibility conditions fail on axes {}: no funnel guarantee",
                f.robot,
                axes.join(",")
            ),
        });
    }
    publish_events(ctx, &flags, tty).await;
    if attached {
        eprintln!("attached to run {run_id} already in progress");
    } else {
        let t0 = unix_now_ns()
            + if run.mode == Mode::Realtime {
                300_000_000
            } else {
                0
            };
        ctx.run_pub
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
    }
    {
        let mut s = ctx.status.lock().unwrap_or_else(|e| e.into_inner());
        s.phase = "running".into();
        s.run_id = run_id;
    }

    // watch until every robot reached its last tick
    let run_started = Instant::now();
    let mut last_progress = Instant::now();
    let mut last_print = Instant::now();
    let mut last_stale_check = Instant::now();
    let mut drawn_lines = 0usize;
    let mut printed_pct = -1i64;
    let mut states_done: Option<Instant> = None;
    let interrupted = loop {
        if ctx.shutdown.is_triggered() {
            break true;
        }
        // done when every robot's last state arrived and its command (or 1 s has passed)
        if states_done.is_none()
            && trackers
                .values()
                .all(|t| t.stats.last_seq.is_some_and(|s| s >= ticks))
        {
            states_done = Some(Instant::now());
        }
        if let Some(at) = states_done {
            if at.elapsed() > Duration::from_secs(1)
                || trackers
                    .values()
                    .all(|t| t.stats.last_cmd_seq.is_some_and(|s| s >= ticks))
            {
                break false;
            }
        }
        let mut evs = Vec::new();
        // a pace, then drain what queued: the coordinator is off the loop's path, so it wakes
        // once per pace rather than once per message (each wake-up on a small machine delays
        // the loop's own), and the per-iteration checks run once per burst
        tokio::time::sleep(MONITOR_PACE).await;
        let mut burst = Vec::new();
        while burst.len() < 1 << 16 {
            match sub.try_recv() {
                Ok(item) => burst.push(item),
                Err(tokio::sync::mpsc::error::TryRecvError::Empty) => break,
                Err(tokio::sync::mpsc::error::TryRecvError::Disconnected) => {
                    bail!("robot subscription closed")
                }
            }
        }
        let items = burst
            .into_iter()
            .flat_map(|(at, items)| items.into_iter().map(move |t| (at, t)));
        for (received_ns, sample) in items {
            let msg = match sample.decoded(keys) {
                Ok(Some(m)) => m,
                Ok(None) => continue,
                Err((key, e)) => {
                    rejects.record(&key, &e);
                    continue;
                }
            };
            match msg {
                Traffic::State(s) if s.run_id == run_id => {
                    if let Some(tr) = trackers.get_mut(&s.robot) {
                        evs.extend(tr.on_state(&s, received_ns));
                        last_progress = Instant::now();
                    }
                }
                Traffic::Cmd(c) if c.run_id == run_id => {
                    if let Some(tr) = trackers.get_mut(&c.robot) {
                        evs.extend(tr.on_cmd(&c));
                    }
                }
                Traffic::Telemetry(t) if t.run_id == run_id => {
                    if let Some(tr) = trackers.get_mut(&t.robot) {
                        tr.on_telemetry(&t);
                    }
                }
                _ => {}
            }
        }
        while let Ok(Some(sample)) = node_events.try_recv() {
            let bytes = sample.payload().to_bytes();
            match EventMsg::decode(sample.encoding(), &bytes) {
                Ok(e)
                    if (e.kind == protocol::JOINT_RANGE_EVENT
                        || e.kind == protocol::SAFE_STOP_EVENT)
                        && e.t_start.is_finite()
                        && e.t_end.is_none_or(f64::is_finite) =>
                {
                    if let Some(tr) = e.robot.as_deref().and_then(|r| trackers.get_mut(r)) {
                        tr.on_node_event(&e);
                        drawn_lines = 0;
                        eprintln!(
                            "{}EVENT [{:?}] {}: {}",
                            if tty { "\x1b[2K" } else { "" },
                            e.severity,
                            e.robot.as_deref().unwrap_or("-"),
                            e.message
                        );
                    }
                }
                Ok(_) => {}
                Err(err) => rejects.record(&keys.events(), &err),
            }
        }
        if last_stale_check.elapsed() > Duration::from_millis(100) {
            last_stale_check = Instant::now();
            let now = unix_now_ns();
            for t in trackers.values_mut() {
                evs.extend(t.check_stale(now));
            }
        }
        if !evs.is_empty() {
            drawn_lines = 0;
            publish_events(ctx, &evs, tty).await;
        }
        if last_progress.elapsed().as_secs_f64() > ctx.args.stall_timeout {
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
            let shown = behind.len().min(10);
            let more = match behind.len() - shown {
                0 => String::new(),
                n => format!(" and {n} more"),
            };
            let lost = ctx.traffic_lost.load(std::sync::atomic::Ordering::Relaxed);
            let lost = match lost {
                0 => String::new(),
                n => format!(
                    "; the coordinator's monitor queue dropped {n} message(s), so it may have \
                     missed the last ticks (the recorder has a queue of its own: see its counts)"
                ),
            };
            bail!(
                "no progress for {:.0} s; robots not finished: {}{more}{lost}",
                ctx.args.stall_timeout,
                behind[..shown].join(", ")
            );
        }
        if last_print.elapsed() > Duration::from_millis(if tty { 250 } else { 2000 }) {
            last_print = Instant::now();
            let min_seq = trackers
                .values()
                .map(|t| t.stats.last_seq.unwrap_or(0))
                .min()
                .unwrap_or(0);
            let pct = (min_seq * 100).checked_div(ticks).unwrap_or(100) as i64;
            let t_now = min_seq as f64 * run.dt;
            {
                let mut s = ctx.status.lock().unwrap_or_else(|e| e.into_inner());
                s.progress = pct as f64 / 100.0;
                s.t = t_now;
                s.robots = trackers.values().map(|t| t.stats.clone()).collect();
            }
            let bar: String = (0..30)
                .map(|i| if i * 100 < pct * 30 { '#' } else { '.' })
                .collect();
            let head = format!(
                "[{bar}] {pct:3}%  t = {t_now:.2}/{:.2} s  mode {:?}",
                run.duration, run.mode
            );
            if tty {
                // redraw the live view in place
                let mut view = String::new();
                if drawn_lines > 0 {
                    view += &format!("\x1b[{drawn_lines}A");
                }
                view += &format!("\r\x1b[2K{head}\n");
                for t in trackers.values() {
                    let st = &t.stats;
                    let ev: u64 = st.events.values().sum();
                    view += &format!(
                        "\x1b[2K  {:<12} t = {:>7.2} s  worst |e|/rho = {:>7.4}  saturated {:>5.1} %  misses {:>6}  events {ev}\n",
                        st.robot,
                        st.last_seq.unwrap_or(0) as f64 * run.dt,
                        st.worst_ex_ratio.max(st.worst_ev_ratio),
                        100.0 * t.saturation_now(),
                        st.deadline_misses
                    );
                }
                drawn_lines = 1 + trackers.len();
                eprint!("{view}");
            } else if pct != printed_pct {
                printed_pct = pct;
                let worst = trackers
                    .values()
                    .map(|t| t.stats.worst_ex_ratio)
                    .fold(0.0, f64::max);
                let misses: u64 = trackers.values().map(|t| t.stats.deadline_misses).sum();
                eprintln!("{head}  worst |e_x|/rho_x = {worst:.3}  deadline misses = {misses}");
            }
        }
    };
    if interrupted {
        let _ = ctx.run_pub.put(RunMsg::Stop { run_id }.encode()).await;
    }
    let wall_time_s = run_started.elapsed().as_secs_f64();
    let mut closing = Vec::new();
    for t in trackers.values_mut() {
        closing.extend(t.close_monitors());
    }
    publish_events(ctx, &closing, false).await;
    if !interrupted && recorder.is_some() {
        wait_for_reports(fleet, &reports, run_id).await;
    }
    // let the last messages (and our own closing events) reach the recorder
    tokio::time::sleep(Duration::from_millis(300)).await;
    drop(_rec_subs);
    let mut recording = match recorder {
        Some(r) => Some(
            tokio::task::spawn_blocking(move || r.finish())
                .await
                .map_err(|_| anyhow::anyhow!("recorder thread"))??,
        ),
        None => None,
    };
    if let (Some(rec), false) = (&mut recording, interrupted) {
        let ids: Vec<String> = fleet.robots.iter().map(|r| r.id.clone()).collect();
        let got = reports.lock().unwrap_or_else(|e| e.into_inner()).clone();
        let c = coordinator::record::published::check(rec, &got, run_id, &ids);
        report_completeness(&c);
        rec.completeness = Some(c);
    }
    if interrupted {
        return Ok((run_id, Outcome::Interrupted));
    }
    let mut pooled = coordinator::histogram::LatencyHistogram::default();
    for t in trackers.values() {
        pooled.merge(t.rtts());
    }
    let events: Vec<EventMsg> = trackers
        .values()
        .flat_map(|t| t.monitor.closed.iter().cloned())
        .collect();
    let events_not_listed = trackers.values().map(|t| t.monitor.closed_not_kept).sum();
    let stats: Vec<RobotStats> = trackers.values_mut().map(|t| t.finish()).collect();
    let steps = stats.iter().map(|s| s.ticks_seen).sum();
    let rejected = rejects.total();
    Ok((
        run_id,
        Outcome::Finished(Box::new(Finished {
            stats,
            attached,
            rejected,
            wall_time_s,
            fleet_rtt: pooled.percentiles(),
            steps,
            recording,
            events,
            events_not_listed,
            tracker_lost: 0,
        })),
    ))
}

/// Waits (up to 5 s) until every robot's nodes reported what they published in `run_id`:
/// its plant-sim, and its controller process unless its law runs in the plant.
async fn wait_for_reports(
    fleet: &Fleet,
    reports: &Mutex<Vec<protocol::PublishedMsg>>,
    run_id: u64,
) {
    let covered = || {
        let got = reports.lock().unwrap_or_else(|e| e.into_inner());
        fleet.robots.iter().all(|r| {
            let by = |prefix: &str| {
                got.iter().any(|m| {
                    m.run_id == run_id && m.node.starts_with(prefix) && m.robots.contains(&r.id)
                })
            };
            by("plant-") && (r.in_plant() || by("controller-"))
        })
    };
    let until = Instant::now() + Duration::from_secs(5);
    while !covered() && Instant::now() < until {
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

/// Says whether the recording holds every message the nodes published.
fn report_completeness(c: &coordinator::record::Completeness) {
    if c.complete() {
        eprintln!(
            "recording: all {} messages the nodes published were recorded ({} node reports)",
            c.published,
            c.nodes.len()
        );
        return;
    }
    for m in &c.missing {
        eprintln!(
            "WARNING recording: {} of {} messages published on {} were not recorded",
            m.published - m.written,
            m.published,
            m.key
        );
    }
    if !c.unreported_robots.is_empty() {
        eprintln!(
            "WARNING recording: no node reported what it published for {} robot(s): {} (not checked)",
            c.unreported_robots.len(),
            c.unreported_robots.iter().take(10).cloned().collect::<Vec<_>>().join(", ")
        );
    }
}

/// Where a realtime run's processes go (`--pin`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Pin {
    /// `loop` when some robot has a controller process, else `off`.
    Auto,
    /// The loop's nodes on the last allowed CPU, the coordinator on the others.
    Loop,
    /// Wherever the OS puts them.
    Off,
}

fn cpu_list(cpus: &[usize]) -> String {
    cpus.iter()
        .map(usize::to_string)
        .collect::<Vec<_>>()
        .join(",")
}
