//! One fleet run of the bench: plant-sim and controller started here, then
//! `coordinator run --no-spawn`, every process sampled once a second.

use std::collections::BTreeMap;
use std::path::Path;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use anyhow::Context;
use coordinator::bench::Usage;
use coordinator::run_summary::RunSummary;

use crate::args::{manifest, Args};

pub fn free_port() -> anyhow::Result<u16> {
    Ok(node_runtime::ports::free_local_port()?)
}

/// Usage by process name.
pub type UsageByProcess = BTreeMap<String, Usage>;

pub fn zargs(listen: u16, peers: &[u16]) -> Vec<String> {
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

pub fn cpu_list(c: &[usize]) -> String {
    c.iter().map(usize::to_string).collect::<Vec<_>>().join(",")
}

/// One fleet run of the bench: its folder, binaries, flags and mode.
pub struct FleetRun<'a> {
    dir: &'a Path,
    bins: &'a Path,
    a: &'a Args,
    mode: &'a str,
}

impl FleetRun<'_> {
    /// Starts `bin` with `args`, its stderr into `<bin>-<mode>.log`.
    pub fn spawn(&self, bin: &str, args: Vec<String>) -> anyhow::Result<Child> {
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
    pub fn tracing(&self) -> bool {
        self.a.hops && self.mode == "realtime"
    }

    /// The realtime run's placement.
    pub fn placement(&self) -> Option<(usize, Vec<usize>)> {
        self.a.placement().filter(|_| self.mode == "realtime")
    }

    /// A node's command line (`z`: its Zenoh flags).
    pub fn node_args(&self, bin: &str, z: Vec<String>) -> Vec<String> {
        let mut v = [
            // a node never outlives its run's coordinator by more than this (fleet-bench
            // killed mid-run leaves no node behind)
            vec![
                "--fleet".to_string(),
                "bench".into(),
                "--orphan-timeout".into(),
                "30".into(),
            ],
            self.a.rt_args(),
            z,
            self.a.zenoh_cfg_args(),
        ]
        .concat();
        if let Some(cpus) = self.placement().and_then(|_| self.a.node_cpus(bin)) {
            v.extend(["--cpus".into(), cpus]);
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
    pub fn coordinator_args(&self, manifest: &Path, out: &Path, z: Vec<String>) -> Vec<String> {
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
        if self.a.no_3d {
            v.extend(["--foxglove-hz".to_string(), "0".into()]);
        }
        v.extend(z);
        v.extend(self.a.zenoh_cfg_args());
        v
    }

    /// The Foxglove address of the realtime run, when it serves.
    pub fn foxglove_addr(&self) -> anyhow::Result<Option<String>> {
        if !(self.a.serves_foxglove() && self.mode == "realtime") {
            return Ok(None);
        }
        Ok(Some(format!("127.0.0.1:{}", free_port()?)))
    }

    /// The connected client (`--foxglove-client`), its JSON report into `foxglove-client.json`.
    pub fn spawn_client(&self, addr: &str, duration: f64) -> anyhow::Result<Option<Child>> {
        let Some(script) = &self.a.foxglove_client else {
            return Ok(None);
        };
        let out = std::fs::File::create(self.dir.join("foxglove-client.json"))?;
        let err = std::fs::File::create(self.dir.join("foxglove-client.log"))?;
        let timeout_ms = ((duration + 120.0) * 1e3) as u64;
        Command::new("node")
            .arg(script)
            .args(["--url", &format!("ws://{addr}"), "--until-close"])
            .args(["--timeout-ms", &timeout_ms.to_string()])
            .stdout(out)
            .stderr(err)
            .spawn()
            .map(Some)
            .with_context(|| {
                format!(
                    "starting node {} (tests/clients/setup.sh installs it)",
                    script.display()
                )
            })
    }

    /// The coordinator's failure, with its last log lines.
    pub fn failure(&self, status: ExitStatus) -> anyhow::Error {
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
pub fn sample_until_exit(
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
            if let Some(u) = node_runtime::node::process_usage(&pid.to_string()) {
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
pub fn stop_nodes(nodes: Vec<&mut Child>, tracing: bool) -> anyhow::Result<()> {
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
pub fn run_fleet(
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
    let fox = run.foxglove_addr()?;
    let mut cargs = run.coordinator_args(&m, &out, zargs(pc, &peers));
    if let Some(addr) = &fox {
        cargs.extend(["--foxglove".to_string(), addr.clone()]);
    }
    let mut coord = run.spawn("coordinator", cargs)?;
    let mut client = match &fox {
        Some(addr) => run.spawn_client(addr, duration)?,
        None => None,
    };
    let mut pids = vec![("plant-sim", plant.id()), ("coordinator", coord.id())];
    if let Some(c) = &ctl {
        pids.push(("controller", c.id()));
    }
    let mut usage: UsageByProcess = pids
        .iter()
        .map(|(n, _)| (n.to_string(), Usage::default()))
        .collect();
    let status = sample_until_exit(&mut coord, &pids, &mut usage)?;
    if let Some(c) = client.as_mut() {
        // it leaves when the server closes with the run
        let _ = c.wait();
    }
    for (name, pid) in pids.iter().filter(|(n, _)| *n != "coordinator") {
        if let Some(u) = node_runtime::node::process_usage(&pid.to_string()) {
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
