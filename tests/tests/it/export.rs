//! Issue 17: `coordinator export` of a batched lockstep run split into several files — per
//! robot and channel, the lines equal the batch elements recorded for that robot across
//! the files (every tick once), read as one run.

use std::collections::BTreeMap;
use std::path::Path;

use coordinator::record::reader::read_as_recorded;
use coordinator::replay::timeline::run_files;

use crate::harness::*;

/// Batch elements per (robot, channel) across the run's files, as recorded.
fn batch_elements(first: &Path) -> BTreeMap<(String, String), u64> {
    let mut n = BTreeMap::new();
    for f in run_files(first) {
        for m in read_as_recorded(&f).expect("reads").messages {
            let leaf = match m.topic.rsplit('/').next() {
                Some("state") if m.topic.contains("/batch/") => "state",
                Some("telemetry") if m.topic.contains("/batch/") => "telemetry",
                _ if m.topic.contains("/batch/") && m.topic.contains("/cmd/") => "cmd",
                _ => continue,
            };
            let v: serde_json::Value = serde_json::from_slice(&m.data).expect("JSON batch");
            let items = ["states", "cmds", "items"]
                .iter()
                .find_map(|k| v[k].as_array())
                .expect("batch items");
            for it in items {
                let robot = it["robot"].as_str().expect("robot").to_string();
                *n.entry((robot, leaf.to_string())).or_default() += 1;
            }
        }
    }
    n
}

fn lines(path: &Path) -> Vec<serde_json::Value> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    text.lines()
        .map(|l| serde_json::from_str(l).expect("one JSON object per line"))
        .collect()
}

#[test]
fn export_of_a_batched_split_run_holds_every_robots_ticks_once() {
    let dir = TempDir::new("export-batched");
    let manifest = mixed_manifest("exb", 1, 1, 1.0, "lockstep").replacen(
        "[run]\n",
        "[run]\nbatch = true\n",
        1,
    );
    let (mut coord, out) = run_spawning(
        &dir,
        &manifest,
        &[
            "--split-size",
            "100000",
            "--no-plots",
            "--verdict",
            "report",
        ],
    );
    assert!(coord.wait_ok(START_TIMEOUT).success(), "{}", coord.stderr());
    let first = out.join("run.mcap");
    assert!(run_files(&first).len() >= 2, "a split run");
    let exp = dir.path().join("export");
    let args = vec![
        "export".to_string(),
        out.display().to_string(),
        "--out".into(),
        exp.display().to_string(),
    ];
    let mut p = Proc::start(dir.path(), "export", "coordinator", &args);
    assert!(p.wait_ok(START_TIMEOUT).success(), "{}", p.stderr());
    let recorded = batch_elements(&first);
    assert_eq!(
        recorded.len(),
        6,
        "two robots, three channels: {recorded:?}"
    );
    for ((robot, leaf), n) in &recorded {
        let l = lines(&exp.join(robot).join(format!("{leaf}.jsonl")));
        assert_eq!(l.len() as u64, *n, "{robot} {leaf}");
        let seqs: Vec<u64> = l.iter().map(|m| m["seq"].as_u64().expect("seq")).collect();
        assert_eq!(
            seqs,
            (0..=1000).collect::<Vec<_>>(),
            "{robot} {leaf}: every tick once"
        );
        assert!(l.iter().all(|m| m["robot"] == robot.as_str()));
        let line = format!("{robot} state {n}");
        assert!(
            leaf != "state" || p.stdout().contains(&line),
            "{}",
            p.stdout()
        );
    }
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(exp.join("metadata.json")).unwrap()).unwrap();
    assert_eq!(meta["ppc.fleet"]["name"], "exb");
    assert!(meta["ppc.robots"]["arm-0"].is_string());
}
