//! Issue 3: the fleet over Zenoh, with real processes and real sessions on loopback.

use std::time::Duration;

use coordinator::fleet::Fleet;
use coordinator::sim::simulate_config;

use crate::harness::*;
use coordinator::run_summary::RunSummary;

/// The fleet's recorded states must equal the in-process simulation of the same manifest,
/// tick for tick, to 1e-9 (they are in fact bit-identical: same code, same order, lossless
/// f64 on the wire).
fn assert_equals_simulation(manifest: &str, rec: &StateRecorder) {
    let states = rec.states.lock().unwrap();
    assert_states_equal_simulation(manifest, &states);
}

pub(crate) type States =
    std::collections::BTreeMap<String, std::collections::BTreeMap<u64, protocol::StateMsg>>;

/// As [`assert_equals_simulation`], for states by robot and tick from any source.
pub(crate) fn assert_states_equal_simulation(manifest: &str, states: &States) {
    let fleet = Fleet::load_str("test", manifest).expect("valid manifest");
    for cfg in &fleet.robots {
        let trace = simulate_config(cfg).expect("simulates");
        let got = states
            .get(&cfg.id)
            .unwrap_or_else(|| panic!("no states recorded for {}", cfg.id));
        assert_eq!(
            got.len() as u64,
            cfg.run.ticks() + 1,
            "{}: every tick 0..=ticks recorded",
            cfg.id
        );
        let mut worst = 0.0f64;
        for row in &trace.rows {
            let k = (row.t / cfg.run.dt).round() as u64;
            let s = &got[&k];
            assert_eq!(s.t, row.t, "{} tick {k}: time", cfg.id);
            for (a, b) in s.x.iter().zip(&row.x).chain(s.v.iter().zip(&row.v)) {
                worst = worst.max((a - b).abs());
            }
        }
        assert!(
            worst <= 1e-9,
            "{}: fleet differs from the in-process simulation by {worst}",
            cfg.id
        );
    }
}

fn assert_summary_in_funnels(summary: &RunSummary, ticks: u64) {
    assert_summary_in_funnels_from(summary, ticks, ticks / 2)
}

/// As above, for a coordinator that saw at least `min_cmds` commands per robot.
fn assert_summary_in_funnels_from(summary: &RunSummary, ticks: u64, min_cmds: u64) {
    assert!(!summary.robots.is_empty());
    for r in &summary.robots {
        let id = &r.robot;
        assert_eq!(r.last_seq, Some(ticks), "{id} reached the end");
        assert!(r.worst_ex_ratio < 1.0, "{id}: |e_x| < rho_x");
        assert!(r.worst_ev_ratio < 1.0, "{id}: |e_v| < rho_v");
        assert!(r.worst_u_ratio <= 1.0, "{id}: |u| <= u_bar");
        assert_eq!(r.ticks_outside_x, 0, "{id}");
        assert!(
            r.cmds_seen >= min_cmds,
            "{id}: the coordinator saw the commands"
        );
    }
}

