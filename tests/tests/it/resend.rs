//! Issue 30: a lockstep re-send is a transport event, not a tick. A controller that answers
//! one state late (SIGSTOPped for 300 ms mid-run, so the plant re-sends the unanswered state
//! every 50 ms, and the controller, resumed, answers each re-send again with its cached
//! command) leaves a recording with every (robot, kind, seq) once, the re-sends counted in
//! the nodes' Published reports and in `summary.json`, and the recorded = published check
//! complete. Per-robot keys and batches.

use std::collections::BTreeMap;
use std::time::Duration;

use coordinator::record::RecordStats;

use crate::harness::*;

/// How long the controller is stopped: six 50 ms re-sends, far below the 5 s
/// `lockstep_timeout` after which the plant would go on without it.
const STOPPED: Duration = Duration::from_millis(300);

#[test]
fn a_late_answer_makes_lockstep_re_sends_that_are_counted_and_recorded_once() {
    late_answer(false);
}

#[test]
fn a_late_answer_to_a_state_batch_is_counted_and_recorded_once() {
    late_answer(true);
}

fn late_answer(batch: bool) {
    let name = if batch { "resend2" } else { "resend1" };
    let dir = TempDir::new(name);
    let mut manifest = mixed_manifest(name, 1, 1, 10.0, "lockstep");
    if batch {
        manifest = manifest.replacen("[run]\n", "[run]\nbatch = true\n", 1);
    }
    let path = dir.write("fleet.toml", &manifest);
    let (pc, pp, pk) = (free_port(), free_port(), free_port());
    let node = |z: Vec<String>| node_args(name, z);
    let mut plant = Proc::start(
        dir.path(),
        "plant",
        "plant-sim",
        &node(zenoh_args(pp, &[pc])),
    );
    let mut ctl = Proc::start(
        dir.path(),
        "controller",
        "controller",
        &node(zenoh_args(pk, &[pc, pp])),
    );
    let out = dir.path().join("out");
    let mut coord = Proc::start(
        dir.path(),
        "coordinator",
        "coordinator",
        &coordinator_args(&path, &out, zenoh_args(pc, &[pp, pk])),
    );
    let watch = StateRecorder::connect(name, &[pp]);
    assert!(
        watch.wait_seq("arm-0", 200, START_TIMEOUT),
        "the run reaches tick 200: {}",
        coord.stderr()
    );
    signal(ctl.pid(), "STOP");
    std::thread::sleep(STOPPED);
    signal(ctl.pid(), "CONT");
    let status = coord.wait_ok(START_TIMEOUT);
    assert!(
        status.success(),
        "coordinator ({status}): {}",
        coord.stderr()
    );
    plant.wait_ok(START_TIMEOUT);
    ctl.wait_ok(START_TIMEOUT);
    drop(watch);

    let summary = run_summary(&out);
    let stats = summary.recording.as_ref().expect("recording stats");
    let c = stats.completeness.as_ref().expect("the completeness check");
    assert!(c.complete(), "recorded = published: {c:?}");
    assert!(c.surplus.is_empty(), "nothing written twice: {c:?}");
    // states were re-sent while the controller was stopped, and answered again: the robots
    // whose command of that tick had not come (one or both: the controller may have answered
    // one robot's state just before it was stopped, a quiet clean-clone run found)
    let (state_keys, cmd_keys) = loop_keys(name, batch);
    let resent = |keys: &[String]| -> u64 { keys.iter().map(|k| resent_on(stats, k)).sum() };
    assert!(
        resent(&state_keys) >= 2,
        "states re-sent: {:?}",
        stats.channels
    );
    assert!(
        resent(&cmd_keys) >= 1,
        "re-sends answered again: {:?}",
        stats.channels
    );
    assert_each_tick_once(&out, 10_000);
}

/// The loop's state and command keys: per robot, or the batches (the plant's node id is
/// read from the channels).
fn loop_keys(name: &str, batch: bool) -> (Vec<String>, Vec<String>) {
    let robots = ["arm-0", "omni-0"];
    if !batch {
        return (
            robots
                .iter()
                .map(|r| format!("ppc/{name}/robot/{r}/state"))
                .collect(),
            robots
                .iter()
                .map(|r| format!("ppc/{name}/robot/{r}/cmd"))
                .collect(),
        );
    }
    (
        vec![format!("ppc/{name}/batch/*/state")],
        vec![format!("ppc/{name}/batch/*/cmd/*")],
    )
}

/// The re-sends the nodes reported on `key` (`*` matching one chunk).
fn resent_on(stats: &RecordStats, key: &str) -> u64 {
    stats
        .channels
        .iter()
        .filter(|(k, _)| matches(key, k))
        .filter_map(|(_, c)| c.resent)
        .sum()
}

/// Whether key expression `pattern` (with `*` chunks) matches `key`.
fn matches(pattern: &str, key: &str) -> bool {
    let (p, k): (Vec<&str>, Vec<&str>) = (pattern.split('/').collect(), key.split('/').collect());
    p.len() == k.len() && p.iter().zip(&k).all(|(p, k)| *p == "*" || p == k)
}

/// Every robot's state, command and telemetry ticks in the file are each there once, the
/// states and commands of every tick `0..=last` (`last` the final tick), and the readers
/// report no duplicate.
fn assert_each_tick_once(out: &std::path::Path, last: u64) {
    let rec = coordinator::record::read_recording(&out.join("run.mcap")).expect("the recording");
    let mut seen: BTreeMap<(String, String), BTreeMap<u64, u64>> = BTreeMap::new();
    for m in &rec.messages {
        let parts: Vec<&str> = m.topic.split('/').collect();
        let [_, _, "robot", robot, kind] = parts.as_slice() else {
            continue;
        };
        let v: serde_json::Value = serde_json::from_slice(&m.data).expect("JSON");
        let seq = v["seq"].as_u64().expect("seq");
        *seen
            .entry((robot.to_string(), kind.to_string()))
            .or_default()
            .entry(seq)
            .or_default() += 1;
    }
    for robot in ["arm-0", "omni-0"] {
        for kind in ["state", "cmd", "telemetry"] {
            let ticks = &seen[&(robot.to_string(), kind.to_string())];
            let twice: Vec<_> = ticks.iter().filter(|(_, n)| **n > 1).collect();
            assert!(twice.is_empty(), "{robot} {kind} recorded twice: {twice:?}");
            if kind != "telemetry" {
                // the controller answers the last state too (its command is never applied)
                assert_eq!(
                    ticks.len() as u64,
                    last + 1,
                    "{robot}: every {kind} recorded"
                );
            }
        }
    }
    assert!(
        coordinator::record::duplicates::duplicates(&rec.messages).is_empty(),
        "the reader reports no duplicate"
    );
}

fn signal(pid: u32, sig: &str) {
    let ok = std::process::Command::new("kill")
        .args([format!("-{sig}"), pid.to_string()])
        .status()
        .is_ok_and(|s| s.success());
    assert!(ok, "kill -{sig} {pid}");
}
