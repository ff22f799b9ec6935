//! Step 2, launching: the realtime preflight, the CPU placement, spawning the local nodes,
//! and pinning this coordinator.

use std::path::Path;

use node_runtime::zenoh_args::CommonArgs;
use protocol::Mode;

use super::node_logs::NodeLogs;
use super::spawn::{bin_dir, free_port, spawn, Node};
use super::{Pin, RunError, RunOptions};
use crate::fleet::Fleet;
use crate::rate_window::Probes;

/// Spawned nodes exit once no coordinator has been alive for this long (s).
const ORPHAN_GRACE_S: f64 = 10.0;

/// Where a realtime run's processes go: (the loop's CPUs, the coordinator's CPUs).
pub type Placement = (Vec<usize>, Vec<usize>);

/// Whether `pin` asks for the loop on a CPU of its own (`separate`: some robot has a
/// controller process).
pub fn wants_pin(pin: Pin, separate: bool) -> bool {
    match pin {
        Pin::Loop => true,
        Pin::Auto => separate,
        Pin::Off => false,
    }
}

/// The coordinator's CPUs: `--cpus` when given, else the placement's rest, else none.
pub fn coordinator_cpus(cpus: &[usize], placement: Option<&Placement>) -> Option<Vec<usize>> {
    match (placement, cpus.is_empty()) {
        (_, false) => Some(cpus.to_vec()),
        (Some((_, ours)), true) => Some(ours.clone()),
        (None, true) => None,
    }
}

/// `1,2,3`.
pub fn cpu_list(cpus: &[usize]) -> String {
    cpus.iter()
        .map(usize::to_string)
        .collect::<Vec<_>>()
        .join(",")
}

/// Runs the preflight, spawns the local nodes (unless `no_spawn`) and pins this coordinator.
pub async fn launch(
    opts: &RunOptions,
    fleet: &Fleet,
    zargs: &CommonArgs,
) -> Result<Vec<Node>, RunError> {
    let spawning = !opts.no_spawn;
    let realtime = fleet.manifest.run.mode == Mode::Realtime;
    let separate = fleet.robots.iter().any(|r| !r.in_plant());
    let placement = (spawning && realtime && wants_pin(opts.pin, separate))
        .then(node_runtime::affinity::loop_and_rest)
        .flatten()
        .map(|(last, rest)| (vec![last], rest));
    let nodes = if spawning {
        spawn_nodes(opts, fleet, zargs, placement.as_ref())?
    } else {
        Vec::new()
    };
    pin_coordinator(opts, placement.as_ref())?;
    Ok(nodes)
}

/// Refused before any run starts: a wrong `--cpus` names the CPU.
fn pin_coordinator(opts: &RunOptions, placement: Option<&Placement>) -> Result<(), RunError> {
    let Some(ours) = coordinator_cpus(&opts.cpus, placement) else {
        return Ok(());
    };
    node_runtime::affinity::pin_all_threads(&ours)?;
    match placement {
        Some((loop_cpus, _)) => eprintln!(
            "placement: the loop's nodes on CPU {}, the coordinator on CPU {} (--pin off to leave it to the OS)",
            cpu_list(loop_cpus),
            cpu_list(&ours)
        ),
        None => eprintln!("placement: the coordinator on CPU {}", cpu_list(&ours)),
    }
    Ok(())
}

/// What a spawned node needs to find this fleet and this coordinator.
struct NodeArgs<'a> {
    fleet: &'a str,
    placement: Option<&'a Placement>,
    /// The session's Zenoh settings (loopback endpoints chosen when none were given).
    zargs: &'a CommonArgs,
    /// The Zenoh flags as given.
    given: &'a CommonArgs,
}

impl NodeArgs<'_> {
    /// A node's command line, listening on `listen` and connecting to `connect`.
    fn args(&self, listen: &str, connect: Vec<String>) -> Vec<String> {
        let mut a = vec![
            "--fleet".to_string(),
            self.fleet.to_string(),
            "--exit-on-stop".into(),
            // never outlive this coordinator; the grace lets a new one attach
            "--orphan-timeout".into(),
            ORPHAN_GRACE_S.to_string(),
        ];
        if let Some((loop_cpus, _)) = self.placement {
            a.push("--cpus".into());
            a.push(cpu_list(loop_cpus));
            // on the loop's one CPU, the threads that carry its messages come right after the
            // tick thread and before the tap and telemetry (docs/benchmarks/2026-12-25.md)
            a.push("--loop-priority".into());
            a.push(node_runtime::rt_priority::LOOP_PRIORITY.to_string());
        }
        let mut z = CommonArgs {
            listen: vec![listen.to_string()],
            connect,
            no_multicast_scouting: self.zargs.no_multicast_scouting,
            ..CommonArgs::default()
        };
        if self.zargs.config.is_some() || !self.given.connect.is_empty() {
            z = self.given.clone();
        }
        a.extend(z.to_args());
        a
    }
}

