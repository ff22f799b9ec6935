//! Issue 14: where the law runs (`controller = "in-plant"`), what the recording holds of it,
//! and spawned nodes that never outlive their coordinator.

use std::collections::BTreeMap;
use std::path::Path;
use std::time::{Duration, Instant};

use protocol::StateMsg;

use crate::fleet::{assert_states_equal_simulation, States};
use crate::harness::*;
use protocol::manifest::ControllerPlacement;

/// `mixed_manifest` with `[run] controller = "in-plant"` (and `extra` run settings).
fn in_plant_manifest(name: &str, scara: usize, omni: usize, duration: f64, mode: &str) -> String {
    mixed_manifest(name, scara, omni, duration, mode).replacen(
        &format!("mode = \"{mode}\"\n"),
        &format!("mode = \"{mode}\"\ncontroller = \"in-plant\"\n"),
        1,
    )
}

/// Recorded messages per (topic kind, robot): "state", "cmd", "telemetry".
fn counts(file: &Path) -> (BTreeMap<(String, String), u64>, States) {
    let rec = coordinator::record::read_recording(file).expect("recording");
    let mut n = BTreeMap::new();
    let mut states = States::new();
    for m in &rec.messages {
        let parts: Vec<&str> = m.topic.split('/').collect();
        if let ["ppc", _, "robot", robot, kind] = parts[..] {
            *n.entry((kind.to_string(), robot.to_string())).or_insert(0) += 1;
            if kind == "state" {
                let s: StateMsg = serde_json::from_slice(&m.data).expect("state JSON");
                states.entry(s.robot.clone()).or_default().insert(s.seq, s);
            }
        }
    }
    (n, states)
}

/// The laws in the plant's process, lockstep: no controller process, and the recorded
/// trajectory equals the in-process simulation; every state, command and telemetry message
/// of every tick is in the recording.
#[test]
fn in_plant_lockstep_fleet_equals_the_simulation_with_every_message_recorded() {
    let dir = TempDir::new("inplant-lock");
    let manifest = in_plant_manifest("ipl1", 2, 2, 1.0, "lockstep");
    let (mut coord, out) = run_spawning(&dir, &manifest, &["--no-plots"]);
    assert!(coord.wait_ok(START_TIMEOUT).success(), "{}", coord.stderr());
    let (n, states) = counts(&out.join("run.mcap"));
    assert_states_equal_simulation(&manifest, &states);
    for robot in ["arm-0", "arm-1", "omni-0", "omni-1"] {
        for kind in ["state", "cmd", "telemetry"] {
            assert_eq!(
                n.get(&(kind.to_string(), robot.to_string())),
                Some(&1001),
                "{robot} {kind}: ticks 0..=1000 recorded"
            );
        }
    }
    let s = run_summary(&out);
    for r in &s.robots {
        assert_eq!(r.controller, ControllerPlacement::InPlant, "{r:?}");
    }
    // the coordinator started no controller process: nobody else answered (with --out the
    // spawned nodes' output is in out/logs/<node>.log)
    assert!(
        !out.join("logs").join("controller.log").exists(),
        "{}",
        coord.stderr()
    );
    let plant_log = std::fs::read_to_string(out.join("logs").join("plant-sim.log"))
        .expect("the plant-sim's log");
    assert!(
        plant_log.contains("tap thread: messages sent"),
        "{plant_log}"
    );
}

/// One robot in its plant's process, the others through a controller process, batched:
/// both loops in one plant-sim, and still the simulation's trajectory.
#[test]
fn mixed_placement_batched_equals_the_simulation() {
    let dir = TempDir::new("inplant-mixed");
    let manifest = mixed_manifest("ipm1", 2, 1, 1.0, "lockstep")
        .replacen(
            "mode = \"lockstep\"\n",
            "mode = \"lockstep\"\nbatch = true\n",
            1,
        )
        .replacen(
            "id = \"arm-1\"\n",
            "id = \"arm-1\"\ncontroller = \"in-plant\"\n",
            1,
        );
    let (mut coord, out) = run_spawning(&dir, &manifest, &["--no-plots"]);
    assert!(coord.wait_ok(START_TIMEOUT).success(), "{}", coord.stderr());
    let (_, states) = counts(&out.join("run.mcap"));
    assert_states_equal_simulation(&manifest, &states);
    let s = run_summary(&out);
    let placement = |id: &str| s.robot(id).map(|r| r.controller);
    assert_eq!(placement("arm-1"), Some(ControllerPlacement::InPlant));
    assert_eq!(placement("arm-0"), Some(ControllerPlacement::Separate));
    for r in &s.robots {
        assert!(r.cmds_seen >= 1000, "{r:?}");
    }
}

