//! `fleet-bench`: the fleet's throughput and latency beside bare Zenoh, measured in one run.
//!
//! 1. bare Zenoh: `zenoh-pingpong` between two processes, payload = one encoded state message
//!    (or one state batch in `--batch` mode), one ping per control period;
//! 2. lockstep: the fleet (coordinator + plant-sim + controller processes, started here) as
//!    fast as it goes: robot-steps per second;
//! 3. realtime at dt, the coordinator recording: state→command round trip p50/p99/p99.9/max,
//!    deadline misses (fleet and worst robot), messages per second, MCAP received / written /
//!    dropped, CPU time and peak memory of each process, and memory growth after the first
//!    minute (sampled every second).
//!
//! It prints a Markdown table and, with `--json`, one JSON object. Figures, not assertions:
//! the machine is shared and noisy.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

use anyhow::{bail, Context};
use clap::Parser;
use coordinator::run_summary::RunSummary;
use coordinator::summary::RobotStats;
use protocol::{StateMsg, WireMessage};

#[derive(Debug, Parser)]
#[command(
    name = "fleet-bench",
    about = "Fleet latency and throughput against bare Zenoh"
)]
struct Args {
    /// SCARA arms in the fleet.
    #[arg(long, default_value_t = 1)]
    scara: usize,
    /// Omni robots in the fleet.
    #[arg(long, default_value_t = 0)]
    omni: usize,
    /// Panda arms in the fleet (7 joints each).
    #[arg(long, default_value_t = 0)]
    panda: usize,
    /// Batch the robot traffic (`[run] batch = true`): one state and one command message per
    /// tick and node pair instead of one per robot.
    #[arg(long)]
    batch: bool,
    /// Telemetry every K ticks (`[run] telemetry_every`).
    #[arg(long, default_value_t = 1)]
    telemetry_every: u64,
    /// Recorder compression (none, lz4, zstd).
    #[arg(long, default_value = "zstd")]
    compression: String,
    /// Start a new recording file every this many seconds (the coordinator's
    /// `--split-duration`; a file's chunk index stays in memory until the file is finished).
    #[arg(long)]
    split_duration: Option<f64>,
    /// Lockstep run length (simulated s).
    #[arg(long, default_value_t = 5.0)]
    lockstep_duration: f64,
    /// Realtime run length (s).
    #[arg(long, default_value_t = 5.0)]
    realtime_duration: f64,
    /// Control period (s).
    #[arg(long, default_value_t = 0.001)]
    dt: f64,
    /// Where the binaries are (default: next to this one).
    #[arg(long)]
    bin_dir: Option<PathBuf>,
    /// Run plant-sim, controller and the bare-Zenoh processes under SCHED_FIFO at this
    /// priority (their `--rt-priority`; the coordinator stays at normal priority).
    #[arg(long)]
    rt_priority: Option<i32>,
    /// Run every robot's law in its plant-sim process (`[run] controller = "in-plant"`): no
    /// controller process, the loop crosses no process boundary.
    #[arg(long)]
    in_plant: bool,
    /// Trace the realtime run hop by hop (the nodes' `--trace`) and print the latency
    /// budget: each hop's p50 / p99 / max.
    #[arg(long)]
    hops: bool,
    /// CPU placement of the realtime run, as `coordinator run --pin` does it: `loop` keeps
    /// plant-sim and controller on the last CPU and the coordinator on the others (when
    /// there are two or more); `auto` (default) does so unless `--in-plant`; `off` leaves it
    /// to the OS. Bare Zenoh's two processes go where the loop goes.
    #[arg(long, default_value = "auto", value_parser = ["auto", "loop", "off"])]
    pin: String,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    json: bool,
}

impl Args {
    /// `--pin` of a realtime run: (the loop's CPU, the coordinator's CPUs), or none.
    fn placement(&self) -> Option<(usize, Vec<usize>)> {
        let pin = match self.pin.as_str() {
            "loop" => true,
            "auto" => !self.in_plant,
            _ => false,
        };
        pin.then(node_runtime::affinity::loop_and_rest).flatten()
    }

    /// `--rt-priority P` for a node's command line, when asked for.
    fn rt_args(&self) -> Vec<String> {
        self.rt_priority
            .map(|p| vec!["--rt-priority".to_string(), p.to_string()])
            .unwrap_or_default()
    }
}

