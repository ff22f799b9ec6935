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

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use anyhow::{bail, Context};
use clap::Parser;
use coordinator::bench::Usage;
use coordinator::hops::Hop;
use coordinator::record::{ChannelCounts, Completeness};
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
        pin.then(protocol::affinity::loop_and_rest).flatten()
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
    Ok(protocol::ports::free_local_port()?)
}

/// Usage by process name.
type UsageByProcess = BTreeMap<String, Usage>;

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

fn cpu_list(c: &[usize]) -> String {
    c.iter().map(usize::to_string).collect::<Vec<_>>().join(",")
}

/// One fleet run of the bench: its folder, binaries, flags and mode.
struct FleetRun<'a> {
    dir: &'a Path,
    bins: &'a Path,
    a: &'a Args,
    mode: &'a str,
}

impl FleetRun<'_> {
    /// Starts `bin` with `args`, its stderr into `<bin>-<mode>.log`.
    fn spawn(&self, bin: &str, args: Vec<String>) -> anyhow::Result<Child> {
        let log = std::fs::File::create(self.dir.join(format!("{bin}-{}.log", self.mode)))?;
        Command::new(self.bins.join(bin))
            .args(args)
            .env("RUST_LOG", "warn")
            .stdout(Stdio::null())
            .stderr(log)
            .spawn()
            .with_context(|| format!("starting {bin}"))
    }

    /// Whether the nodes trace hop by hop (`--hops`, the realtime run).
    fn tracing(&self) -> bool {
        self.a.hops && self.mode == "realtime"
    }

    /// The realtime run's placement.
    fn placement(&self) -> Option<(usize, Vec<usize>)> {
        self.a.placement().filter(|_| self.mode == "realtime")
    }

    /// A node's command line (`z`: its Zenoh flags).
    fn node_args(&self, bin: &str, z: Vec<String>) -> Vec<String> {
        let mut v = [
            vec!["--fleet".to_string(), "bench".into()],
            self.a.rt_args(),
            z,
        ]
        .concat();
        if let Some((last, _)) = &self.placement() {
            v.extend(["--cpus".into(), last.to_string()]);
        }
        if self.tracing() {
            let t = self.dir.join(format!("{bin}-trace.csv"));
            v.extend([
                "--trace".into(),
                t.display().to_string(),
                "--exit-on-stop".into(),
            ]);
        }
        v
    }

    /// `coordinator run --no-spawn` of `manifest` into `out` (`z`: its Zenoh flags).
    fn coordinator_args(&self, manifest: &Path, out: &Path, z: Vec<String>) -> Vec<String> {
        let mut v = vec![
            "run".to_string(),
            manifest.display().to_string(),
            "--no-spawn".into(),
            "--out".into(),
            out.display().to_string(),
            "--compression".into(),
            self.a.compression.clone(),
            "--no-plots".into(),
            "--verdict".into(),
            "report".into(),
        ];
        if let Some(d) = self.a.split_duration {
            v.extend(["--split-duration".to_string(), d.to_string()]);
        }
        if let Some((_, ours)) = &self.placement() {
            v.extend(["--cpus".to_string(), cpu_list(ours)]);
        }
        v.extend(z);
        v
    }

    /// The coordinator's failure, with its last log lines.
    fn failure(&self, status: ExitStatus) -> anyhow::Error {
        let mode = self.mode;
        let log = std::fs::read_to_string(self.dir.join(format!("coordinator-{mode}.log")))
            .unwrap_or_default();
        let tail: Vec<&str> = log.lines().rev().take(15).collect();
        anyhow::anyhow!(
            "{mode} run failed ({status}); the coordinator's last lines:\n{}",
            tail.into_iter().rev().collect::<Vec<_>>().join("\n")
        )
    }
}

/// Samples every process once a second until the coordinator exits: its exit status.
fn sample_until_exit(
    coord: &mut Child,
    pids: &[(&str, u32)],
    usage: &mut UsageByProcess,
) -> anyhow::Result<ExitStatus> {
    loop {
        if let Some(st) = coord.try_wait()? {
            return Ok(st);
        }
        for (name, pid) in pids {
            let e = usage.entry(name.to_string()).or_default();
            if let Some(u) = protocol::node::process_usage(&pid.to_string()) {
                e.sample(&u);
            }
            let threads = std::fs::read_dir(format!("/proc/{pid}/task"))
                .map(|d| d.count())
                .unwrap_or(0);
            e.threads_seen(threads);
        }
        std::thread::sleep(Duration::from_secs(1));
    }
}