/// Realtime with the laws in the plant: the monitoring path is reliable, so the recording
/// holds every message the plant-sim published (its own count, logged at exit), 0 dropped.
/// The deadline share depends on the machine, so the verdict is only reported here.
#[test]
fn in_plant_realtime_recording_holds_everything_published() {
    let dir = TempDir::new("inplant-rt");
    let manifest = in_plant_manifest("ipr1", 3, 2, 2.0, "realtime");
    let (mut coord, out) = run_spawning(&dir, &manifest, &["--no-plots", "--verdict", "report"]);
    assert!(coord.wait_ok(START_TIMEOUT).success(), "{}", coord.stderr());
    // --pin auto leaves a fleet with every law in its plant to the OS
    assert!(!coord.stderr().contains("placement:"), "{}", coord.stderr());
    let (n, _) = counts(&out.join("run.mcap"));
    let recorded = |kind: &str| -> u64 {
        n.iter()
            .filter(|((k, _), _)| k == kind)
            .map(|(_, c)| *c)
            .sum()
    };
    // the plant-sim's own count of what it published, from its exit log line (in its log)
    let log = std::fs::read_to_string(out.join("logs").join("plant-sim.log"))
        .expect("the plant-sim's log");
    let line = log
        .lines()
        .find(|l| l.contains("tap thread: messages sent"))
        .unwrap_or_else(|| panic!("no count logged: {log}"));
    let field = |name: &str| -> u64 {
        let plain: String = strip_ansi(line);
        let at = plain
            .find(&format!("{name}="))
            .unwrap_or_else(|| panic!("{name} in {plain}"));
        plain[at + name.len() + 1..]
            .split(|c: char| !c.is_ascii_digit())
            .next()
            .unwrap()
            .parse()
            .unwrap()
    };
    assert_eq!(field("queue_dropped"), 0, "{line}");
    for (kind, name) in [
        ("state", "states"),
        ("cmd", "cmds"),
        ("telemetry", "telemetry"),
    ] {
        assert_eq!(recorded(kind), field(name), "{kind}: recorded = published");
        assert_eq!(recorded(kind), 5 * 2001, "{kind}: every tick of 5 robots");
    }
    let s = run_summary(&out);
    let rec = s.recording.as_ref().expect("recording");
    assert_eq!(rec.total().dropped, 0);
    // and the coordinator's own check against the node's end-of-run report, key by key
    let c = rec.completeness.as_ref().expect("completeness checked");
    assert!(c.missing.is_empty(), "{c:?}");
    assert!(c.unreported_robots.is_empty(), "{c:?}");
    assert_eq!(c.published, 3 * 5 * 2001, "{c:?}");
    for ((kind, robot), recorded) in &n {
        let key = format!("ppc/ipr1/robot/{robot}/{kind}");
        let ch = &rec.channels[&key];
        assert_eq!(ch.published, Some(*recorded), "{key}: {ch:?}");
    }
    for r in &s.robots {
        // the law beside the plant: state built → command ready within the period
        let p50 = r.rtt_p50_us.expect("rtt p50");
        assert!(p50 > 0.0 && p50 < 1000.0, "{r:?}");
        assert!(r.tick_late_max_us.is_some(), "{r:?}");
    }
}

fn strip_ansi(s: &str) -> String {
    let mut out = String::new();
    let mut esc = false;
    for c in s.chars() {
        match (esc, c) {
            (false, '\x1b') => esc = true,
            (true, 'm') => esc = false,
            (true, _) => {}
            (false, c) => out.push(c),
        }
    }
    out
}

/// Pids of the live children of `pid` (from /proc).
fn children_of(pid: u32) -> Vec<u32> {
    let mut v = Vec::new();
    for e in std::fs::read_dir("/proc").into_iter().flatten().flatten() {
        let Ok(p) = e.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let stat = std::fs::read_to_string(format!("/proc/{p}/stat")).unwrap_or_default();
        // fields after the parenthesised name: state, ppid
        let rest = stat.rsplit_once(')').map(|(_, r)| r).unwrap_or("");
        let f: Vec<&str> = rest.split_whitespace().collect();
        if f.get(1).and_then(|x| x.parse::<u32>().ok()) == Some(pid) {
            v.push(p);
        }
    }
    v
}

/// Whether `pid` still runs (a zombie does not).
fn running(pid: u32) -> bool {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
    let state = stat
        .rsplit_once(')')
        .and_then(|(_, r)| r.split_whitespace().next().map(str::to_string));
    matches!(state.as_deref(), Some(s) if s != "Z" && s != "X")
}

