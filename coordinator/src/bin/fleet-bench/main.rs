//! `fleet-bench`: the fleet's throughput and latency beside bare Zenoh, measured in one run.
//!
//! 1. bare Zenoh: `zenoh-pingpong` between two processes, payload = one encoded state message
//!    (or one state batch in `--batch` mode), one ping per control period;
//! 2. lockstep: the fleet (coordinator + plant-sim + controller processes, started here) as
//!    fast as it goes: robot-steps per second;
//! 3. realtime at dt, the coordinator recording: state→command round trip p50/p99/p99.9/max,
//!    deadline misses (fleet and worst robot), messages per second, MCAP received / written /
//!    dropped, CPU time and peak memory of each process, and memory growth after the first
//!    minute (sampled every second). With `--foxglove` its coordinator also serves Foxglove,
//!    with `--foxglove-client` one client (the tests' Node client) is connected to it, and
//!    `--no-3d` turns the view off entirely (docs/foxglove.md, docs/bench/foxglove-cost.sh).
//!
//! It prints a Markdown table and, with `--json`, one JSON object. Figures, not assertions:
//! the machine is shared and noisy.

mod args;
mod bare;
mod fleet_run;
mod report;

use std::path::{Path, PathBuf};

use anyhow::bail;
use clap::Parser;
use coordinator::hops::Hop;
use protocol::{StateMsg, WireMessage};

use args::Args;
use bare::bare_zenoh;
use fleet_run::run_fleet;
use report::{json_report, print_table, Figures};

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

/// What the connected Foxglove client received (its JSON report): messages and bytes over
/// every channel, or null without a client.
fn foxglove_client_report(dir: &Path) -> serde_json::Value {
    let Ok(text) = std::fs::read_to_string(dir.join("foxglove-client.json")) else {
        return serde_json::Value::Null;
    };
    let Ok(v) = serde_json::from_str::<serde_json::Value>(text.trim()) else {
        return serde_json::json!({ "error": "no report", "output": text });
    };
    let received = v["received"].as_object().cloned().unwrap_or_default();
    let sum = |k: &str| received.values().filter_map(|r| r[k].as_u64()).sum::<u64>();
    serde_json::json!({
        "messages": sum("count"), "bytes": sum("bytes"), "channels": received.len(),
        "error": v["error"],
    })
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
    let client = foxglove_client_report(&dir);
    let _ = std::fs::remove_dir_all(&dir);
    let f = Figures::of(&lock, &rt, &bare, n, size, pairs);
    if a.json {
        let mut j = json_report(&a, &f, &usage, &hops);
        j["foxglove"] = a.serves_foxglove().into();
        j["no_3d"] = a.no_3d.into();
        j["foxglove_client"] = client;
        println!("{j}");
    } else {
        if let Some(m) = client.get("messages") {
            println!("foxglove client: {m} messages received");
        }
        print_table(&a, &f, &usage, &hops);
    }
    Ok(())
}
