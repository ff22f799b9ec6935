//! `fleet-bench`: the fleet's throughput and latency beside bare Zenoh, measured in one run.
//!
//! 1. bare Zenoh: `zenoh-pingpong` between two processes, payload = one encoded SCARA state,
//!    one ping per control period;
//! 2. lockstep: the fleet (coordinator + plant-sim + controller processes) as fast as it goes:
//!    robot-steps per second;
//! 3. realtime at dt: state→command round trip p50/p99 and deadline misses.
//!
//! It prints a Markdown table and, with `--json`, one JSON object. Figures, not assertions:
//! the machine is shared and noisy.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

use anyhow::{bail, Context};
use clap::Parser;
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
    /// Print one JSON object instead of the table.
    #[arg(long)]
    json: bool,
}

fn manifest(a: &Args, mode: &str, duration: f64) -> String {
    let mut s = format!(
        "[run]\nname = \"bench\"\nduration = {duration}\ndt = {}\nmode = \"{mode}\"\n\n\
         [references.circle]\ntype = \"circle\"\ncenter = [1.2, 0.0]\nradius = 0.3\nomega = 0.5\n\n\
         [references.ring]\ntype = \"circle\"\ncenter = [0.0, 0.0]\nradius = 0.5\nomega = 0.1\n",
        a.dt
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
    s
}

fn free_port() -> anyhow::Result<u16> {
    Ok(std::net::TcpListener::bind("127.0.0.1:0")?
        .local_addr()?
        .port())
}

fn run_fleet(
    dir: &Path,
    bins: &Path,
    a: &Args,
    mode: &str,
    duration: f64,
) -> anyhow::Result<serde_json::Value> {
    let m = dir.join(format!("{mode}.toml"));
    std::fs::write(&m, manifest(a, mode, duration))?;
    let out = dir.join(mode);
    let status = Command::new(bins.join("coordinator"))
        .args(["run"])
        .arg(&m)
        .arg("--out")
        .arg(&out)
        .arg("--bin-dir")
        .arg(bins)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .context("running the coordinator")?;
    if !status.success() {
        bail!(
            "{mode} run failed ({status}); rerun `coordinator run {}` to see why",
            m.display()
        );
    }
    Ok(serde_json::from_str(&std::fs::read_to_string(
        out.join("summary.json"),
    )?)?)
}

fn bare_zenoh(
    bins: &Path,
    size: usize,
    interval_us: u64,
    count: usize,
) -> anyhow::Result<serde_json::Value> {
    let port = free_port()?;
    let ep = format!("tcp/127.0.0.1:{port}");
    let mut pong = Command::new(bins.join("zenoh-pingpong"))
        .args(["--no-multicast-scouting", "-l", &ep, "pong"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .context("starting zenoh-pingpong pong")?;
    std::thread::sleep(Duration::from_millis(300));
    let out = Command::new(bins.join("zenoh-pingpong"))
        .args([
            "--no-multicast-scouting",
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
    let n = a.scara + a.omni;
    if n == 0 {
        bail!("--scara and --omni are both 0: nothing to run");
    }
    // the payload of one SCARA state message
    let size = StateMsg {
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
    }
    .encode()
    .len();
    let interval = (a.dt * 1e6) as u64;
    let count = ((a.realtime_duration / a.dt) as usize).clamp(1000, 20_000);
    let bare = bare_zenoh(&bins, size, interval, count)?;
    let lock = run_fleet(&dir, &bins, &a, "lockstep", a.lockstep_duration)?;
    let rt = run_fleet(&dir, &bins, &a, "realtime", a.realtime_duration)?;
    let _ = std::fs::remove_dir_all(&dir);

    let steps = lock["robot_steps_per_s"].as_f64().unwrap_or(0.0);
    let f = |v: &serde_json::Value, k: &str| v[k].as_f64().unwrap_or(f64::NAN);
    let (rt50, rt99) = (f(&rt["fleet_rtt"], "p50_us"), f(&rt["fleet_rtt"], "p99_us"));
    let (z50, z99) = (f(&bare, "p50_us"), f(&bare, "p99_us"));
    let ticks = rt["ticks"].as_u64().unwrap_or(0);
    let misses: u64 = rt["robots"]
        .as_array()
        .map(|r| r.iter().filter_map(|x| x["deadline_misses"].as_u64()).sum())
        .unwrap_or(0);
    let miss_share = misses as f64 / (ticks.max(1) * n as u64) as f64;
    let cores = std::thread::available_parallelism()
        .map(|c| c.get())
        .unwrap_or(0);
    let rec = |v: &serde_json::Value, k: &str| -> u64 {
        v["recording"]["channels"]
            .as_object()
            .map(|c| c.values().filter_map(|x| x[k].as_u64()).sum())
            .unwrap_or(0)
    };
    let lock_msgs_per_s =
        rec(&lock, "received") as f64 / lock["wall_time_s"].as_f64().unwrap_or(f64::NAN);
    let report = serde_json::json!({
        "robots": n, "scara": a.scara, "omni": a.omni, "dt": a.dt, "cores": cores, "payload_bytes": size,
        "lockstep_robot_steps_per_s": steps,
        "realtime_rtt_p50_us": rt50, "realtime_rtt_p99_us": rt99,
        "bare_zenoh_rtt_p50_us": z50, "bare_zenoh_rtt_p99_us": z99,
        "ratio_p50": rt50 / z50, "ratio_p99": rt99 / z99,
        "deadline_miss_share": miss_share,
        "lockstep_mcap": {"received": rec(&lock, "received"), "written": rec(&lock, "written"), "dropped": rec(&lock, "dropped"), "messages_per_s": lock_msgs_per_s},
        "realtime_mcap": {"received": rec(&rt, "received"), "written": rec(&rt, "written"), "dropped": rec(&rt, "dropped")},
    });
    if a.json {
        println!("{report}");
    } else {
        println!("| robots | cores | lockstep robot-steps/s | realtime rtt p50 / p99 (µs) | bare Zenoh p50 / p99 (µs, {size} B) | ratio p50 / p99 | deadline misses | MCAP lockstep recv/written/dropped (msg/s) | MCAP realtime recv/written/dropped |");
        println!("|---|---|---|---|---|---|---|---|---|");
        println!(
            "| {n} | {cores} | {steps:.0} | {rt50:.0} / {rt99:.0} | {z50:.0} / {z99:.0} | {:.2} / {:.2} | {:.2} % | {}/{}/{} ({lock_msgs_per_s:.0}) | {}/{}/{} |",
            rt50 / z50,
            rt99 / z99,
            100.0 * miss_share,
            rec(&lock, "received"),
            rec(&lock, "written"),
            rec(&lock, "dropped"),
            rec(&rt, "received"),
            rec(&rt, "written"),
            rec(&rt, "dropped"),
        );
    }
    Ok(())
}