/// Plant-sim and controller started with the fleet name only; the coordinator serves their
/// configs; the lockstep run over Zenoh equals the in-process simulation.
#[test]
fn lockstep_fleet_over_zenoh_equals_in_process_simulation() {
    let dir = TempDir::new("lockstep");
    let manifest = mixed_manifest("lock1", 2, 2, 1.5, "lockstep");
    let path = dir.write("fleet.toml", &manifest);
    let (pc, pp, pk) = (free_port(), free_port(), free_port());
    let rec = StateRecorder::connect("lock1", &[pp]);
    let fleet_only = |z: Vec<String>| node_args("lock1", z);
    let mut plant = Proc::start(
        dir.path(),
        "plant",
        "plant-sim",
        &fleet_only(zenoh_args(pp, &[pc])),
    );
    let mut ctl = Proc::start(
        dir.path(),
        "controller",
        "controller",
        &fleet_only(zenoh_args(pk, &[pc, pp])),
    );
    let out = dir.path().join("out");
    let mut coord = Proc::start(
        dir.path(),
        "coordinator",
        "coordinator",
        &coordinator_args(&path, &out, zenoh_args(pc, &[pp, pk])),
    );
    let status = coord.wait_ok(START_TIMEOUT);
    assert!(
        status.success(),
        "coordinator failed: {}\n{}",
        coord.stderr(),
        coord.stdout()
    );
    assert!(
        plant.wait_ok(Duration::from_secs(30)).success(),
        "plant exits on stop: {}",
        plant.stderr()
    );
    assert!(
        ctl.wait_ok(Duration::from_secs(30)).success(),
        "controller exits on stop: {}",
        ctl.stderr()
    );
    // the nodes were given only the fleet name, and report hosting the manifest's robots
    assert!(
        plant.stderr().contains("arm-0") && plant.stderr().contains("omni-1"),
        "{}",
        plant.stderr()
    );
    assert!(
        ctl.stderr().contains("arm-1") && ctl.stderr().contains("omni-0"),
        "{}",
        ctl.stderr()
    );
    let summary = run_summary(&out);
    assert_summary_in_funnels(&summary, 1500);
    assert!(!summary.attached);
    assert!(rec.wait_seq("omni-1", 1500, Duration::from_secs(5)));
    assert_equals_simulation(&manifest, &rec);
    // the summary table was printed
    assert!(
        coord.stdout().contains("arm-0") && coord.stdout().contains("max|e|/rx"),
        "{}",
        coord.stdout()
    );
}

/// Kill the coordinator with SIGKILL mid-run and start another: the control loop
/// (controller ⇄ plant-sim) never involved it, so the trajectory is undisturbed and the new
/// coordinator attaches to the run in progress.
#[test]
fn killing_and_restarting_the_coordinator_does_not_disturb_tracking() {
    let dir = TempDir::new("restart");
    // 30 s of lockstep ticks: the loop runs them as fast as it can without the coordinator,
    // so the run must outlast the second coordinator's start on a loaded machine (it has to
    // attach before the end, and the run equals the simulation only if run to the end)
    let ticks = 30_000;
    let manifest = mixed_manifest("restart1", 1, 1, ticks as f64 / 1000.0, "lockstep");
    let path = dir.write("fleet.toml", &manifest);
    let (pc, pp, pk) = (free_port(), free_port(), free_port());
    let rec = StateRecorder::connect("restart1", &[pp]);
    let node = |z: Vec<String>| node_args("restart1", z);
    let _plant = Proc::start(
        dir.path(),
        "plant",
        "plant-sim",
        &node(zenoh_args(pp, &[pc])),
    );
    let _ctl = Proc::start(
        dir.path(),
        "controller",
        "controller",
        &node(zenoh_args(pk, &[pc, pp])),
    );
    let coord_args =
        |out: &str| coordinator_args(&path, &dir.path().join(out), zenoh_args(pc, &[pp, pk]));
    let mut c1 = Proc::start(
        dir.path(),
        "coordinator-1",
        "coordinator",
        &coord_args("out1"),
    );
    assert!(
        rec.wait_seq("arm-0", 1000, START_TIMEOUT),
        "run started: {}",
        c1.stderr()
    );
    c1.kill9();
    let killed_at = rec.last_seq("arm-0").unwrap();
    assert!(
        killed_at < ticks - 1000,
        "killed mid-run (at tick {killed_at})"
    );
    let mut c2 = Proc::start(
        dir.path(),
        "coordinator-2",
        "coordinator",
        &coord_args("out2"),
    );
    let status = c2.wait_ok(START_TIMEOUT);
    assert!(status.success(), "second coordinator: {}", c2.stderr());
    assert!(c2.stderr().contains("attached to run"), "{}", c2.stderr());
    let summary = run_summary(&dir.path().join("out2"));
    assert!(summary.attached);
    assert_summary_in_funnels_from(&summary, ticks, 1);
    assert!(rec.wait_seq("omni-0", ticks, Duration::from_secs(10)));
    assert_equals_simulation(&manifest, &rec);
}