fn manifest(a: &Args, mode: &str, duration: f64) -> String {
    let mut s = format!(
        "[run]\nname = \"bench\"\nduration = {duration}\ndt = {}\nmode = \"{mode}\"\nbatch = {}\ntelemetry_every = {}\ncontroller = \"{}\"\n\n\
         [references.circle]\ntype = \"circle\"\ncenter = [1.2, 0.0]\nradius = 0.3\nomega = 0.5\n\n\
         [references.ring]\ntype = \"circle\"\ncenter = [0.0, 0.0]\nradius = 0.5\nomega = 0.1\n\n\
         [references.ready]\ntype = \"joint-sinusoid\"\noffset = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]\n\
         amplitude = [0.2, 0.2, 0.2, 0.2, 0.2, 0.2, 0.2]\nomega = [0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5]\n",
        a.dt,
        a.batch,
        a.telemetry_every,
        if a.in_plant { "in-plant" } else { "separate" }
    );
    for i in 0..a.scara {
        s += &format!(
            "\n[[robots]]\nid = \"arm-{i}\"\nkind = \"scara2\"\nreference = \"circle\"\nphase = {}\n\
             funnel_x = {{ p = 0.2, q = 0.02, mu = 0.1 }}\nfunnel_v = {{ p = 2.0, q = 0.02, mu = 0.1 }}\nv_bar = 6.0\ntau_bar = 10.0\n\
             bounds = {{ m_lower = 1.5, m_i = 1.6, v_m = 5.0, d_bar = 2.0, a_r = 6.0 }}\n\
             disturbance = {{ type = \"sinusoid\", amplitude = [2.0], omega = [1.0] }}\n",
            0.01 * i as f64
        );
    }
    for i in 0..a.omni {
        s += &format!(
            "\n[[robots]]\nid = \"omni-{i}\"\nkind = \"omni\"\nreference = \"ring\"\nphase = {}\n\
             funnel_x = {{ p = 0.1, q = 0.01, mu = 0.1 }}\nv_bar = [0.07, 0.07, 0.1]\nbounds = {{ d_bar = 0.005 }}\n",
            0.01 * i as f64
        );
    }
    for i in 0..a.panda {
        s += &format!(
            "\n[[robots]]\nid = \"panda-{i}\"\nkind = \"panda\"\nreference = \"ready\"\nphase = {}\n\
             funnel_x = {{ p = 1.0, q = 0.1, mu = 0.5 }}\nfunnel_v = {{ p = 2.0, q = 0.1, mu = 0.5 }}\nv_bar = 6.0\ntau_bar = 8.0\n\
             bounds = {{ m_lower = 1.0, m_i = 1.0, v_m = 2.0, d_bar = 0.5, a_r = 6.0 }}\n",
            0.01 * i as f64
        );
    }
    s
}

fn free_port() -> anyhow::Result<u16> {
    Ok(node_runtime::ports::free_local_port()?)
}

/// One process's usage: final CPU time and peak memory, and its resident set sampled once a
/// second (for the growth after the first minute).
#[derive(Debug, Default, Clone, serde::Serialize)]
struct Usage {
    cpu_s: f64,
    peak_rss_kib: u64,
    /// Most threads seen at once.
    threads: usize,
    rss_samples_kib: Vec<u64>,
}

impl Usage {
    /// Resident set growth from 60 s (or the first sample) to the end, as a fraction.
    fn growth_after_first_minute(&self) -> Option<f64> {
        let from = *self
            .rss_samples_kib
            .get(60)
            .or(self.rss_samples_kib.first())?;
        let to = *self.rss_samples_kib.last()?;
        Some((to as f64 - from as f64) / from.max(1) as f64)
    }

    /// The resident set (MiB) at the start of each minute and at the end: the shape of any
    /// growth (steady, or one step from a burst).
    fn rss_mib_each_minute(&self) -> Vec<f64> {
        let s = &self.rss_samples_kib;
        let mut v: Vec<f64> = s.iter().step_by(60).map(|k| *k as f64 / 1024.0).collect();
        if s.len() % 60 != 1 {
            v.extend(s.last().map(|k| *k as f64 / 1024.0));
        }
        v
    }
}

