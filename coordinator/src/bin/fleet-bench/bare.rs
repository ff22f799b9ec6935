//! Bare Zenoh's ping-pong, placed as the fleet's loop is.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

use anyhow::{bail, Context};

use crate::args::Args;
use crate::fleet_run::free_port;

/// plant-sim's default `--tick-priority` (SCHED_FIFO of its tick thread).
const PLANT_TICK_PRIORITY: &str = "80";

pub fn bare_zenoh(
    bins: &Path,
    a: &Args,
    size: usize,
    pairs: usize,
    interval_us: u64,
    count: usize,
) -> anyhow::Result<serde_json::Value> {
    // bare Zenoh placed as the fleet's loop is, so the ratio compares like with like
    let cpus = |side: &str| {
        a.node_cpus(side)
            .map(|c| vec!["--cpus".to_string(), c])
            .unwrap_or_default()
    };
    let common = [
        vec!["--pairs".to_string(), pairs.to_string()],
        a.rt_args(),
        a.zenoh_cfg_args(),
        vec!["--no-multicast-scouting".to_string()],
    ]
    .concat();
    let port = free_port()?;
    let ep = format!("tcp/127.0.0.1:{port}");
    let mut pong = Command::new(bins.join("zenoh-pingpong"))
        .args(&common)
        .args(cpus("pong"))
        .args(["-l", &ep, "pong"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .context("starting zenoh-pingpong pong")?;
    std::thread::sleep(Duration::from_millis(300));
    let out = Command::new(bins.join("zenoh-pingpong"))
        .args(&common)
        .args(cpus("ping"))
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
            // the pinging thread wakes as plant-sim's tick thread does (its default
            // `--tick-priority`), so the from-due miss share is the plant's rule on bare Zenoh
            "--tick-priority",
            PLANT_TICK_PRIORITY,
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