/// `--robots` split: two plant-sim processes and two controller processes serve one fleet,
/// with a different split on each side.
fn split_fleet(name: &str, batch: bool) {
    let dir = TempDir::new(name);
    let mut manifest = mixed_manifest(name, 2, 2, 1.0, "lockstep");
    if batch {
        manifest = manifest.replacen("[run]\n", "[run]\nbatch = true\n", 1);
    }
    let path = dir.write("fleet.toml", &manifest);
    let ports: Vec<u16> = (0..5).map(|_| free_port()).collect();
    let (pc, p1, p2, k1, k2) = (ports[0], ports[1], ports[2], ports[3], ports[4]);
    let rec = StateRecorder::connect(name, &[p1, p2]);
    let node = |robots: &str, z: Vec<String>| {
        node_args(
            name,
            [vec!["--robots".to_string(), robots.into()], z].concat(),
        )
    };
    let mut nodes = [
        Proc::start(
            dir.path(),
            "plant-a",
            "plant-sim",
            &node("arm-0,arm-1", zenoh_args(p1, &[pc])),
        ),
        Proc::start(
            dir.path(),
            "plant-b",
            "plant-sim",
            &node("omni-0,omni-1", zenoh_args(p2, &[pc, p1])),
        ),
        Proc::start(
            dir.path(),
            "ctl-a",
            "controller",
            &node("arm-0,omni-0", zenoh_args(k1, &[pc, p1, p2])),
        ),
        Proc::start(
            dir.path(),
            "ctl-b",
            "controller",
            &node("arm-1,omni-1", zenoh_args(k2, &[pc, p1, p2, k1])),
        ),
    ];
    let out = dir.path().join("out");
    let mut coord = Proc::start(
        dir.path(),
        "coordinator",
        "coordinator",
        &coordinator_args(&path, &out, zenoh_args(pc, &[p1, p2, k1, k2])),
    );
    assert!(coord.wait_ok(START_TIMEOUT).success(), "{}", coord.stderr());
    for n in nodes.iter_mut() {
        assert!(
            n.wait_ok(Duration::from_secs(30)).success(),
            "{} exits on stop: {}",
            n.name,
            n.stderr()
        );
    }
    assert!(
        nodes[0].stderr().contains("arm-1") && !nodes[0].stderr().contains("omni-0\""),
        "{}",
        nodes[0].stderr()
    );
    assert_summary_in_funnels(&run_summary(&out), 1000);
    if batch {
        // no per-robot keys on the wire; the recorder keeps the batches as sent (one MCAP
        // message per batch) and the reader splits them back into the per-robot messages
        assert_eq!(
            rec.states_on_robot_keys(),
            0,
            "batch mode sent per-robot states"
        );
        assert!(
            rec.last_seq("omni-1").is_some(),
            "the state batches were seen (the recorder splits them)"
        );
        let bytes = std::fs::read(out.join("run.mcap")).unwrap();
        let mut raw_topics = std::collections::BTreeSet::new();
        for m in mcap::MessageStream::new(&bytes).unwrap() {
            raw_topics.insert(m.unwrap().channel.topic.clone());
        }
        assert!(
            raw_topics.iter().all(|t| !t.contains("/robot/")),
            "batches recorded as sent: {raw_topics:?}"
        );
        assert_eq!(
            raw_topics.iter().filter(|t| t.ends_with("/state")).count(),
            2,
            "one state channel per plant node: {raw_topics:?}"
        );
        let recording = coordinator::record::read_recording(&out.join("run.mcap")).unwrap();
        assert!(recording.batches > 0);
        let mut states = States::new();
        for m in &recording.messages {
            if m.topic.ends_with("/state") {
                assert!(m.topic.contains("/robot/"), "split: {}", m.topic);
                let s: protocol::StateMsg = serde_json::from_slice(&m.data).unwrap();
                states.entry(s.robot.clone()).or_default().insert(s.seq, s);
            }
        }
        assert_states_equal_simulation(&manifest, &states);
    } else {
        assert!(rec.wait_seq("omni-1", 1000, Duration::from_secs(5)));
        assert_equals_simulation(&manifest, &rec);
    }
}

#[test]
fn robots_split_across_two_plant_sims_and_two_controllers() {
    split_fleet("split1", false);
}