/// Spawns plant-sim, and the controller when some robot's law runs outside its plant.
fn spawn_nodes(
    opts: &RunOptions,
    fleet: &Fleet,
    zargs: &CommonArgs,
    placement: Option<&Placement>,
) -> Result<Vec<Node>, RunError> {
    let dir = bin_dir(opts.bin_dir.as_deref())?;
    let sink = opts.node_log_sink.clone().unwrap_or_default();
    let logs = NodeLogs::of(opts.out.as_deref(), &sink);
    if let NodeLogs::Files(d) = &logs {
        eprintln!("the nodes' output: {}", d.join("<node>.log").display());
    }
    let coord_ep = zargs
        .listen
        .first()
        .cloned()
        .or_else(|| zargs.connect.first().cloned());
    let plant_ep = format!("tcp/127.0.0.1:{}", free_port()?);
    let ctl_ep = format!("tcp/127.0.0.1:{}", free_port()?);
    let na = NodeArgs {
        fleet: fleet.name(),
        placement,
        zargs,
        given: &opts.zenoh,
    };
    let mut nodes = vec![spawn(
        &dir,
        "plant-sim",
        "plant-sim",
        &na.args(&plant_ep, coord_ep.iter().cloned().collect()),
        &logs,
    )?];
    if fleet.robots.iter().any(|r| !r.in_plant()) {
        let connect = coord_ep.iter().cloned().chain([plant_ep.clone()]).collect();
        nodes.push(spawn(
            &dir,
            "controller",
            "controller",
            &na.args(&ctl_ep, connect),
            &logs,
        )?);
    }
    Ok(nodes)
}

/// Whether `run` probes this machine before starting: a realtime run whose nodes it spawns,
/// unless `--no-preflight`.
pub fn wants_preflight(opts: &RunOptions, fleet: &Fleet) -> bool {
    !opts.no_spawn && fleet.manifest.run.mode == Mode::Realtime && !opts.no_preflight
}

/// Probes this machine for the run's period (about a second per loop placement in the fleet)
/// and prints what to expect; the probes bound each robot's [rate window](crate::rate_window)
/// from below.
pub async fn preflight(fleet: &Fleet, bin_dir: &Path) -> Probes {
    let (dt, budget) = (fleet.manifest.run.dt, fleet.manifest.run.miss_budget);
    let in_plant = fleet.robots.iter().any(|r| r.in_plant());
    let separate = fleet.robots.iter().any(|r| !r.in_plant());
    let dir = bin_dir.to_path_buf();
    let probes = tokio::task::spawn_blocking(move || probe(&dir, dt, budget, in_plant, separate))
        .await
        .unwrap_or_default();
    for p in probes.tick.iter().chain(&probes.zenoh) {
        eprintln!("{}", p.line(dt, budget));
    }
    if probes
        .tick
        .iter()
        .chain(&probes.zenoh)
        .any(|p| p.expected_miss_share > budget)
    {
        eprintln!(
            "preflight: this machine is not expected to keep the {:.1} ms period within the miss budget (--no-preflight skips the probe)",
            dt * 1e3
        );
    }
    probes
}

/// The probes themselves (blocking): the tick thread's if some law runs in its plant, Zenoh's
/// round trip if some runs in a controller process.
pub fn probe(bin_dir: &Path, dt: f64, budget: f64, in_plant: bool, separate: bool) -> Probes {
    use crate::preflight::{probe_ticks, probe_zenoh, Probe};
    Probes {
        tick: in_plant
            .then(|| {
                Probe::of(
                    "tick (laws in the plant)",
                    probe_ticks(dt, 1.0, 20.0),
                    dt,
                    budget,
                )
            })
            .flatten(),
        zenoh: separate
            .then(|| {
                Probe::of(
                    "loop (controller process)",
                    probe_zenoh(bin_dir, dt, 1.0),
                    dt,
                    budget,
                )
            })
            .flatten(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn auto_pins_only_a_loop_that_crosses_processes() {
        assert!(wants_pin(Pin::Auto, true));
        assert!(!wants_pin(Pin::Auto, false));
        assert!(wants_pin(Pin::Loop, false));
        assert!(!wants_pin(Pin::Off, true));
    }

    #[test]
    fn explicit_cpus_win_over_the_placement() {
        let placement: Placement = (vec![3], vec![0, 1, 2]);
        assert_eq!(coordinator_cpus(&[5], Some(&placement)), Some(vec![5]));
        assert_eq!(coordinator_cpus(&[], Some(&placement)), Some(vec![0, 1, 2]));
        assert_eq!(coordinator_cpus(&[], None), None);
        assert_eq!(cpu_list(&[0, 1, 2]), "0,1,2");
    }

    #[test]
    fn spawned_nodes_get_the_fleet_the_grace_the_loop_cpu_and_its_priority() {
        let zargs = CommonArgs {
            no_multicast_scouting: true,
            ..CommonArgs::default()
        };
        let placement: Placement = (vec![3], vec![0, 1]);
        let na = NodeArgs {
            fleet: "demo",
            placement: Some(&placement),
            zargs: &zargs,
            given: &CommonArgs::default(),
        };
        let a = na.args("tcp/127.0.0.1:7000", vec!["tcp/127.0.0.1:7001".into()]);
        let at = |flag: &str| a.iter().position(|x| x == flag).map(|i| a[i + 1].as_str());
        assert_eq!(at("--fleet"), Some("demo"));
        assert_eq!(at("--orphan-timeout"), Some("10"));
        assert_eq!(at("--cpus"), Some("3"));
        assert_eq!(
            at("--loop-priority"),
            Some("60"),
            "the loop's threads below the tick's 80"
        );
        assert!(a.contains(&"--exit-on-stop".to_string()));
        assert!(a.contains(&"tcp/127.0.0.1:7000".to_string()), "{a:?}");
        assert!(a.contains(&"tcp/127.0.0.1:7001".to_string()), "{a:?}");
    }
}
