//! Issue 9: three hosts on one machine — network namespaces joined by veth links, built by
//! `deploy/multihost/netns-fleet.sh` exactly as a user runs it — a coordinator host and two
//! robot hosts (arms on one, mobile robots on the other, whose controllers run on the
//! coordinator's host), one Zenoh router per host, every process what
//! `coordinator plan --host H` prints for its host.

use std::path::{Path, PathBuf};
use std::process::Command;

use protocol::{EventMsg, StateMsg};

use crate::harness::*;

fn script() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/multihost/netns-fleet.sh")
}

/// `deploy/fleets/multihost.toml` with this test's mode, period and length.
fn manifest(name: &str, mode: &str, dt: f64, duration: f64) -> String {
    manifest_of("multihost", name, mode, dt, duration)
}

/// `deploy/fleets/<file>.toml` (a `[deploy]` fleet named `<file>`) with this test's name,
/// mode, period and length.
fn manifest_of(file: &str, name: &str, mode: &str, dt: f64, duration: f64) -> String {
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../deploy/fleets/{file}.toml")),
    )
    .expect("the deploy manifest");
    text.replace(&format!("name = \"{file}\""), &format!("name = \"{name}\""))
        .replace("mode = \"realtime\"", &format!("mode = \"{mode}\""))
        .replace("dt = 0.001", &format!("dt = {dt}"))
        .replace("duration = 10.0", &format!("duration = {duration}"))
}

struct Outcome {
    summary: coordinator::run_summary::RunSummary,
    rec: coordinator::record::Recording,
    out: PathBuf,
}