/// The same crossed split in batch mode (one state message per plant node and tick, one
/// command message per controller and batch): still equal to the in-process simulation.
#[test]
fn batched_fleet_split_across_nodes_equals_the_simulation() {
    split_fleet("batch1", true);
}

/// The one-command path: `coordinator run MANIFEST` spawns its own controller and plant-sim.
#[test]
fn coordinator_spawns_its_nodes_and_ends_with_a_summary() {
    let dir = TempDir::new("spawn");
    let manifest = mixed_manifest("spawn1", 1, 1, 0.5, "lockstep");
    let (mut coord, out) = run_spawning(&dir, &manifest, &[]);
    assert!(coord.wait_ok(START_TIMEOUT).success(), "{}", coord.stderr());
    assert_summary_in_funnels(&run_summary(&out), 500);
    assert!(
        coord.stderr().contains("run ") && coord.stderr().contains("started"),
        "{}",
        coord.stderr()
    );
}

/// Realtime mode at 1 kHz: the run completes in wall time, round trips are measured and
/// deadline misses counted (their number depends on the machine: asserted only to be
/// consistent, never as a threshold).
#[test]
fn realtime_run_measures_latency_and_deadline_misses() {
    let dir = TempDir::new("realtime");
    let path = dir.write("fleet.toml", &mixed_manifest("rt1", 1, 1, 1.0, "realtime"));
    let out = dir.path().join("out");
    let started = std::time::Instant::now();
    let mut coord = Proc::start(
        dir.path(),
        "coordinator",
        "coordinator",
        &[
            "run".into(),
            path.display().to_string(),
            "--out".into(),
            out.display().to_string(),
            // the deadline share depends on the machine: this test checks the accounting
            "--verdict".into(),
            "report".into(),
        ],
    );
    assert!(coord.wait_ok(START_TIMEOUT).success(), "{}", coord.stderr());
    assert!(
        started.elapsed() >= Duration::from_secs(1),
        "a 1 s realtime run takes at least 1 s of wall time"
    );
    let s = run_summary(&out);
    assert_eq!(s.mode, protocol::Mode::Realtime);
    for r in &s.robots {
        assert_eq!(r.last_seq, Some(1000));
        let misses = r.deadline_misses;
        assert!(misses <= 1000);
        assert!(r.worst_u_ratio <= 1.0);
        // every command's round trip is measured, late ones included; how long they are
        // depends on the machine (beside a busy loop a debug build's p50 passes 1 ms), so the
        // test checks the accounting: a round trip longer than the period is a miss (the
        // state left at t0 + k·dt at the earliest, its command came after t0 + (k+1)·dt), so
        // a p50 beyond the period means at least half the timed commands missed, and with
        // the untimed (lost) ones at least a third of the 1 001 ticks
        let p50 = r.rtt_p50_us.expect("round trips measured");
        let (p99, max) = (r.rtt_p99_us.unwrap(), r.rtt_max_us.unwrap());
        assert!(p50 > 0.0 && p50 <= p99 && p99 <= max, "{r:?}");
        if p50 > 1000.0 {
            assert!(
                misses >= 333,
                "p50 {p50} µs > 1 ms but only {misses} misses: {r:?}"
            );
        }
        assert!(r.late_cmds <= misses, "a late command is a miss");
        assert!(r.tick_late_p99_us.is_some(), "tick lateness measured");
    }
    // the verdict agrees with the figures it judges
    for v in &s.verdicts {
        let r = s.robot(&v.robot).unwrap();
        let share = r.deadline_misses as f64 / 1000.0;
        assert!((v.miss_share - share).abs() < 1e-12);
        let over = share > v.miss_budget;
        let stopped = r.events.contains_key("safe-stop");
        let broken = &v.broken;
        // each broken promise is named (a loaded machine may also push a robot out of its
        // funnels); kept means none broke
        assert_eq!(
            over,
            broken.iter().any(|b| b.contains("deadlines")),
            "{v:?}"
        );
        assert_eq!(
            stopped,
            broken.iter().any(|b| b.contains("safe stop")),
            "{v:?}"
        );
        assert_eq!(v.kept, broken.is_empty(), "{v:?}");
    }
}

