//! Issue 4: recording, monitors, analysis and plots, with real processes and real MCAP files
//! read back by the `mcap` crate's reader and checked against their JSON Schemas.

use std::collections::BTreeMap;
use std::path::Path;
use std::time::Duration;

use crate::harness::*;

/// Runs `manifest` with its own nodes (so the test owns every process) and `--out out`.
fn run_owned(
    dir: &TempDir,
    name: &str,
    manifest: &str,
    extra: &[&str],
) -> (Proc, std::path::PathBuf) {
    let path = dir.write(&format!("{name}.toml"), manifest);
    let (pc, pp, pk) = (free_port(), free_port(), free_port());
    let node = |z: Vec<String>| node_args(name, z);
    let plant = Proc::start(
        dir.path(),
        &format!("{name}-plant"),
        "plant-sim",
        &node(zenoh_args(pp, &[pc])),
    );
    let ctl = Proc::start(
        dir.path(),
        &format!("{name}-ctl"),
        "controller",
        &node(zenoh_args(pk, &[pc, pp])),
    );
    std::mem::forget((plant, ctl)); // exit on the Stop (--exit-on-stop), or die with the test's thread (harness)
    let out = dir.path().join(format!("{name}-out"));
    let extra: Vec<String> = extra.iter().map(|s| s.to_string()).collect();
    let args = coordinator_args(&path, &out, [extra, zenoh_args(pc, &[pp, pk])].concat());
    (
        Proc::start(
            dir.path(),
            &format!("{name}-coordinator"),
            "coordinator",
            &args,
        ),
        out,
    )
}

/// Every message of `file`, by topic, via the mcap crate's strict reader (which fails on a
/// file without a proper end); checks each against its channel's JSON Schema.
fn read_strict_and_validate(file: &Path) -> BTreeMap<String, Vec<serde_json::Value>> {
    let bytes = std::fs::read(file).unwrap();
    let mut by_topic: BTreeMap<String, Vec<serde_json::Value>> = BTreeMap::new();
    let mut validators: BTreeMap<String, jsonschema::Validator> = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).expect("mcap header") {
        let m = m.expect("every record reads");
        let schema = m
            .channel
            .schema
            .as_ref()
            .expect("every channel has a schema");
        if m.channel.topic.contains("/viz/") {
            // the 3D view's channels: Foxglove's standard schemas, protobuf (foxglove.rs)
            assert!(schema.name.starts_with("foxglove."), "{}", m.channel.topic);
            assert_eq!(schema.encoding, "protobuf", "{}", m.channel.topic);
            by_topic
                .entry(m.channel.topic.clone())
                .or_default()
                .push(serde_json::Value::Null);
            continue;
        }
        assert_eq!(schema.encoding, "jsonschema", "{}", m.channel.topic);
        assert_eq!(m.channel.message_encoding, "json", "{}", m.channel.topic);
        let v = validators
            .entry(m.channel.topic.clone())
            .or_insert_with(|| {
                let s: serde_json::Value =
                    serde_json::from_slice(&schema.data).expect("schema is JSON");
                jsonschema::validator_for(&s).expect("schema compiles")
            });
        let msg: serde_json::Value = serde_json::from_slice(&m.data).expect("message is JSON");
        if let Err(e) = v.validate(&msg) {
            panic!(
                "{}: message does not match its schema: {e}\n{msg}",
                m.channel.topic
            );
        }
        by_topic
            .entry(m.channel.topic.clone())
            .or_default()
            .push(msg);
    }
    by_topic
}

fn jerk_manifest(name: &str, duration: f64) -> String {
    mixed_manifest(name, 2, 1, duration, "lockstep").replacen(
        "disturbance = { type = \"sinusoid\", amplitude = [2.0], omega = [1.0] }",
        "disturbance = { type = \"sum\", terms = [{ type = \"sinusoid\", amplitude = [2.0], omega = [1.0] }, { type = \"impulse\", magnitude = [15.0, -15.0], start = 1.0, duration = 0.2 }] }",
        1,
    )
}