/// One multi-host fleet at a time (each is eight processes; two cores).
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Runs the script, which must exit with `expect` (the coordinator's status: 0, or 5 when a
/// robot broke its guarantee); `None` (with a message) where namespaces cannot be made.
fn run(name: &str, text: &str, extra: &[&str], expect: i32) -> Option<(TempDir, Outcome)> {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    if let Err(why) = crate::netns::Netns::available() {
        eprintln!("SKIPPED multi-host test: cannot create network namespaces here ({why})");
        return None;
    }
    let dir = TempDir::new(name);
    let path = dir.write("fleet.toml", text);
    let out = dir.path().join("out");
    let bins = bin("coordinator");
    let status = Command::new(script())
        .arg(&path)
        .arg(&out)
        .args(extra)
        .args(["--bin-dir", &bins.parent().unwrap().display().to_string()])
        .output()
        .expect("the script runs");
    let logs = || {
        let mut s = String::new();
        for e in std::fs::read_dir(out.join("logs"))
            .into_iter()
            .flatten()
            .flatten()
        {
            let t = std::fs::read_to_string(e.path()).unwrap_or_default();
            let tail: Vec<&str> = t.lines().rev().take(8).collect();
            s += &format!("== {}\n{}\n", e.path().display(), tail.join("\n"));
        }
        s
    };
    assert_eq!(
        status.status.code(),
        Some(expect),
        "netns-fleet.sh: {}\n{}",
        String::from_utf8_lossy(&status.stderr),
        logs()
    );
    let summary = run_summary(&out);
    let rec = coordinator::record::read_recording(&out.join("run.mcap")).expect("recording");
    Some((dir, Outcome { summary, rec, out }))
}

/// Every robot reached the end with its commands answered, and the coordinator's recording
/// holds its states from the first tick to the last.
///
/// * `complete` (lockstep): every state recorded, every command seen, and every robot inside
///   its funnels — the trajectory does not depend on the machine's load.
/// * otherwise (realtime): a realtime loop's states and commands are dropped, not queued, when
///   a link or the machine is congested, so the recording may miss some (89–97 % of them were
///   seen in loaded CI runs, ≥ 96 % alone); what must hold is that the recording covers the
///   whole run: no gap longer than `max_gap` ticks (robots in `except`, whose link is cut,
///   are allowed the cut). The worst funnel ratios are printed, not asserted.
fn assert_tracked(o: &Outcome, ticks: u64, complete: bool, max_gap: u64, except: &[&str]) {
    let robots = &o.summary.robots;
    assert_eq!(robots.len(), 5, "three arms and two omni robots");
    for r in robots {
        let id = r.robot.as_str();
        assert_eq!(r.last_seq, Some(ticks), "{id} reached the end");
        let cmds = r.cmds_seen;
        eprintln!(
            "{id}: worst |e_x|/rho_x {:.3}, {cmds} commands seen, {} deadline misses",
            r.worst_ex_ratio, r.deadline_misses
        );
        let seqs: Vec<u64> = o
            .rec
            .messages
            .iter()
            .filter(|m| m.topic.ends_with(&format!("/robot/{id}/state")))
            .filter_map(|m| serde_json::from_slice::<StateMsg>(&m.data).ok())
            .map(|s| s.seq)
            .collect::<std::collections::BTreeSet<u64>>()
            .into_iter()
            .collect();
        eprintln!("{id}: {} of {} states recorded", seqs.len(), ticks + 1);
        if complete {
            assert_eq!(seqs.len() as u64, ticks + 1, "{id}: every state recorded");
            assert_eq!(cmds, ticks + 1, "{id}: every command seen");
            assert!(r.worst_ex_ratio < 1.0, "{id}: |e_x| < rho_x: {r:?}");
            assert_eq!(r.ticks_outside_x, 0, "{id}");
            continue;
        }
        assert!(cmds > 0, "{id}: no command seen");
        assert_eq!(
            seqs.last().copied(),
            Some(ticks),
            "{id}: the last state recorded"
        );
        let gap = [0]
            .iter()
            .chain(&seqs)
            .zip(&seqs)
            .map(|(a, b)| b - a)
            .max()
            .unwrap_or(u64::MAX);
        if !except.contains(&id) {
            assert!(gap <= max_gap, "{id}: {gap} ticks without a recorded state");
        }
    }
}

#[test]
fn mixed_fleet_across_three_hosts_through_routers_lockstep() {
    let Some((_d, o)) = run(
        "mh-lock",
        &manifest("mhlock", "lockstep", 0.001, 3.0),
        &[],
        0,
    ) else {
        return;
    };
    assert_tracked(&o, 3000, true, 0, &[]);
}

/// Realtime at 200 Hz: through two routers a debug build's round trip is 0.7–1.4 ms here, so
/// 1 kHz would be all deadline misses (see docs/multi-host.md). The funnels
/// are checked in lockstep above, and this run's deadline share depends on the machine's
/// load, so its verdict is only reported.
#[test]
fn mixed_fleet_across_three_hosts_through_routers_realtime() {
    let text = manifest("mhrt", "realtime", 0.005, 6.0);
    let Some((_d, o)) = run("mh-rt", &text, &["--verdict", "report"], 0) else {
        return;
    };
    assert_tracked(&o, 1200, false, 100, &[]);
}

/// `run` with `--tls` (mutual TLS inside QUIC, the routers' access control); `None` (with a
/// message) where openssl, for the certificates, or namespaces are missing.
fn run_tls(name: &str, text: &str, extra: &[&str]) -> Option<(TempDir, Outcome)> {
    if Command::new("openssl").arg("version").output().is_err() {
        eprintln!("SKIPPED multi-host TLS test: openssl (for make-certs.sh) is not installed");
        return None;
    }
    let ran = run(name, text, &[&["--tls"], extra].concat(), 0)?;
    assert!(ran.1.out.join("certs/router.pem").exists());
    Some(ran)
}

/// The same through mutual TLS (inside QUIC) and the routers' access control, in lockstep:
/// every state, every command, every funnel.
#[test]
fn mixed_fleet_across_three_hosts_with_tls_and_access_control_lockstep() {
    let text = manifest("mhtlslock", "lockstep", 0.001, 3.0);
    if let Some((_d, o)) = run_tls("mh-tls-lock", &text, &[]) {
        assert_tracked(&o, 3000, true, 0, &[]);
    }
}

/// The same under the least-privilege access control per node that `coordinator plan
/// --acl-out` generates (the script's `--acl`): every host's router runs the generated
/// config, every node its own certificate (CN `plant.<host>.<fleet>`, …) and `--node-id`;
/// the omni robots' loop crosses two routers. Lockstep: every state, command, funnel.
#[test]
fn mixed_fleet_across_three_hosts_with_per_node_access_control_lockstep() {
    if Command::new("openssl").arg("version").output().is_err() {
        eprintln!("SKIPPED multi-host ACL test: openssl (for make-certs.sh) is not installed");
        return;
    }
    let text = manifest("mhacl", "lockstep", 0.001, 3.0);
    if let Some((_d, o)) = run("mh-acl", &text, &["--acl"], 0) {
        let certs = o.out.join("certs");
        assert!(
            certs.join("controller.control.mhacl.pem").exists(),
            "per-node certificates"
        );
        let router = std::fs::read_to_string(o.out.join("security/router.json5")).unwrap();
        assert!(
            router.contains("plant.mobile.mhacl"),
            "the generated router config"
        );
        assert_tracked(&o, 3000, true, 0, &[]);
    }
}

/// And realtime at 200 Hz through mutual TLS and the access control.
#[test]
fn mixed_fleet_across_three_hosts_with_tls_and_access_control_realtime() {
    let text = manifest("mhtls", "realtime", 0.005, 5.0);
    if let Some((_d, o)) = run_tls("mh-tls", &text, &["--verdict", "report"]) {
        assert_tracked(&o, 1000, false, 100, &[]);
    }
}

/// The mobile host's link is cut for 2 s mid-run: its robots (controllers on the coordinator's
/// host) safe-stop and resume; the arms, whose plant and controller share their host, track
/// on undisturbed; the coordinator reports the interval it heard nothing from the mobile
/// robots. The safe stops broke the run's guarantee, so the script exits 5 (the
/// coordinator's status): what a CI job running a fleet relies on.
#[test]
fn cutting_a_host_link_safe_stops_the_robots_behind_it_and_they_resume() {
    let Some((_d, o)) = run(
        "mh-cut",
        &manifest("mhcut", "realtime", 0.005, 10.0),
        &["--cut", "mobile", "4", "2"],
        coordinator::verdict::EXIT_GUARANTEE_BROKEN as i32,
    ) else {
        return;
    };
    assert_tracked(&o, 2000, false, 100, &["omni-1", "omni-2"]);
    let events: Vec<EventMsg> = o
        .rec
        .messages
        .iter()
        .filter(|m| m.topic.ends_with("/events"))
        .filter_map(|m| serde_json::from_slice::<EventMsg>(&m.data).ok())
        .filter(|e| e.t_end.is_some())
        .collect();
    for robot in ["omni-1", "omni-2"] {
        let of = |kind: &str| {
            events
                .iter()
                .filter(|e| e.robot.as_deref() == Some(robot) && e.kind == kind)
                .map(|e| (e.t_start, e.t_end.unwrap()))
                .collect::<Vec<_>>()
        };
        let stale = of("stale");
        let stops = of(protocol::SAFE_STOP_EVENT);
        eprintln!("{robot}: stale {stale:?}, safe stops {stops:?}");
        assert!(
            stale.iter().any(|(a, b)| b - a > 1.0 && b - a < 6.0),
            "{robot}: the coordinator reported no interval of about the cut: {stale:?}"
        );
        assert!(
            stops.iter().any(|(a, b)| b - a > 1.0),
            "{robot}: no safe stop over the cut (closed after it): {stops:?}"
        );
    }
    // the cut stops the robots behind it for its 2 s (over 1 s, as checked above); an arm
    // may have short stops of its own on a loaded machine (20 late commands in a row), but
    // none of the cut's length
    assert_no_stop_as_long_as_the_cut(&o, &["scara-1", "scara-2", "scara-3"]);
}

/// Safe stops of `robot` in the recording, (start, end); one that opened and was never
/// closed ends at infinity.
fn safe_stops(o: &Outcome, robot: &str) -> Vec<(f64, f64)> {
    let events: Vec<EventMsg> = o
        .rec
        .messages
        .iter()
        .filter(|m| m.topic.ends_with("/events"))
        .filter_map(|m| serde_json::from_slice::<EventMsg>(&m.data).ok())
        .filter(|e| e.robot.as_deref() == Some(robot) && e.kind == protocol::SAFE_STOP_EVENT)
        .collect();
    let mut stops: Vec<(f64, f64)> = events
        .iter()
        .filter_map(|e| e.t_end.map(|end| (e.t_start, end)))
        .collect();
    for open in events.iter().filter(|e| e.t_end.is_none()) {
        if !stops.iter().any(|(a, _)| *a == open.t_start) {
            stops.push((open.t_start, f64::INFINITY));
        }
    }
    stops
}

/// The uplink of the arms' host (its link to the coordinator's host) down for 2 s at 4 s of a
/// 200 Hz realtime run: the arms' plant and controller share that host and its router, so
/// their loop never crosses the cut and none of them stops for the cut's length; the omni
/// robots' loop (plant on `mobile`, controllers on `control`) does not cross it either. Before
/// the plant's tap dropped under congestion in realtime, the router held the arms' plant's
/// traffic behind its tap to the cut link, and every arm safe-stopped for the whole cut.
#[test]
fn cutting_a_hosts_uplink_does_not_stop_the_loops_that_stay_on_that_host() {
    let Some((_d, o)) = run(
        "mh-uplink",
        &manifest("mhup", "realtime", 0.005, 10.0),
        &["--cut", "arms", "4", "2", "--verdict", "report"],
        0,
    ) else {
        return;
    };
    assert_tracked(&o, 2000, false, 100, &["scara-1", "scara-2", "scara-3"]);
    assert_no_stop_as_long_as_the_cut(&o, &["scara-1", "scara-2", "scara-3", "omni-1", "omni-2"]);
}

/// None of `robots`, whose loop does not cross the cut link, safe-stopped for as long as
/// the cut (1 s or more); short stops of their own (a loaded machine) are printed.
fn assert_no_stop_as_long_as_the_cut(o: &Outcome, robots: &[&str]) {
    for robot in robots {
        let stops = safe_stops(o, robot);
        if !stops.is_empty() {
            eprintln!("{robot}: short safe stops of its own (load): {stops:?}");
        }
        assert!(
            stops.iter().all(|(a, b)| b - a < 1.0),
            "{robot} stopped as long as the cut, though its loop never crossed the cut link: \
             {stops:?}"
        );
    }
}

/// The shipped in-plant multi-host example (1 ms ticks) through mutual TLS and the routers'
/// access control: no controller process anywhere (each plant-sim runs its robots' laws,
/// with the plant-controller role), and the recording holds every state, command and
/// telemetry message of every robot: the access control lets a plant-controller publish
/// its robots' commands and telemetry. In lockstep, where the tap is reliable: in realtime
/// it drops under congestion by design (a blocking tap held up a host's router on a cut
/// link, docs/recording.md), and beside two busy loops a realtime run here recorded
/// 14 857 and 14 922 of 15 005 states, so an exact count there measures the machine.
#[test]
fn in_plant_fleet_across_three_hosts_with_tls_records_every_message() {
    let text = manifest_of("multihost-in-plant", "mhip", "lockstep", 0.001, 3.0);
    let Some((_d, o)) = run_tls("mh-ip", &text, &["--verdict", "report"]) else {
        return;
    };
    assert_in_plant_recorded(&o);
}

/// The same (lockstep) under the per-node ACL that `coordinator plan --acl-out` generates: each
/// plant-sim (CN `plant.<host>.<fleet>`) may send its own robots' commands and telemetry as
/// the laws' host, and nothing of the other hosts' robots.
#[test]
fn in_plant_fleet_across_three_hosts_with_per_node_acl_records_every_message() {
    if Command::new("openssl").arg("version").output().is_err() {
        eprintln!("SKIPPED multi-host ACL test: openssl (for make-certs.sh) is not installed");
        return;
    }
    let text = manifest_of("multihost-in-plant", "mhipacl", "lockstep", 0.001, 3.0);
    let Some((_d, o)) = run("mh-ip-acl", &text, &["--acl", "--verdict", "report"], 0) else {
        return;
    };
    assert_in_plant_recorded(&o);
}

/// No controller process, every robot tracked to the end, and every state, command and
/// telemetry message of the 5 robots recorded.
fn assert_in_plant_recorded(o: &Outcome) {
    assert_tracked(o, 3000, true, 100, &[]);
    let logs: Vec<String> = std::fs::read_dir(o.out.join("logs"))
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().to_string())
        .collect();
    assert!(
        !logs.iter().any(|l| l.contains("controller")),
        "no controller process: {logs:?}"
    );
    let mut n: std::collections::BTreeMap<String, u64> = Default::default();
    for m in &o.rec.messages {
        if let Some(kind) = m.topic.rsplit('/').next() {
            if m.topic.contains("/robot/") {
                *n.entry(kind.to_string()).or_default() += 1;
            }
        }
    }
    for kind in ["state", "cmd", "telemetry"] {
        assert_eq!(
            n.get(kind),
            Some(&(5 * 3001)),
            "{kind}: every tick of 5 robots: {n:?}"
        );
    }
}