/// An invalid manifest is refused with every problem named by robot and field, before
/// anything starts.
#[test]
fn invalid_manifest_is_refused_with_field_names() {
    let dir = TempDir::new("invalid");
    let good = mixed_manifest("bad1", 2, 1, 1.0, "lockstep");
    let bad = good
        .replacen(
            "funnel_x = { p = 0.2, q = 0.02, mu = 0.1 }",
            "funnel_x = { p = 0.2, q = 0.5, mu = 0.1 }",
            1,
        )
        .replacen("reference = \"ring\"", "reference = \"nowhere\"", 1)
        .replacen("id = \"arm-1\"", "id = \"arm-0\"", 1);
    let path = dir.write("bad.toml", &bad);
    let mut p = Proc::start(
        dir.path(),
        "run",
        "coordinator",
        &["run".into(), path.display().to_string()],
    );
    let status = p.wait_ok(Duration::from_secs(60));
    assert_eq!(status.code(), Some(2), "{}", p.stderr());
    let err = p.stderr();
    assert!(err.contains("robots[1] (arm-0).id: duplicate id"), "{err}");
    assert!(
        err.contains("robots[2] (omni-0).reference: unknown reference \"nowhere\""),
        "{err}"
    );
    assert!(!err.contains("spawned"), "nothing started: {err}");
    // the funnel rule is checked once structure is right
    let path2 = dir.write(
        "bad2.toml",
        &good.replacen(
            "q = 0.02, mu = 0.1 }\nfunnel_v",
            "q = 0.5, mu = 0.1 }\nfunnel_v",
            1,
        ),
    );
    let mut c = Proc::start(
        dir.path(),
        "check",
        "coordinator",
        &["check".into(), path2.display().to_string(), "--json".into()],
    );
    assert_eq!(c.wait_ok(Duration::from_secs(60)).code(), Some(2));
    let j: serde_json::Value = serde_json::from_str(&c.stdout()).expect("json");
    assert_eq!(j["valid"], false);
    assert_eq!(j["issues"][0]["path"], "robots[0] (arm-0).funnel_x.q[0]");
    // and a valid, feasible manifest checks clean
    let ok = dir.write("ok.toml", &good);
    let mut c = Proc::start(
        dir.path(),
        "check-ok",
        "coordinator",
        &["check".into(), ok.display().to_string()],
    );
    assert_eq!(
        c.wait_ok(Duration::from_secs(60)).code(),
        Some(0),
        "{}",
        c.stdout()
    );
}

