//! Issue 7: `fleet-bench` runs end to end for a small fleet and reports complete, consistent
//! figures (never a wall-clock threshold: the machine is shared).

use std::process::Command;

use crate::harness::*;

fn fleet_bench(args: &[&str]) -> serde_json::Value {
    let out = Command::new(bin("fleet-bench"))
        .args(args)
        .args([
            "--lockstep-duration",
            "0.2",
            "--realtime-duration",
            "1",
            "--json",
        ])
        .output()
        .expect("fleet-bench runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("one JSON object")
}

#[test]
fn fleet_bench_reports_complete_figures_for_a_small_batched_fleet() {
    let r = fleet_bench(&[
        "--scara",
        "1",
        "--omni",
        "1",
        "--panda",
        "1",
        "--batch",
        "--telemetry-every",
        "5",
    ]);
    assert_eq!(r["robots"], 3);
    // batch mode's bare-Zenoh baseline is one pair (one batch per node pair and tick)
    assert_eq!(r["bare_zenoh_pairs"], 1);
    assert_eq!(r["batch"], true);
    let f = |k: &str| r[k].as_f64().unwrap_or_else(|| panic!("{k} missing: {r}"));
    assert!(f("lockstep_robot_steps_per_s") > 0.0);
    let (p50, p99, p999, max) = (
        f("realtime_rtt_p50_us"),
        f("realtime_rtt_p99_us"),
        f("realtime_rtt_p999_us"),
        f("realtime_rtt_max_us"),
    );
    assert!(p50 > 0.0 && p50 <= p99 && p99 <= p999 && p999 <= max, "{r}");
    assert!(f("bare_zenoh_rtt_p50_us") > 0.0);
    assert!((f("ratio_p50") - p50 / f("bare_zenoh_rtt_p50_us")).abs() < 1e-9);
    let miss = f("deadline_miss_share");
    assert!((0.0..=1.0).contains(&miss) && f("worst_robot_miss_share") >= miss);
    for case in ["lockstep_mcap", "realtime_mcap"] {
        let m = &r[case];
        let (recv, written, dropped) = (
            m["received"].as_u64().unwrap(),
            m["written"].as_u64().unwrap(),
            m["dropped"].as_u64().unwrap(),
        );
        assert!(recv > 0 && recv == written + dropped, "{case}: {m}");
    }
    // lockstep records a state batch and a command batch per tick (201 ticks), each
    // carrying all three robots, whose states and commands the coordinator counts
    assert!(r["lockstep_mcap"]["written"].as_u64().unwrap() >= 2 * 201);
    // batches carry several robots: more robot messages than messages on the wire (an
    // unbatched fleet has fewer, below). Not a fixed ratio: about 2.7 here when quiet, but
    // under load deadline-miss events (one wire message, no robot's) and dropped command
    // batches change the mix (1.9 beside two busy loops)
    let wire = f("realtime_messages_per_s");
    let robot = f("realtime_robot_messages_per_s");
    assert!(robot > wire, "3 robots per batch: {robot} vs {wire}");
    for p in ["plant-sim", "controller", "coordinator"] {
        let u = &r["processes"][p];
        assert!(u["cpu_s"].as_f64().unwrap() > 0.0, "{p}: {u}");
        assert!(u["peak_rss_mib"].as_f64().unwrap() > 1.0, "{p}: {u}");
    }
}

#[test]
fn fleet_bench_measures_bare_zenoh_with_one_pair_per_robot_when_unbatched() {
    let r = fleet_bench(&["--scara", "2", "--omni", "1", "--telemetry-every", "5"]);
    assert_eq!(r["robots"], 3);
    assert_eq!(r["batch"], false);
    assert_eq!(r["bare_zenoh_pairs"], 3);
    let f = |k: &str| r[k].as_f64().unwrap_or_else(|| panic!("{k} missing: {r}"));
    assert!(
        f("bare_zenoh_rtt_p50_us") > 0.0
            && f("bare_zenoh_rtt_p50_us") <= f("bare_zenoh_rtt_p99_us")
    );
    // per-robot keys: every recorded message is one robot's
    let (wire, robot) = (
        f("realtime_messages_per_s"),
        f("realtime_robot_messages_per_s"),
    );
    assert!(robot <= wire && robot > 0.5 * wire, "{robot} vs {wire}");
}