fn zargs(listen: u16, peers: &[u16]) -> Vec<String> {
    let mut v = vec![
        "--no-multicast-scouting".to_string(),
        "-l".into(),
        format!("tcp/127.0.0.1:{listen}"),
    ];
    for p in peers {
        v.extend(["-e".to_string(), format!("tcp/127.0.0.1:{p}")]);
    }
    v
}

/// Runs the fleet in `mode`: starts plant-sim and controller here (so their usage can be read
/// from /proc), then `coordinator run --no-spawn`, sampling every process's memory once a
/// second. Returns the summary and the usage by process.
fn run_fleet(
    dir: &Path,
    bins: &Path,
    a: &Args,
    mode: &str,
    duration: f64,
) -> anyhow::Result<(RunSummary, std::collections::BTreeMap<String, Usage>)> {
    let m = dir.join(format!("{mode}.toml"));
    std::fs::write(&m, manifest(a, mode, duration))?;
    let out = dir.join(mode);
    let (pc, pp, pk) = (free_port()?, free_port()?, free_port()?);
    let spawn = |bin: &str, args: Vec<String>| -> anyhow::Result<std::process::Child> {
        let log = std::fs::File::create(dir.join(format!("{bin}-{mode}.log")))?;
        Command::new(bins.join(bin))
            .args(args)
            .env("RUST_LOG", "warn")
            .stdout(Stdio::null())
            .stderr(log)
            .spawn()
            .with_context(|| format!("starting {bin}"))
    };
    let tracing = a.hops && mode == "realtime";
    let placement = a.placement().filter(|_| mode == "realtime");
    let list = |c: &[usize]| c.iter().map(usize::to_string).collect::<Vec<_>>().join(",");
    let node = |bin: &str, z: Vec<String>| {
        let mut v = [vec!["--fleet".to_string(), "bench".into()], a.rt_args(), z].concat();
        if let Some((last, _)) = &placement {
            v.extend(["--cpus".into(), last.to_string()]);
        }
        if tracing {
            let t = dir.join(format!("{bin}-trace.csv"));
            v.extend([
                "--trace".into(),
                t.display().to_string(),
                "--exit-on-stop".into(),
            ]);
        }
        v
    };
    let mut plant = spawn("plant-sim", node("plant-sim", zargs(pp, &[pc])))?;
    let mut ctl = if a.in_plant {
        None
    } else {
        Some(spawn(
            "controller",
            node("controller", zargs(pk, &[pc, pp])),
        )?)
    };
    let mut coord_args = vec![
        "run".to_string(),
        m.display().to_string(),
        "--no-spawn".into(),
        "--out".into(),
        out.display().to_string(),
        "--compression".into(),
        a.compression.clone(),
        "--no-plots".into(),
        "--verdict".into(),
        "report".into(),
    ];
    if let Some(d) = a.split_duration {
        coord_args.extend(["--split-duration".to_string(), d.to_string()]);
    }
    if let Some((_, ours)) = &placement {
        coord_args.extend(["--cpus".to_string(), list(ours)]);
    }
    let peers: Vec<u16> = if a.in_plant { vec![pp] } else { vec![pp, pk] };
    coord_args.extend(zargs(pc, &peers));
    let mut coord = spawn("coordinator", coord_args)?;
    let mut pids = vec![("plant-sim", plant.id()), ("coordinator", coord.id())];
    if let Some(c) = &ctl {
        pids.push(("controller", c.id()));
    }
    let mut usage: std::collections::BTreeMap<String, Usage> = pids
        .iter()
        .map(|(n, _)| (n.to_string(), Usage::default()))
        .collect();
    let status = loop {
        if let Some(st) = coord.try_wait()? {
            break st;
        }
        for (name, pid) in &pids {
            if let Some(u) = node_runtime::node::process_usage(&pid.to_string()) {
                let e = usage.entry(name.to_string()).or_default();
                e.rss_samples_kib.push(u.rss_kib);
                e.cpu_s = u.cpu_s;
                e.peak_rss_kib = u.peak_rss_kib;
            }
            let threads = std::fs::read_dir(format!("/proc/{pid}/task"))
                .map(|d| d.count())
                .unwrap_or(0);
            let e = usage.entry(name.to_string()).or_default();
            e.threads = e.threads.max(threads);
        }
        std::thread::sleep(Duration::from_secs(1));
    };
    for (name, pid) in pids.iter().filter(|(n, _)| *n != "coordinator") {
        if let Some(u) = node_runtime::node::process_usage(&pid.to_string()) {
            let e = usage.entry(name.to_string()).or_default();
            e.cpu_s = u.cpu_s;
            e.peak_rss_kib = u.peak_rss_kib;
        }
    }
    for c in std::iter::once(&mut plant).chain(ctl.as_mut()) {
        // a traced node writes its file as it exits on the run's Stop
        let until = std::time::Instant::now() + Duration::from_secs(if tracing { 20 } else { 0 });
        while tracing && std::time::Instant::now() < until && c.try_wait()?.is_none() {
            std::thread::sleep(Duration::from_millis(100));
        }
        let _ = c.kill();
        let _ = c.wait();
    }
    if !status.success() {
        let log = std::fs::read_to_string(dir.join(format!("coordinator-{mode}.log")))
            .unwrap_or_default();
        let tail: Vec<&str> = log.lines().rev().take(15).collect();
        bail!(
            "{mode} run failed ({status}); the coordinator's last lines:\n{}",
            tail.into_iter().rev().collect::<Vec<_>>().join("\n")
        );
    }
    let summary = RunSummary::read(&out)?;
    if let Some(u) = &summary.coordinator_usage {
        let e = usage.entry("coordinator".into()).or_default();
        e.cpu_s = u.cpu_s;
        e.peak_rss_kib = u.peak_rss_kib;
    }
    Ok((summary, usage))
}