/// A streamed reference: samples published by a plain Zenoh client drive the controller;
/// when they stop, the controller holds the last sample and reports `reference-stale`.
#[test]
fn streamed_reference_is_held_and_reported_when_silent() {
    use node_runtime::ZenohCodec;
    use protocol::{EventMsg, RefSampleMsg, TelemetryMsg, WireMessage};
    use std::sync::{Arc, Mutex};
    use zenoh::Wait;

    let dir = TempDir::new("streamed");
    // 60 s (realtime): long enough that the wait for the first telemetry, the second of
    // streaming and the 0.3 s of silence fit however loaded the machine; the test waits on
    // what it checks and stops the run then
    let manifest = "[run]\nname = \"stream1\"\nduration = 60.0\ndt = 0.002\nmode = \"realtime\"\n\n\
        [references.teleop]\ntype = \"streamed\"\ndim = 3\ntimeout = 0.3\n\n\
        [[robots]]\nid = \"omni-0\"\nkind = \"omni\"\nreference = \"teleop\"\nx0 = [0.0, 0.0, 0.0]\n\
        funnel_x = { p = 0.2, q = 0.05, mu = 0.1 }\nv_bar = [0.07, 0.07, 0.1]\nbounds = { d_bar = 0.0, v_r_bar = [0.02, 0.02, 0.0] }\n";
    let path = dir.write("fleet.toml", manifest);
    let pc = free_port();
    let session = zenoh::open(
        node_runtime::zenoh_args::CommonArgs {
            connect: vec![endpoint(pc)],
            no_multicast_scouting: true,
            ..Default::default()
        }
        .to_config()
        .unwrap(),
    )
    .wait()
    .unwrap();
    let events: Arc<Mutex<Vec<EventMsg>>> = Arc::default();
    let ev = events.clone();
    let _esub = session
        .declare_subscriber("ppc/stream1/events")
        .callback(move |s| {
            if let Ok(e) = EventMsg::decode(s.encoding(), &s.payload().to_bytes()) {
                ev.lock().unwrap().push(e);
            }
        })
        .wait()
        .unwrap();
    let tel: Arc<Mutex<Vec<TelemetryMsg>>> = Arc::default();
    let tl = tel.clone();
    let _tsub = session
        .declare_subscriber("ppc/stream1/robot/omni-0/telemetry")
        .callback(move |s| {
            if let Ok(t) = TelemetryMsg::decode(s.encoding(), &s.payload().to_bytes()) {
                tl.lock().unwrap().push(t);
            }
        })
        .wait()
        .unwrap();
    let out = dir.path().join("out");
    let mut coord = Proc::start(
        dir.path(),
        "coordinator",
        "coordinator",
        &[
            vec![
                "run".into(),
                path.display().to_string(),
                "--out".into(),
                out.display().to_string(),
                "--verdict".into(),
                "report".into(),
            ],
            vec!["--no-multicast-scouting".into(), "-l".into(), endpoint(pc)],
        ]
        .concat(),
    );
    // wait for the run to tick, then stream 1 s of a slow ramp at 50 Hz, then go silent
    let start = std::time::Instant::now();
    while tel.lock().unwrap().is_empty() {
        assert!(
            start.elapsed() < START_TIMEOUT,
            "no telemetry: {}",
            coord.stderr()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let publisher = session
        .declare_publisher("ppc/stream1/ref/teleop")
        .encoding(RefSampleMsg::encoding())
        .wait()
        .unwrap();
    let mut last = vec![0.0; 3];
    for k in 0..50u64 {
        let x = vec![0.0004 * k as f64, -0.0002 * k as f64, 0.0];
        publisher
            .put(
                RefSampleMsg {
                    name: "teleop".into(),
                    seq: k,
                    t: 0.0,
                    x: x.clone(),
                    v: vec![0.02, -0.01, 0.0],
                }
                .encode(),
            )
            .wait()
            .unwrap();
        last = x;
        std::thread::sleep(Duration::from_millis(20));
    }
    // silent now: wait for the stale event and for telemetry of the hold of the last sample
    // (a stale spell while streaming, if the machine stalled this thread, holds an earlier
    // sample: each of the ramp's differs), then end the run
    let start = std::time::Instant::now();
    loop {
        let stale_reported = {
            let evs = events.lock().unwrap();
            evs.iter()
                .position(|e| e.kind == "reference-resumed")
                .is_some_and(|i| evs[i..].iter().any(|e| e.kind == "reference-stale"))
        };
        let held = tel
            .lock()
            .unwrap()
            .iter()
            .any(|t| t.ref_stale && t.x_ref == last);
        if stale_reported && held {
            break;
        }
        assert!(
            start.elapsed() < START_TIMEOUT,
            "no stale event ({stale_reported}) or no hold of the last sample {last:?} \
             ({held}) after the samples stopped: {}",
            coord.stderr()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    stop_run("stream1", &[pc]);
    assert!(coord.wait_ok(START_TIMEOUT).success(), "{}", coord.stderr());
    let evs = events.lock().unwrap();
    let kinds: Vec<&str> = evs.iter().map(|e| e.kind.as_str()).collect();
    let resumed = kinds
        .iter()
        .position(|k| *k == "reference-resumed")
        .unwrap_or_else(|| panic!("no resume event: {kinds:?}"));
    assert!(
        kinds[resumed..].contains(&"reference-stale"),
        "stale reported after the samples stopped: {kinds:?}"
    );
    // after the silence the controller holds exactly the last sample
    let tel = tel.lock().unwrap();
    let held = tel
        .iter()
        .rev()
        .find(|t| t.ref_stale)
        .expect("stale telemetry");
    assert_eq!(held.x_ref, last);
    assert!(
        tel.iter().any(|t| !t.ref_stale),
        "live samples were used while streaming"
    );
}