/// The recording holds every channel with the documented field names, every message valid
/// against its JSON Schema, the manifest and feasibility report as metadata, and exactly the
/// counts the coordinator reported; the plots are on disk.
#[test]
fn recording_reads_back_and_matches_its_schemas() {
    let dir = TempDir::new("record");
    let (mut coord, out) = run_owned(
        &dir,
        "rec1",
        &mixed_manifest("rec1", 1, 1, 1.0, "lockstep"),
        &["--compression", "zstd"],
    );
    assert!(coord.wait_ok(START_TIMEOUT).success(), "{}", coord.stderr());
    let file = out.join("run.mcap");
    let by_topic = read_strict_and_validate(&file);
    let summary = run_summary(&out);
    let rec = summary.recording.as_ref().expect("recording");
    for robot in ["arm-0", "omni-0"] {
        let states = &by_topic[&format!("ppc/rec1/robot/{robot}/state")];
        assert_eq!(states.len(), 1001, "{robot}: every state recorded once");
        for f in ["robot", "seq", "t", "x", "v"] {
            assert!(!states[500][f].is_null(), "state.{f}");
        }
        for f in ["robot", "seq", "t", "u"] {
            assert!(
                !by_topic[&format!("ppc/rec1/robot/{robot}/cmd")][10][f].is_null(),
                "cmd.{f}"
            );
        }
        for f in ["robot", "seq", "t", "e_x", "rho_x", "e_v", "rho_v", "v_r"] {
            assert!(
                !by_topic[&format!("ppc/rec1/robot/{robot}/telemetry")][10][f].is_null(),
                "telemetry.{f}"
            );
        }
        for ext in ["png", "svg"] {
            let p = out.join("plots").join(format!("{robot}.{ext}"));
            let bytes = std::fs::read(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
            assert!(bytes.len() > 10_000, "{} is a real plot", p.display());
            if ext == "png" {
                assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
            }
        }
    }
    // counts: what the recorder says it wrote is what the file holds, and nothing was dropped
    for (topic, c) in &rec.channels {
        let n = by_topic.get(topic).map(|v| v.len()).unwrap_or(0) as u64;
        assert_eq!(c.written, n, "{topic}");
        assert_eq!(c.dropped, 0, "{topic}");
        assert_eq!(c.received, n, "{topic}");
    }
    // recorded = published: the plant-sim's and the controller's own end-of-run counts,
    // key by key, equal what the file holds (lockstep: the loop's publishers never drop)
    let c = rec.completeness.as_ref().expect("completeness checked");
    assert!(c.missing.is_empty(), "{c:?}");
    assert!(c.unreported_robots.is_empty(), "{c:?}");
    assert_eq!(c.nodes.len(), 2, "{c:?}");
    let mut checked = 0;
    for (topic, ch) in &rec.channels {
        let is_loop = ["/state", "/cmd", "/telemetry"]
            .iter()
            .any(|leaf| topic.ends_with(leaf));
        if is_loop {
            let n = by_topic.get(topic).map(|v| v.len()).unwrap_or(0) as u64;
            assert_eq!(ch.published, Some(n), "{topic}: {ch:?}");
            checked += 1;
        }
    }
    assert_eq!(checked, 6, "both robots' state, cmd and telemetry keys");
    // manifest and feasibility are in the file
    let bytes = std::fs::read(&file).unwrap();
    let sum = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("a finished file has a summary");
    let mut names = Vec::new();
    for idx in &sum.metadata_indexes {
        let m = mcap::read::metadata(&bytes, idx).unwrap();
        if m.name == "ppc.fleet" {
            assert!(m.metadata["manifest"].contains("[[robots]]"));
        }
        names.push(m.name);
    }
    names.sort();
    assert_eq!(names, ["ppc.feasibility", "ppc.fleet", "ppc.robots"]);
    // the coordinator printed received/written/dropped per channel
    assert!(
        coord.stdout().contains("dropped") && coord.stdout().contains("ppc/rec1/robot/arm-0/state"),
        "{}",
        coord.stdout()
    );
}

/// A disturbance beyond the declared d̄: the monitors report the disturbance interval and the
/// funnel-violation intervals it causes, once each (edge-triggered), and the summary's counts
/// equal the events on the events channel.
#[test]
fn disturbance_beyond_d_bar_is_reported_and_counts_match_the_events() {
    let dir = TempDir::new("jerk");
    let (mut coord, out) = run_owned(&dir, "jerk1", &jerk_manifest("jerk1", 4.0), &[]);
    assert!(coord.wait_ok(START_TIMEOUT).success(), "{}", coord.stderr());
    let by_topic = read_strict_and_validate(&out.join("run.mcap"));
    let summary = run_summary(&out);
    let events = &by_topic["ppc/jerk1/events"];
    let closed: Vec<&serde_json::Value> = events.iter().filter(|e| !e["t_end"].is_null()).collect();
    let mut counted: BTreeMap<(String, String), u64> = BTreeMap::new();
    for e in &closed {
        *counted
            .entry((
                e["robot"].as_str().unwrap().to_string(),
                e["kind"].as_str().unwrap().to_string(),
            ))
            .or_default() += 1;
    }
    for r in &summary.robots {
        let id = r.robot.as_str();
        for (kind, n) in &r.events {
            assert_eq!(
                counted.get(&(id.to_string(), kind.clone())).copied(),
                Some(*n),
                "{id} {kind}: summary vs events channel"
            );
        }
        let recorded: u64 = counted
            .iter()
            .filter(|((rid, _), _)| rid == id)
            .map(|(_, n)| n)
            .sum();
        let summed: u64 = r.events.values().sum();
        assert_eq!(
            recorded, summed,
            "{id}: no event the summary does not count"
        );
    }
    let arm0 = |kind: &str| {
        closed
            .iter()
            .filter(|e| e["robot"] == "arm-0" && e["kind"] == kind)
            .cloned()
            .collect::<Vec<_>>()
    };
    let dist = arm0("disturbance-exceeded");
    assert!(!dist.is_empty(), "the 15 N·m jerk exceeds d_bar = 2");
    for e in &dist {
        let (a, b) = (e["t_start"].as_f64().unwrap(), e["t_end"].as_f64().unwrap());
        assert!(
            (1.0..1.01).contains(&a) && (1.19..1.21).contains(&b),
            "disturbance interval [{a}, {b}] is the jerk"
        );
    }
    let fx = arm0("funnel-x");
    assert!(
        !fx.is_empty(),
        "the jerk pushes the error out of the funnel: {events:?}"
    );
    let first = fx
        .iter()
        .map(|e| e["t_start"].as_f64().unwrap())
        .fold(f64::INFINITY, f64::min);
    assert!(
        (1.0..1.3).contains(&first),
        "funnel violation starts with the jerk: {first}"
    );
    assert!(fx.iter().all(
        |e| e["value"].as_f64().unwrap() >= 1.0 && e["t_end"].as_f64() > e["t_start"].as_f64()
    ));
    // the robot without the jerk has no funnel events
    assert!(closed
        .iter()
        .all(|e| e["robot"] != "omni-0" || (e["kind"] != "funnel-x" && e["kind"] != "funnel-v")));
    assert!(summary.robot("arm-0").unwrap().time_outside_x > 0.0);
}

/// `coordinator analyze` on the recorded file alone gives the live summary's numbers, and
/// `--compare` draws the side-by-side plots.
#[test]
fn analyze_recomputes_the_live_summary_from_the_file() {
    let dir = TempDir::new("analyze");
    let (mut coord, out) = run_owned(
        &dir,
        "ana1",
        &jerk_manifest("ana1", 2.0),
        &["--compression", "lz4"],
    );
    assert!(coord.wait_ok(START_TIMEOUT).success(), "{}", coord.stderr());
    let file = out.join("run.mcap");
    let plots = dir.path().join("cmp");
    let mut a = Proc::start(
        dir.path(),
        "analyze",
        "coordinator",
        &[
            "analyze".into(),
            file.display().to_string(),
            "--json".into(),
            "--compare".into(),
            file.display().to_string(),
            "--plots".into(),
            plots.display().to_string(),
        ],
    );
    assert!(
        a.wait_ok(Duration::from_secs(120)).success(),
        "{}",
        a.stderr()
    );
    let j: serde_json::Value = serde_json::from_str(&a.stdout()).expect("json");
    let live = read_summary(&out);
    let fields = [
        "ticks_seen",
        "rms_e_x",
        "worst_ex_ratio",
        "worst_ev_ratio",
        "worst_u_ratio",
        "ticks_outside_x",
        "ticks_outside_v",
        "time_outside_x",
        "saturation_share",
        "deadline_misses",
        "cmds_seen",
        "rtt_p50_us",
        "rtt_p99_us",
        "events",
        "q_level_x",
        "q_level_v",
    ];
    for lr in live["robots"].as_array().unwrap() {
        let id = lr["robot"].as_str().unwrap();
        let ar = j["a"]["robots"]
            .as_array()
            .unwrap()
            .iter()
            .find(|r| r["robot"] == id)
            .expect("robot analysed");
        for f in fields {
            assert_eq!(ar[f], lr[f], "{id}.{f}: analyze vs live");
        }
    }
    assert!(plots.join("arm-0-compare.png").exists() && plots.join("arm-0.svg").exists());
}

/// SIGKILL the coordinator mid-run: the file it leaves is readable up to its last flush (≤ 1 s
/// old); `coordinator recover` rewrites it whole. Also: the status queryable answers JSON.
#[test]
fn sigkilled_recorder_leaves_a_readable_file_that_recover_makes_whole() {
    use zenoh::Wait;
    let dir = TempDir::new("sigkill");
    let manifest = mixed_manifest("kill1", 1, 1, 30.0, "realtime");
    let (mut coord, out) = run_owned(&dir, "kill1", &manifest, &[]);
    let file = out.join("run.mcap");
    // wait until the run is well under way and several flushes happened
    wait_for_file(&file, 200_000, &coord);
    // any Zenoh client can ask the coordinator for the fleet status
    let port = coord_port(&coord);
    let session = zenoh::open(
        node_runtime::zenoh_args::CommonArgs {
            connect: vec![endpoint(port)],
            no_multicast_scouting: true,
            ..Default::default()
        }
        .to_config()
        .unwrap(),
    )
    .wait()
    .unwrap();
    let mut status = None;
    for _ in 0..50 {
        if let Ok(replies) = session.get("ppc/kill1/status").wait() {
            if let Ok(r) = replies.recv_timeout(Duration::from_secs(2)) {
                if let Some(Ok(s)) = r.map(|r| r.into_result()) {
                    status = Some(
                        serde_json::from_slice::<serde_json::Value>(&s.payload().to_bytes())
                            .expect("status is JSON"),
                    );
                    break;
                }
            }
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    let status = status.expect("status answered");
    assert_eq!(status["phase"], "running");
    assert_eq!(status["fleet"], "kill1");
    std::thread::sleep(Duration::from_millis(1500));
    coord.kill9();
    let killed_size = std::fs::metadata(&file).unwrap().len();
    let bytes = std::fs::read(&file).unwrap();
    assert!(
        mcap::Summary::read(&bytes)
            .map(|s| s.is_none())
            .unwrap_or(true),
        "a killed recorder wrote no summary"
    );
    assert!(
        mcap::MessageStream::new(&bytes)
            .map(|s| s.collect::<Result<Vec<_>, _>>().is_err())
            .unwrap_or(true),
        "the strict reader refuses the unfinished file"
    );
    // lenient read: every message up to the last flush
    let lenient: Vec<_> =
        mcap::MessageStream::new_with_options(&bytes, mcap::read::Options::IgnoreEndMagic.into())
            .unwrap()
            .take_while(|m| m.is_ok())
            .map(|m| m.unwrap())
            .collect();
    let states = lenient
        .iter()
        .filter(|m| m.channel.topic == "ppc/kill1/robot/arm-0/state")
        .count();
    assert!(
        states > 500,
        "states up to the last flush are readable: {states}"
    );
    let last_t = lenient
        .iter()
        .filter(|m| m.channel.topic == "ppc/kill1/robot/arm-0/state")
        .map(|m| m.log_time)
        .max()
        .unwrap() as f64
        * 1e-9;
    // recover in place, then the strict reader reads it all, with a summary
    let mut rec = Proc::start(
        dir.path(),
        "recover",
        "coordinator",
        &["recover".into(), file.display().to_string()],
    );
    assert!(
        rec.wait_ok(Duration::from_secs(120)).success(),
        "{}",
        rec.stderr()
    );
    let by_topic = read_strict_and_validate(&file);
    assert_eq!(
        by_topic["ppc/kill1/robot/arm-0/state"].len(),
        states,
        "recover keeps every readable message"
    );
    let bytes = std::fs::read(&file).unwrap();
    let sum = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("recovered file has a summary");
    assert_eq!(
        sum.stats.map(|s| s.message_count),
        Some(lenient.len() as u64)
    );
    assert!(last_t > 1.0 && killed_size > 200_000);
    // and analyze reads it
    let mut a = Proc::start(
        dir.path(),
        "analyze",
        "coordinator",
        &[
            "analyze".into(),
            file.display().to_string(),
            "--json".into(),
        ],
    );
    assert!(
        a.wait_ok(Duration::from_secs(120)).success(),
        "{}",
        a.stderr()
    );
}

/// The coordinator's listen port, from its command line in the process table.
fn coord_port(p: &Proc) -> u16 {
    p.args
        .iter()
        .skip_while(|a| *a != "-l")
        .nth(1)
        .and_then(|e| e.rsplit(':').next())
        .and_then(|s| s.parse().ok())
        .expect("coordinator -l endpoint")
}

/// `--split-size` starts new files as rosbag2 does; each is a whole MCAP and together they
/// hold every state.
#[test]
fn split_size_writes_several_whole_files() {
    let dir = TempDir::new("split-rec");
    let (mut coord, out) = run_owned(
        &dir,
        "spl1",
        &mixed_manifest("spl1", 1, 0, 2.0, "lockstep"),
        &[
            "--split-size",
            "150000",
            "--compression",
            "none",
            "--no-plots",
        ],
    );
    assert!(coord.wait_ok(START_TIMEOUT).success(), "{}", coord.stderr());
    let files: Vec<String> = run_summary(&out)
        .recording
        .expect("recording")
        .files
        .iter()
        .map(|f| f.display().to_string())
        .collect();
    assert!(files.len() >= 3, "{files:?}");
    let mut states = 0;
    for f in &files {
        let by_topic = read_strict_and_validate(Path::new(f));
        states += by_topic
            .get("ppc/spl1/robot/arm-0/state")
            .map(|v| v.len())
            .unwrap_or(0);
    }
    assert_eq!(states, 2001);
}

/// The coordinator takes the loop's states and commands from the plants' taps and subscribes
/// to no loop key (a subscriber there is a second destination of every put on it, which
/// costs the loop), yet records every state and command: a probe publisher on a loop key
/// of the fleet matches no subscriber of the coordinator, one on a telemetry or tap key does.
#[test]
fn the_coordinator_subscribes_to_no_loop_key_and_records_the_loop_from_the_taps() {
    use zenoh::Wait;
    let dir = TempDir::new("tap-rec");
    let name = "tap-rec";
    let manifest = mixed_manifest(name, 1, 0, 30.0, "lockstep");
    let (mut coord, out) = run_owned(&dir, name, &manifest, &[]);
    wait_for_file(&out.join("run.mcap"), 4096, &coord);
    let args = node_runtime::zenoh_args::CommonArgs {
        connect: vec![endpoint(coord_port(&coord))],
        no_multicast_scouting: true,
        ..Default::default()
    };
    let session = zenoh::open(args.to_config().unwrap()).wait().unwrap();
    // a robot of this fleet that no node hosts: only a wildcard subscriber could match it
    let matches = |key: String, wait: Duration| {
        let p = session.declare_publisher(key).wait().unwrap();
        let start = std::time::Instant::now();
        loop {
            let m = p.matching_status().wait().unwrap().matching();
            if m || start.elapsed() > wait {
                return m;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
    };
    let k = |rest: &str| format!("ppc/{name}/{rest}");
    // positive controls first: once these match, the coordinator's declarations are here
    for key in [
        "robot/ghost/telemetry",
        "tap/plant-0",
        "batch/ghost/telemetry",
    ] {
        assert!(
            matches(k(key), START_TIMEOUT),
            "{key} reaches the coordinator"
        );
    }
    for key in [
        "robot/ghost/state",
        "robot/ghost/cmd",
        "batch/ghost/state",
        "batch/ghost/cmd/ghost-ctl",
    ] {
        assert!(
            !matches(k(key), Duration::from_secs(1)),
            "{key}: the coordinator subscribes to a loop key"
        );
    }
    assert!(
        coord.wait_ok(Duration::from_secs(300)).success(),
        "{}",
        coord.stderr()
    );
    // and the loop is recorded whole, from the taps
    let summary = run_summary(&out);
    let rec = summary.recording.as_ref().expect("recording");
    let c = rec.completeness.as_ref().expect("completeness checked");
    assert!(c.missing.is_empty(), "{c:?}");
    let ticks = 30_001; // 30 s at 1 ms, seq 0..=30 000
    let r = &summary.robots[0];
    assert_eq!(r.ticks_seen, ticks, "{r:?}");
    assert_eq!(r.cmds_seen, ticks, "{r:?}");
    for leaf in ["state", "cmd"] {
        let ch = &rec.channels[&k(&format!("robot/arm-0/{leaf}"))];
        assert_eq!(ch.written, ticks, "{leaf}: {ch:?}");
        assert_eq!(ch.published, Some(ticks), "{leaf}: {ch:?}");
    }
}

/// The README's demo (five robots, every law in its plant's process) for 20 s in lockstep:
/// nothing but the tap and the recorder paces an in-plant lockstep run, and the run must
/// neither outrun them (the plant dropped the states past ~18.7 s and the coordinator
/// stalled waiting for them) nor lose any of the file: every channel holds every tick.
#[test]
fn an_in_plant_lockstep_demo_of_20_s_records_every_tick() {
    let dir = TempDir::new("demo-lockstep-20");
    let demo = Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/fleets/demo.toml");
    let manifest = std::fs::read_to_string(&demo).expect("deploy/fleets/demo.toml");
    let extra = ["--time-mode", "lockstep", "--duration", "20", "--no-plots"];
    let (mut coord, out) = run_spawning(&dir, &manifest, &extra);
    assert!(
        coord.wait_ok(Duration::from_secs(600)).success(),
        "{}",
        coord.stderr()
    );
    let summary = run_summary(&out);
    let rec = summary.recording.as_ref().expect("recording");
    let c = rec.completeness.as_ref().expect("completeness checked");
    assert!(c.missing.is_empty(), "{c:?}");
    let ticks = 20_001; // seq 0..=20 000
    assert_eq!(summary.robots.len(), 5);
    for r in &summary.robots {
        assert_eq!(r.ticks_seen, ticks, "{}: {r:?}", r.robot);
        for leaf in ["state", "cmd", "telemetry"] {
            let ch = &rec.channels[&format!("ppc/demo/robot/{}/{leaf}", r.robot)];
            assert_eq!(
                (ch.written, ch.dropped),
                (ticks, 0),
                "{} {leaf}: {ch:?}",
                r.robot
            );
            assert_eq!(ch.published, Some(ticks), "{} {leaf}: {ch:?}", r.robot);
        }
    }
}