/// SIGKILL a coordinator that spawned its nodes: they notice its liveliness token is gone
/// and exit after the grace period (10 s) instead of running on for ever.
#[test]
fn spawned_nodes_exit_when_their_coordinator_is_killed() {
    let dir = TempDir::new("orphans");
    let manifest = mixed_manifest("orph1", 1, 1, 300.0, "realtime");
    let (mut coord, out) = run_spawning(&dir, &manifest, &["--no-plots"]);
    let file = out.join("run.mcap");
    wait_for_file(&file, 50_000, &coord); // the run is under way
    let kids = children_of(coord.pid());
    assert_eq!(kids.len(), 2, "plant-sim and controller spawned: {kids:?}");
    coord.kill9();
    let killed = Instant::now();
    while kids.iter().any(|p| running(*p)) {
        assert!(
            killed.elapsed() < Duration::from_secs(60),
            "spawned nodes still running {:?} s after their coordinator died",
            killed.elapsed()
        );
        std::thread::sleep(Duration::from_millis(200));
    }
    let took = killed.elapsed().as_secs_f64();
    eprintln!("orphaned nodes exited {took:.1} s after the coordinator's SIGKILL");
    assert!(took >= 5.0, "they waited for the grace period: {took}");
}

/// The CPUs a process's first thread may run on (its `Cpus_allowed_list`: "0-1,3" → 0, 1, 3).
fn cpus_allowed(pid: u32) -> Vec<usize> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
    let list = status
        .lines()
        .find_map(|l| l.strip_prefix("Cpus_allowed_list:"))
        .unwrap_or("")
        .trim();
    list.split(',')
        .filter(|p| !p.is_empty())
        .flat_map(|p| {
            let (a, b) = p.split_once('-').unwrap_or((p, p));
            a.parse::<usize>().unwrap()..=b.parse::<usize>().unwrap()
        })
        .collect()
}

/// `--pin loop` (what the default `auto` does for a fleet with a controller process),
/// realtime: while the run goes, the spawned plant-sim and controller may run on the last CPU
/// only and the coordinator on the others; the run completes. (On a single-CPU machine
/// nothing is pinned and the run says nothing of it.)
#[test]
fn pin_loop_puts_the_loop_on_one_cpu_and_the_coordinator_on_the_others() {
    let cpus = node_runtime::affinity::allowed_cpus();
    let dir = TempDir::new("pin");
    let manifest = mixed_manifest("pin1", 1, 1, 4.0, "realtime");
    let (mut coord, out) = run_spawning(
        &dir,
        &manifest,
        &["--no-plots", "--pin", "loop", "--verdict", "report"],
    );
    let pid = coord.pid();
    let deadline = Instant::now() + START_TIMEOUT;
    let mut seen = Vec::new();
    while seen.len() < 2 && Instant::now() < deadline {
        seen = children_of(pid)
            .into_iter()
            .filter(|c| {
                let comm = std::fs::read_to_string(format!("/proc/{c}/comm")).unwrap_or_default();
                comm.trim() == "plant-sim" || comm.trim() == "controller"
            })
            .collect();
        std::thread::sleep(Duration::from_millis(50));
    }
    assert_eq!(
        seen.len(),
        2,
        "plant-sim and controller spawned: {}",
        coord.stderr()
    );
    // the nodes pin themselves as they start: wait for the coordinator's line
    while !coord.stderr().contains("placement:") && cpus.len() >= 2 && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(50));
    }
    if cpus.len() >= 2 {
        let (rest, last) = cpus.split_at(cpus.len() - 1);
        // the coordinator prints its line once it has spawned the nodes and pinned itself,
        // but each node pins itself (`--cpus`) only as it starts up, which on a loaded
        // machine can be well after: wait for each node's placement (a node that never
        // pins, or pins elsewhere, still fails, at the deadline)
        for c in &seen {
            while cpus_allowed(*c) != last && Instant::now() < deadline {
                std::thread::sleep(Duration::from_millis(20));
            }
            assert_eq!(cpus_allowed(*c), last, "node {c}");
        }
        assert_eq!(cpus_allowed(pid), rest, "the coordinator");
    }
    assert!(coord.wait_ok(START_TIMEOUT).success(), "{}", coord.stderr());
    assert_eq!(
        cpus.len() >= 2,
        coord
            .stderr()
            .contains("placement: the loop's nodes on CPU")
    );
    let s = run_summary(&out);
    for r in &s.robots {
        assert_eq!(r.last_seq, Some(4000), "{r:?}");
    }
}