fn bare_zenoh(
    bins: &Path,
    a: &Args,
    size: usize,
    pairs: usize,
    interval_us: u64,
    count: usize,
) -> anyhow::Result<serde_json::Value> {
    // bare Zenoh placed as the fleet's loop is, so the ratio compares like with like
    let cpus = a
        .placement()
        .map(|(last, _)| vec!["--cpus".to_string(), last.to_string()])
        .unwrap_or_default();
    let common = [
        vec!["--pairs".to_string(), pairs.to_string()],
        a.rt_args(),
        cpus,
        vec!["--no-multicast-scouting".to_string()],
    ]
    .concat();
    let port = free_port()?;
    let ep = format!("tcp/127.0.0.1:{port}");
    let mut pong = Command::new(bins.join("zenoh-pingpong"))
        .args(&common)
        .args(["-l", &ep, "pong"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .context("starting zenoh-pingpong pong")?;
    std::thread::sleep(Duration::from_millis(300));
    let out = Command::new(bins.join("zenoh-pingpong"))
        .args(&common)
        .args([
            "-e",
            &ep,
            "ping",
            "--size",
            &size.to_string(),
            "--count",
            &count.to_string(),
            "--interval-us",
            &interval_us.to_string(),
        ])
        .output()
        .context("running zenoh-pingpong ping");
    let _ = pong.kill();
    let _ = pong.wait();
    let out = out?;
    if !out.status.success() {
        bail!(
            "zenoh-pingpong ping failed: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    Ok(serde_json::from_slice(&out.stdout)?)
}

fn main() -> anyhow::Result<()> {
    let a = Args::parse();
    let bins = match &a.bin_dir {
        Some(d) => d.clone(),
        None => std::env::current_exe()?
            .parent()
            .map(Path::to_path_buf)
            .unwrap_or_default(),
    };
    let dir = std::env::temp_dir().join(format!("fleet-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let n = a.scara + a.omni + a.panda;
    if n == 0 {
        bail!("--scara, --omni and --panda are all 0: nothing to run");
    }
    // the payload of one state message (one batch of n in batch mode; SCARA-sized states)
    let one = StateMsg {
        robot: "arm-0".into(),
        run_id: u64::MAX,
        seq: 1 << 20,
        t: 1.0,
        x: vec![0.0; 2],
        v: vec![0.0; 2],
        d: vec![0.0; 2],
        u_applied: vec![0.0; 2],
        deadline_misses: 0,
        clamps: 0,
        rtt_ns: 100_000,
        late_rtt_ns: 0,
        tick_late_ns: 0,
    };
    let size = if a.batch {
        protocol::StateBatchMsg {
            node: "plant-123456".into(),
            states: vec![one; n],
        }
        .encode()
        .len()
    } else {
        one.encode().len()
    };
    let interval = (a.dt * 1e6) as u64;
    let count = ((a.realtime_duration / a.dt) as usize).clamp(1000, 20_000);
    // the same topology: one pair per plant/controller node pair in batch mode, else one
    // pair per robot
    let pairs = if a.batch { 1 } else { n };
    let bare = bare_zenoh(&bins, &a, size, pairs, interval, count)?;
    let (lock, _) = run_fleet(&dir, &bins, &a, "lockstep", a.lockstep_duration)?;
    let (rt, usage) = run_fleet(&dir, &bins, &a, "realtime", a.realtime_duration)?;
    let hops = if a.hops {
        let mut marks = coordinator::hops::Marks::new();
        for bin in ["plant-sim", "controller"] {
            let p = dir.join(format!("{bin}-trace.csv"));
            if p.exists() {
                coordinator::hops::read_into(&p, &mut marks)?;
            }
        }
        coordinator::hops::hops(&marks)
    } else {
        Vec::new()
    };
    let _ = std::fs::remove_dir_all(&dir);

    let steps = lock.robot_steps_per_s;
    let f = |v: &serde_json::Value, k: &str| v[k].as_f64().unwrap_or(f64::NAN);
    let (rt50, rt99, rt999, rtmax) = rt
        .fleet_rtt
        .map_or((f64::NAN, f64::NAN, f64::NAN, f64::NAN), |p| {
            (p.p50_us, p.p99_us, p.p999_us, p.max_us)
        });
    let (z50, z99) = (f(&bare, "p50_us"), f(&bare, "p99_us"));
    let bare_miss = f(&bare, "miss_share");
    let robots_max = |k: fn(&RobotStats) -> Option<f64>| -> f64 {
        rt.robots.iter().filter_map(k).fold(f64::NAN, f64::max)
    };
    let (late99, late_max) = (
        robots_max(|r| r.tick_late_p99_us),
        robots_max(|r| r.tick_late_max_us),
    );
    let late_cmds: u64 = rt.robots.iter().map(|r| r.late_cmds).sum();
    let ticks = rt.ticks.max(1);
    let per_robot: Vec<u64> = rt.robots.iter().map(|r| r.deadline_misses).collect();
    let misses: u64 = per_robot.iter().sum();
    let miss_share = misses as f64 / (ticks * n as u64) as f64;
    let worst_robot_share = per_robot.iter().copied().max().unwrap_or(0) as f64 / ticks as f64;
    let cores = std::thread::available_parallelism()
        .map(|c| c.get())
        .unwrap_or(0);
    let total = |v: &RunSummary| v.recording.as_ref().map(|r| r.total()).unwrap_or_default();
    let (lock_rec, rt_rec) = (total(&lock), total(&rt));
    // recorded = published: the nodes' own counts against the file, on the keys they count
    let rt_completeness = rt.recording.as_ref().and_then(|r| r.completeness.clone());
    let completeness = match &rt_completeness {
        Some(c) => {
            let mut s = if c.published == c.written {
                format!("= {}", c.published)
            } else {
                format!("{} of {}", c.written, c.published)
            };
            if !c.unreported_robots.is_empty() {
                s += &format!(" ({} robots unreported)", c.unreported_robots.len());
            }
            s
        }
        None => "not checked".into(),
    };
    let lock_msgs_per_s = lock_rec.received as f64 / lock.wall_time_s;
    let rt_msgs_per_s = rt_rec.received as f64 / rt.wall_time_s;
    // per-robot states and commands the coordinator saw (a batch carries many)
    let robot_msgs: u64 = rt.robots.iter().map(|r| r.ticks_seen + r.cmds_seen).sum();
    let rt_robot_msgs_per_s = robot_msgs as f64 / rt.wall_time_s;
    let growth: serde_json::Map<String, serde_json::Value> = usage
        .iter()
        .map(|(k, u)| (k.clone(), serde_json::json!(u.growth_after_first_minute())))
        .collect();
    let report = serde_json::json!({
        "robots": n, "scara": a.scara, "omni": a.omni, "panda": a.panda, "batch": a.batch,
        "telemetry_every": a.telemetry_every, "dt": a.dt, "cores": cores, "payload_bytes": size,
        "lockstep_robot_steps_per_s": steps,
        "realtime_rtt_p50_us": rt50, "realtime_rtt_p99_us": rt99,
        "realtime_rtt_p999_us": rt999, "realtime_rtt_max_us": rtmax,
        "bare_zenoh_rtt_p50_us": z50, "bare_zenoh_rtt_p99_us": z99,
        "ratio_p50": rt50 / z50, "ratio_p99": rt99 / z99,
        "in_plant": a.in_plant, "bare_zenoh_miss_share": bare_miss,
        "deadline_miss_share": miss_share, "worst_robot_miss_share": worst_robot_share,
        "late_cmds": late_cmds, "tick_late_p99_us": late99, "tick_late_max_us": late_max,
        "threads": usage.iter().map(|(k, u)| (k.clone(), serde_json::json!(u.threads))).collect::<serde_json::Map<_, _>>(),
        "realtime_messages_per_s": rt_msgs_per_s,
        "realtime_robot_messages_per_s": rt_robot_msgs_per_s, "bare_zenoh_pairs": pairs,
        "rt_priority": a.rt_priority,
        "pin": a.pin,
        "lockstep_mcap": {"received": lock_rec.received, "written": lock_rec.written, "dropped": lock_rec.dropped, "messages_per_s": lock_msgs_per_s},
        "realtime_mcap": {"received": rt_rec.received, "written": rt_rec.written, "dropped": rt_rec.dropped, "completeness": rt_completeness},
        "tracker_lost": rt.tracker_lost,
        "processes": usage.iter().map(|(k, u)| (k.clone(), serde_json::json!({"cpu_s": u.cpu_s, "peak_rss_mib": u.peak_rss_kib as f64 / 1024.0}))).collect::<serde_json::Map<_, _>>(),
        "rss_growth_after_first_minute": growth,
        "rss_mib_each_minute": usage.iter().map(|(k, u)| (k.clone(), serde_json::json!(u.rss_mib_each_minute()))).collect::<serde_json::Map<_, _>>(),
        "realtime_wall_s": rt.wall_time_s,
        "hops": hops,
    });
    if a.json {
        println!("{report}");
    } else {
        let u = |k: &str| {
            usage
                .get(k)
                .map(|u| {
                    format!(
                        "{:.1} s / {:.0} MiB / {}",
                        u.cpu_s,
                        u.peak_rss_kib as f64 / 1024.0,
                        u.threads
                    )
                })
                .unwrap_or_else(|| "-".into())
        };
        println!("| robots | batch | law | cores | lockstep robot-steps/s | rtt p50 / p99 / p99.9 / max (µs) | bare Zenoh p50 / p99 (µs, {size} B, {pairs} pair(s)) | ratio p50 / p99 | misses fleet / worst robot (late cmds) | bare Zenoh misses | tick lateness p99 / max (µs) | msg/s wire / robot | MCAP recv / written / dropped | recorded vs published | CPU / peak RSS / threads: plant, controller, coordinator |");
        println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
        println!(
            "| {n} | {} | {} | {cores} | {steps:.0} | {rt50:.0} / {rt99:.0} / {rt999:.0} / {rtmax:.0} | {z50:.0} / {z99:.0} | {:.2} / {:.2} | {:.2} % / {:.2} % ({late_cmds}) | {:.2} % | {late99:.0} / {late_max:.0} | {rt_msgs_per_s:.0} / {rt_robot_msgs_per_s:.0} | {} / {} / {} | {} | {}, {}, {} |",
            if a.batch { "yes" } else { "no" },
            if a.in_plant { "in plant" } else { "separate" },
            rt50 / z50,
            rt99 / z99,
            100.0 * miss_share,
            100.0 * worst_robot_share,
            100.0 * bare_miss,
            rt_rec.received,
            rt_rec.written,
            rt_rec.dropped,
            completeness,
            u("plant-sim"),
            u("controller"),
            u("coordinator"),
        );
        if !hops.is_empty() {
            println!("\n| hop | p50 (µs) | p99 (µs) | max (µs) | samples |\n|---|---|---|---|---|");
            for h in &hops {
                let p = &h.percentiles;
                println!(
                    "| {} | {:.1} | {:.1} | {:.1} | {} |",
                    h.name, p.p50_us, p.p99_us, p.max_us, p.count
                );
            }
            let threads: Vec<String> = usage
                .iter()
                .map(|(k, u)| format!("{k} {}", u.threads))
                .collect();
            println!("\nthreads (most at once): {}", threads.join(", "));
        }
    }
    Ok(())
}