/// Stops the nodes (a traced node writes its file as it exits on the run's Stop: up to 20 s).
fn stop_nodes(nodes: Vec<&mut Child>, tracing: bool) -> anyhow::Result<()> {
    for c in nodes {
        let until = Instant::now() + Duration::from_secs(if tracing { 20 } else { 0 });
        while tracing && Instant::now() < until && c.try_wait()?.is_none() {
            std::thread::sleep(Duration::from_millis(100));
        }
        let _ = c.kill();
        let _ = c.wait();
    }
    Ok(())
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
) -> anyhow::Result<(RunSummary, UsageByProcess)> {
    let run = FleetRun { dir, bins, a, mode };
    let m = dir.join(format!("{mode}.toml"));
    std::fs::write(&m, manifest(a, mode, duration))?;
    let out = dir.join(mode);
    let (pc, pp, pk) = (free_port()?, free_port()?, free_port()?);
    let mut plant = run.spawn("plant-sim", run.node_args("plant-sim", zargs(pp, &[pc])))?;
    let mut ctl = match a.in_plant {
        true => None,
        false => Some(run.spawn(
            "controller",
            run.node_args("controller", zargs(pk, &[pc, pp])),
        )?),
    };
    let peers: Vec<u16> = if a.in_plant { vec![pp] } else { vec![pp, pk] };
    let mut coord = run.spawn(
        "coordinator",
        run.coordinator_args(&m, &out, zargs(pc, &peers)),
    )?;
    let mut pids = vec![("plant-sim", plant.id()), ("coordinator", coord.id())];
    if let Some(c) = &ctl {
        pids.push(("controller", c.id()));
    }
    let mut usage: UsageByProcess = pids
        .iter()
        .map(|(n, _)| (n.to_string(), Usage::default()))
        .collect();
    let status = sample_until_exit(&mut coord, &pids, &mut usage)?;
    for (name, pid) in pids.iter().filter(|(n, _)| *n != "coordinator") {
        if let Some(u) = protocol::node::process_usage(&pid.to_string()) {
            usage.entry(name.to_string()).or_default().last(&u);
        }
    }
    stop_nodes(
        std::iter::once(&mut plant).chain(ctl.as_mut()).collect(),
        run.tracing(),
    )?;
    if !status.success() {
        return Err(run.failure(status));
    }
    let summary = RunSummary::read(&out)?;
    if let Some(u) = &summary.coordinator_usage {
        usage.entry("coordinator".into()).or_default().last(u);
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

/// Where the binaries are: `--bin-dir`, else next to this one.
fn bins_dir(a: &Args) -> anyhow::Result<PathBuf> {
    Ok(match &a.bin_dir {
        Some(d) => d.clone(),
        None => std::env::current_exe()?
            .parent()
            .map(Path::to_path_buf)
            .unwrap_or_default(),
    })
}

/// The payload of one state message (one batch of `n` in batch mode; SCARA-sized states).
fn payload_bytes(batch: bool, n: usize) -> usize {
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
    if batch {
        protocol::StateBatchMsg {
            node: "plant-123456".into(),
            states: vec![one; n],
        }
        .encode()
        .len()
    } else {
        one.encode().len()
    }
}

/// The realtime run's hops, from the nodes' trace files in `dir`.
fn read_hops(dir: &Path) -> anyhow::Result<Vec<Hop>> {
    let mut marks = coordinator::hops::Marks::new();
    for bin in ["plant-sim", "controller"] {
        let p = dir.join(format!("{bin}-trace.csv"));
        if p.exists() {
            coordinator::hops::read_into(&p, &mut marks)?;
        }
    }
    Ok(coordinator::hops::hops(&marks))
}

/// The bench's figures, from its three runs.
struct Figures {
    n: usize,
    size: usize,
    pairs: usize,
    cores: usize,
    steps: f64,
    rt50: f64,
    rt99: f64,
    rt999: f64,
    rtmax: f64,
    z50: f64,
    z99: f64,
    bare_miss: f64,
    late99: f64,
    late_max: f64,
    late_cmds: u64,
    miss_share: f64,
    worst_robot_share: f64,
    lock_rec: ChannelCounts,
    rt_rec: ChannelCounts,
    rt_completeness: Option<Completeness>,
    lock_msgs_per_s: f64,
    rt_msgs_per_s: f64,
    rt_robot_msgs_per_s: f64,
    tracker_lost: u64,
    realtime_wall_s: f64,
}

impl Figures {
    /// The figures of a lockstep run, a realtime run and bare Zenoh's ping-pong (`n` robots,
    /// payloads of `size` bytes on `pairs` pairs).
    fn of(
        lock: &RunSummary,
        rt: &RunSummary,
        bare: &serde_json::Value,
        n: usize,
        size: usize,
        pairs: usize,
    ) -> Figures {
        let f = |k: &str| bare[k].as_f64().unwrap_or(f64::NAN);
        let (rt50, rt99, rt999, rtmax) = rt
            .fleet_rtt
            .map_or((f64::NAN, f64::NAN, f64::NAN, f64::NAN), |p| {
                (p.p50_us, p.p99_us, p.p999_us, p.max_us)
            });
        let robots_max = |k: fn(&RobotStats) -> Option<f64>| -> f64 {
            rt.robots.iter().filter_map(k).fold(f64::NAN, f64::max)
        };
        let ticks = rt.ticks.max(1);
        let per_robot: Vec<u64> = rt.robots.iter().map(|r| r.deadline_misses).collect();
        let misses: u64 = per_robot.iter().sum();
        let total = |v: &RunSummary| v.recording.as_ref().map(|r| r.total()).unwrap_or_default();
        let (lock_rec, rt_rec) = (total(lock), total(rt));
        // per-robot states and commands the coordinator saw (a batch carries many)
        let robot_msgs: u64 = rt.robots.iter().map(|r| r.ticks_seen + r.cmds_seen).sum();
        Figures {
            n,
            size,
            pairs,
            cores: std::thread::available_parallelism()
                .map(|c| c.get())
                .unwrap_or(0),
            steps: lock.robot_steps_per_s,
            rt50,
            rt99,
            rt999,
            rtmax,
            z50: f("p50_us"),
            z99: f("p99_us"),
            bare_miss: f("miss_share"),
            late99: robots_max(|r| r.tick_late_p99_us),
            late_max: robots_max(|r| r.tick_late_max_us),
            late_cmds: rt.robots.iter().map(|r| r.late_cmds).sum(),
            miss_share: misses as f64 / (ticks * n as u64) as f64,
            worst_robot_share: per_robot.iter().copied().max().unwrap_or(0) as f64 / ticks as f64,
            lock_msgs_per_s: lock_rec.received as f64 / lock.wall_time_s,
            rt_msgs_per_s: rt_rec.received as f64 / rt.wall_time_s,
            rt_robot_msgs_per_s: robot_msgs as f64 / rt.wall_time_s,
            lock_rec,
            rt_rec,
            // recorded = published: the nodes' own counts against the file, on the keys they count
            rt_completeness: rt.recording.as_ref().and_then(|r| r.completeness.clone()),
            tracker_lost: rt.tracker_lost,
            realtime_wall_s: rt.wall_time_s,
        }
    }

    /// Recorded against published, in words.
    fn completeness(&self) -> String {
        let Some(c) = &self.rt_completeness else {
            return "not checked".into();
        };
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
}

/// The bench as one JSON object.
fn json_report(a: &Args, f: &Figures, usage: &UsageByProcess, hops: &[Hop]) -> serde_json::Value {
    let per = |g: &dyn Fn(&Usage) -> serde_json::Value| {
        usage
            .iter()
            .map(|(k, u)| (k.clone(), g(u)))
            .collect::<serde_json::Map<_, _>>()
    };
    let (lock_rec, rt_rec) = (&f.lock_rec, &f.rt_rec);
    serde_json::json!({
        "robots": f.n, "scara": a.scara, "omni": a.omni, "panda": a.panda, "batch": a.batch,
        "telemetry_every": a.telemetry_every, "dt": a.dt, "cores": f.cores, "payload_bytes": f.size,
        "lockstep_robot_steps_per_s": f.steps,
        "realtime_rtt_p50_us": f.rt50, "realtime_rtt_p99_us": f.rt99,
        "realtime_rtt_p999_us": f.rt999, "realtime_rtt_max_us": f.rtmax,
        "bare_zenoh_rtt_p50_us": f.z50, "bare_zenoh_rtt_p99_us": f.z99,
        "ratio_p50": f.rt50 / f.z50, "ratio_p99": f.rt99 / f.z99,
        "in_plant": a.in_plant, "bare_zenoh_miss_share": f.bare_miss,
        "deadline_miss_share": f.miss_share, "worst_robot_miss_share": f.worst_robot_share,
        "late_cmds": f.late_cmds, "tick_late_p99_us": f.late99, "tick_late_max_us": f.late_max,
        "threads": per(&|u| serde_json::json!(u.threads)),
        "realtime_messages_per_s": f.rt_msgs_per_s,
        "realtime_robot_messages_per_s": f.rt_robot_msgs_per_s, "bare_zenoh_pairs": f.pairs,
        "rt_priority": a.rt_priority,
        "pin": a.pin,
        "lockstep_mcap": {"received": lock_rec.received, "written": lock_rec.written, "dropped": lock_rec.dropped, "messages_per_s": f.lock_msgs_per_s},
        "realtime_mcap": {"received": rt_rec.received, "written": rt_rec.written, "dropped": rt_rec.dropped, "completeness": f.rt_completeness},
        "tracker_lost": f.tracker_lost,
        "processes": per(&|u| serde_json::json!({"cpu_s": u.cpu_s, "peak_rss_mib": u.peak_rss_kib as f64 / 1024.0})),
        "rss_growth_after_first_minute": per(&|u| serde_json::json!(u.growth_after_first_minute())),
        "rss_mib_each_minute": per(&|u| serde_json::json!(u.rss_mib_each_minute())),
        "realtime_wall_s": f.realtime_wall_s,
        "hops": hops,
    })
}

/// `CPU s / peak MiB / threads` of process `k`.
fn usage_cell(usage: &UsageByProcess, k: &str) -> String {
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
}

/// The bench as a Markdown table (and the hops' table with `--hops`).
fn print_table(a: &Args, f: &Figures, usage: &UsageByProcess, hops: &[Hop]) {
    let Figures {
        n,
        size,
        pairs,
        cores,
        steps,
        rt50,
        rt99,
        rt999,
        rtmax,
        z50,
        z99,
        ..
    } = *f;
    let (late_cmds, late99, late_max) = (f.late_cmds, f.late99, f.late_max);
    let (rt_msgs_per_s, rt_robot_msgs_per_s) = (f.rt_msgs_per_s, f.rt_robot_msgs_per_s);
    println!("| robots | batch | law | cores | lockstep robot-steps/s | rtt p50 / p99 / p99.9 / max (µs) | bare Zenoh p50 / p99 (µs, {size} B, {pairs} pair(s)) | ratio p50 / p99 | misses fleet / worst robot (late cmds) | bare Zenoh misses | tick lateness p99 / max (µs) | msg/s wire / robot | MCAP recv / written / dropped | recorded vs published | CPU / peak RSS / threads: plant, controller, coordinator |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    println!(
        "| {n} | {} | {} | {cores} | {steps:.0} | {rt50:.0} / {rt99:.0} / {rt999:.0} / {rtmax:.0} | {z50:.0} / {z99:.0} | {:.2} / {:.2} | {:.2} % / {:.2} % ({late_cmds}) | {:.2} % | {late99:.0} / {late_max:.0} | {rt_msgs_per_s:.0} / {rt_robot_msgs_per_s:.0} | {} / {} / {} | {} | {}, {}, {} |",
        if a.batch { "yes" } else { "no" },
        if a.in_plant { "in plant" } else { "separate" },
        rt50 / z50,
        rt99 / z99,
        100.0 * f.miss_share,
        100.0 * f.worst_robot_share,
        100.0 * f.bare_miss,
        f.rt_rec.received,
        f.rt_rec.written,
        f.rt_rec.dropped,
        f.completeness(),
        usage_cell(usage, "plant-sim"),
        usage_cell(usage, "controller"),
        usage_cell(usage, "coordinator"),
    );
    if !hops.is_empty() {
        print_hops(hops, usage);
    }
}

/// The hops' table and the threads of each process.
fn print_hops(hops: &[Hop], usage: &UsageByProcess) {
    println!("\n| hop | p50 (µs) | p99 (µs) | max (µs) | samples |\n|---|---|---|---|---|");
    for h in hops {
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

fn main() -> anyhow::Result<()> {
    let a = Args::parse();
    let bins = bins_dir(&a)?;
    let dir = std::env::temp_dir().join(format!("fleet-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let n = a.scara + a.omni + a.panda;
    if n == 0 {
        bail!("--scara, --omni and --panda are all 0: nothing to run");
    }
    let size = payload_bytes(a.batch, n);
    let interval = (a.dt * 1e6) as u64;
    let count = ((a.realtime_duration / a.dt) as usize).clamp(1000, 20_000);
    // the same topology: one pair per plant/controller node pair in batch mode, else one
    // pair per robot
    let pairs = if a.batch { 1 } else { n };
    let bare = bare_zenoh(&bins, &a, size, pairs, interval, count)?;
    let (lock, _) = run_fleet(&dir, &bins, &a, "lockstep", a.lockstep_duration)?;
    let (rt, usage) = run_fleet(&dir, &bins, &a, "realtime", a.realtime_duration)?;
    let hops = if a.hops { read_hops(&dir)? } else { Vec::new() };
    let _ = std::fs::remove_dir_all(&dir);
    let f = Figures::of(&lock, &rt, &bare, n, size, pairs);
    if a.json {
        println!("{}", json_report(&a, &f, &usage, &hops));
    } else {
        print_table(&a, &f, &usage, &hops);
    }
    Ok(())
}
