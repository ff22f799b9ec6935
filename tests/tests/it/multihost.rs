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
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/fleets/multihost.toml"),
    )
    .expect("deploy/fleets/multihost.toml");
    text.replace("name = \"multihost\"", &format!("name = \"{name}\""))
        .replace("mode = \"realtime\"", &format!("mode = \"{mode}\""))
        .replace("dt = 0.001", &format!("dt = {dt}"))
        .replace("duration = 10.0", &format!("duration = {duration}"))
}

struct Outcome {
    summary: serde_json::Value,
    rec: coordinator::record::Recording,
    out: PathBuf,
}

/// One multi-host fleet at a time (each is eight processes; two cores).
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Runs the script; `None` (with a message) where namespaces cannot be made.
fn run(name: &str, text: &str, extra: &[&str]) -> Option<(TempDir, Outcome)> {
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
    assert!(
        status.status.success(),
        "netns-fleet.sh failed: {}\n{}",
        String::from_utf8_lossy(&status.stderr),
        logs()
    );
    let summary = read_summary(&out);
    let rec = coordinator::record::read_recording(&out.join("run.mcap")).expect("recording");
    Some((dir, Outcome { summary, rec, out }))
}

/// Every robot reached the end with its commands answered, inside its funnels when
/// `funnels` (lockstep: the trajectory does not depend on the machine's load; a realtime
/// run's worst ratios are printed), and the coordinator's recording holds at least `share`
/// of every robot's states (of those in `except`, at least `share_except`, and their funnels
/// are not checked). A realtime loop's states are dropped, not queued, when a link is
/// congested or cut, so a realtime recording may miss some.
fn assert_tracked(
    o: &Outcome,
    ticks: u64,
    funnels: bool,
    share: f64,
    except: &[&str],
    share_except: f64,
) {
    let robots = o.summary["robots"].as_array().unwrap();
    assert_eq!(robots.len(), 5, "three arms and two omni robots");
    for r in robots {
        let id = r["robot"].as_str().unwrap();
        assert_eq!(r["last_seq"].as_u64(), Some(ticks), "{id} reached the end");
        let cmds = r["cmds_seen"].as_u64().unwrap_or(0);
        eprintln!(
            "{id}: worst |e_x|/rho_x {:.3}, {cmds} commands seen, {} deadline misses",
            r["worst_ex_ratio"].as_f64().unwrap_or(f64::NAN),
            r["deadline_misses"]
        );
        let want = if except.contains(&id) {
            share_except
        } else {
            share
        };
        assert!(
            cmds as f64 >= want * ticks as f64,
            "{id}: {cmds} of {ticks} commands"
        );
        if funnels && !except.contains(&id) {
            assert!(
                r["worst_ex_ratio"].as_f64().unwrap() < 1.0,
                "{id}: |e_x| < rho_x: {r}"
            );
            assert_eq!(r["ticks_outside_x"].as_u64(), Some(0), "{id}");
        }
        let states = o
            .rec
            .messages
            .iter()
            .filter(|m| m.topic.ends_with(&format!("/robot/{id}/state")))
            .filter_map(|m| serde_json::from_slice::<StateMsg>(&m.data).ok())
            .map(|s| s.seq)
            .collect::<std::collections::BTreeSet<u64>>()
            .len();
        assert!(
            states as f64 >= want * (ticks + 1) as f64,
            "{id}: {states} of {} states recorded",
            ticks + 1
        );
    }
}

#[test]
fn mixed_fleet_across_three_hosts_through_routers_lockstep() {
    let Some((_d, o)) = run("mh-lock", &manifest("mhlock", "lockstep", 0.001, 3.0), &[]) else {
        return;
    };
    assert_tracked(&o, 3000, true, 1.0, &[], 1.0);
}

/// Realtime at 200 Hz: through two routers a debug build's round trip is 0.7–1.4 ms here, so
/// 1 kHz would be all deadline misses (see the README's multi-machine section). The funnels
/// are checked in lockstep above.
#[test]
fn mixed_fleet_across_three_hosts_through_routers_realtime() {
    let Some((_d, o)) = run("mh-rt", &manifest("mhrt", "realtime", 0.005, 6.0), &[]) else {
        return;
    };
    assert_tracked(&o, 1200, false, 0.9, &[], 0.9);
}

/// Realtime at 200 Hz: lockstep through the access-controlled routers stalled in 3 of 5
/// runs here, batched or not (the limitation in the README's security section).
#[test]
fn mixed_fleet_across_three_hosts_with_tls_and_access_control() {
    if Command::new("openssl").arg("version").output().is_err() {
        eprintln!("SKIPPED multi-host TLS test: openssl (for make-certs.sh) is not installed");
        return;
    }
    let Some((_d, o)) = run(
        "mh-tls",
        &manifest("mhtls", "realtime", 0.005, 5.0),
        &["--tls"],
    ) else {
        return;
    };
    assert_tracked(&o, 1000, false, 0.9, &[], 0.9);
    assert!(o.out.join("certs/router.pem").exists());
}

/// The mobile host's link is cut for 2 s mid-run: its robots (controllers on the coordinator's
/// host) safe-stop and resume; the arms, whose plant and controller share their host, track
/// on undisturbed; the coordinator reports the interval it heard nothing from the mobile
/// robots.
#[test]
fn cutting_a_host_link_safe_stops_the_robots_behind_it_and_they_resume() {
    let Some((_d, o)) = run(
        "mh-cut",
        &manifest("mhcut", "realtime", 0.005, 10.0),
        &["--cut", "mobile", "4", "2"],
    ) else {
        return;
    };
    // the mobile robots' 2 s without a link are 400 of their 2001 ticks
    assert_tracked(&o, 2000, false, 0.9, &["omni-1", "omni-2"], 0.7);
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
    for arm in ["scara-1", "scara-2", "scara-3"] {
        assert!(
            !events
                .iter()
                .any(|e| e.robot.as_deref() == Some(arm) && e.kind == protocol::SAFE_STOP_EVENT),
            "{arm} stopped, though its loop never crossed the cut link"
        );
    }
}
