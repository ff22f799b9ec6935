//! Issue 8: a hostile publisher on every key expression of a running fleet — random bytes,
//! truncated messages, NaN fields, wrong schema versions, 10 MB payloads. Every node keeps
//! running, refuses and counts what it cannot use, every robot ends the run inside its
//! funnels, and every recorded state is exactly the in-process simulation's.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use node_runtime::ZenohCodec;
use protocol::{
    CmdMsg, EventMsg, RefSampleMsg, RunMsg, Severity, StateMsg, TelemetryMsg, WireMessage,
};
use zenoh::bytes::Encoding;
use zenoh::Wait;

use crate::fleet::States;
use crate::harness::*;

/// A deterministic byte stream (xorshift), so a failure can be replayed.
struct Bytes(u64);

impl Bytes {
    fn next(&mut self) -> u8 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 24) as u8
    }
    fn take(&mut self, n: usize) -> Vec<u8> {
        (0..n).map(|_| self.next()).collect()
    }
}

/// The garbage for one key: (encoding, payload) pairs.
fn garbage_for(key: &str, good: (Encoding, Vec<u8>), rng: &mut Bytes) -> Vec<(Encoding, Vec<u8>)> {
    let (enc, bytes) = good;
    let wrong_version = coordinator::fuzzing::wrong_version(&enc);
    let len = 1 + rng.next() as usize % 200;
    let mut v = vec![
        (enc.clone(), rng.take(len)),
        (Encoding::default(), rng.take(64)),
        (wrong_version, bytes.clone()),
        (enc.clone(), bytes[..bytes.len() / 2].to_vec()),
        (enc.clone(), [bytes.clone(), vec![0xff; 3]].concat()),
        (Encoding::APPLICATION_JSON, br#"{"robot": 1e999}"#.to_vec()),
    ];
    if key.ends_with("/run") {
        v.push((enc, vec![0xff; 8]));
    }
    v
}

#[test]
fn garbage_on_every_key_is_refused_and_counted_and_tracking_is_untouched() {
    let name = "hostile1";
    let dir = TempDir::new(name);
    let manifest = mixed_manifest(name, 1, 1, 3.0, "lockstep");
    let path = dir.write("fleet.toml", &manifest);
    let (pc, pp, pk) = (free_port(), free_port(), free_port());
    let rec = StateRecorder::connect(name, &[pp]);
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
    let mut coord = Proc::start(
        dir.path(),
        "coordinator",
        "coordinator",
        &coordinator_args(&path, &dir.path().join("out"), zenoh_args(pc, &[pp, pk])),
    );
    assert!(
        rec.wait_seq("arm-0", 100, START_TIMEOUT),
        "run started: {}",
        coord.stderr()
    );
    let run_id = rec.states.lock().unwrap()["arm-0"][&0].run_id;

    // the attacker: its own session, connected to every node
    let args = node_runtime::zenoh_args::CommonArgs {
        connect: [pc, pp, pk].iter().map(|p| endpoint(*p)).collect(),
        no_multicast_scouting: true,
        ..Default::default()
    };
    let session = zenoh::open(args.to_config().unwrap()).wait().unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let st = stop.clone();
    let attacker = std::thread::spawn(move || {
        let mut rng = Bytes(0x9e37_79b9_7f4a_7c15);
        let nan = f64::NAN;
        let state = |robot: &str, n: usize| StateMsg {
            robot: robot.into(),
            run_id,
            seq: 1 << 40,
            t: 1e9,
            x: vec![nan; n],
            v: vec![f64::INFINITY; n],
            d: vec![0.0; n],
            u_applied: vec![0.0; n],
            deadline_misses: 0,
            clamps: 0,
            rtt_ns: 0,
            late_rtt_ns: 0,
            tick_late_ns: 0,
        };
        let cmd = |robot: &str, n: usize| CmdMsg {
            robot: robot.into(),
            run_id,
            seq: 1 << 40,
            t: 1e9,
            u: vec![nan; n],
        };
        let mut sent = 0u64;
        let mut rounds = 0u64;
        while !st.load(Ordering::SeqCst) {
            let mut puts: Vec<(String, Encoding, Vec<u8>)> = Vec::new();
            for (robot, n) in [("arm-0", 2), ("omni-0", 3)] {
                let tel = TelemetryMsg {
                    robot: robot.into(),
                    run_id,
                    seq: 1 << 40,
                    t: nan,
                    x_ref: vec![nan; n],
                    v_ref: vec![nan; n],
                    e_x: vec![nan; n],
                    rho_x: vec![nan; n],
                    e_v: vec![],
                    rho_v: vec![],
                    v_r: vec![],
                    u: vec![nan; n],
                    fault: None,
                    ref_stale: false,
                    compute_ns: 0,
                };
                let per_key = [
                    ("state", (StateMsg::encoding(), state(robot, n).encode())),
                    ("cmd", (CmdMsg::encoding(), cmd(robot, n).encode())),
                    ("telemetry", (TelemetryMsg::encoding(), tel.encode())),
                ];
                for (leaf, good) in per_key {
                    let key = format!("ppc/{name}/robot/{robot}/{leaf}");
                    // the NaN-field message itself, well formed
                    puts.push((key.clone(), good.0.clone(), good.1.clone()));
                    for (e, b) in garbage_for(&key, good, &mut rng) {
                        puts.push((key.clone(), e, b));
                    }
                }
            }
            let ev = EventMsg {
                kind: "joint-range".into(),
                robot: Some("arm-0".into()),
                axis: Some(99),
                severity: Severity::Error,
                t_start: nan,
                t_end: None,
                value: Some(nan),
                message: String::new(),
            };
            let rs = RefSampleMsg {
                name: "teleop".into(),
                seq: 1,
                t: nan,
                x: vec![nan; 2],
                v: vec![nan; 2],
            };
            let others = [
                (
                    format!("ppc/{name}/run"),
                    (RunMsg::encoding(), RunMsg::Stop { run_id: 0 }.encode()),
                ),
                (
                    format!("ppc/{name}/events"),
                    (EventMsg::encoding(), ev.encode()),
                ),
                (
                    format!("ppc/{name}/ref/teleop"),
                    (RefSampleMsg::encoding(), rs.encode()),
                ),
                (
                    format!("ppc/{name}/batch/p0/state"),
                    (StateMsg::encoding(), state("arm-0", 2).encode()),
                ),
                (
                    format!("ppc/{name}/batch/p0/cmd/c0"),
                    (CmdMsg::encoding(), cmd("arm-0", 2).encode()),
                ),
                (
                    format!("ppc/{name}/batch/c0/telemetry"),
                    (Encoding::default(), vec![1, 2, 3]),
                ),
            ];
            for (key, good) in others {
                for (e, b) in garbage_for(&key, good, &mut rng) {
                    puts.push((key.clone(), e, b));
                }
            }
            // once a round, a 10 MB payload on every robot key
            if rounds.is_multiple_of(25) {
                for leaf in ["state", "cmd"] {
                    for robot in ["arm-0", "omni-0"] {
                        let key = format!("ppc/{name}/robot/{robot}/{leaf}");
                        let enc = if leaf == "state" {
                            StateMsg::encoding()
                        } else {
                            CmdMsg::encoding()
                        };
                        puts.push((key, enc, vec![0x42; 10 << 20]));
                    }
                }
            }
            for (key, enc, bytes) in puts {
                if session.put(&key, bytes).encoding(enc).wait().is_ok() {
                    sent += 1;
                }
            }
            rounds += 1;
            std::thread::sleep(Duration::from_millis(40));
        }
        sent
    });

    let status = coord.wait_ok(START_TIMEOUT);
    stop.store(true, Ordering::SeqCst);

    let sent = attacker.join().expect("attacker thread");
    assert!(
        sent > 300,
        "the attacker sent {sent} payloads (a few rounds at least)"
    );
    assert!(status.success(), "coordinator: {}", coord.stderr());
    for p in [&mut plant, &mut ctl] {
        let s = p.wait_ok(Duration::from_secs(60));
        assert!(s.success(), "{} exited {s}: {}", p.name, p.stderr());
    }
    for p in [&plant, &ctl, &coord] {
        assert!(
            !p.stderr().contains("panicked"),
            "{}: {}",
            p.name,
            p.stderr()
        );
    }
    // the nodes counted and reported what they refused
    for p in [&plant, &ctl] {
        let err = p.stderr();
        assert!(
            err.contains("refused payloads"),
            "{}: no refusal report\n{err}",
            p.name
        );
    }
    let summary = run_summary(&dir.path().join("out"));
    assert!(summary.rejected_payloads > 0, "coordinator: {summary:?}");

    // the trajectory is the simulation's: none of it reached a plant or a law (from the
    // coordinator's recording; the forged states carry seq 2^40 and are left out)
    let recording =
        coordinator::record::read_recording(&dir.path().join("out").join("run.mcap")).unwrap();
    let mut states = States::new();
    for m in &recording.messages {
        if m.topic.ends_with("/state") {
            if let Ok(s) = serde_json::from_slice::<StateMsg>(&m.data) {
                if s.run_id == run_id && s.seq <= 3000 {
                    states.entry(s.robot.clone()).or_default().insert(s.seq, s);
                }
            }
        }
    }
    // every robot reached the end inside its funnels
    for r in &summary.robots {
        let id = &r.robot;
        assert_eq!(r.last_seq, Some(3000), "{id} reached the end");
        assert!(r.worst_ex_ratio < 1.0, "{id}: |e_x| < rho_x");
        assert_eq!(r.ticks_outside_x, 0, "{id}");
    }
    // and every state that was recorded is the simulation's to 1e-9
    let fleet = coordinator::fleet::Fleet::load_str("test", &manifest).unwrap();
    let mut recorded = 0;
    for cfg in &fleet.robots {
        let trace = coordinator::sim::simulate_config(cfg).unwrap();
        let got = &states[&cfg.id];
        for row in &trace.rows {
            let k = (row.t / cfg.run.dt).round() as u64;
            if let Some(s) = got.get(&k) {
                recorded += 1;
                for (a, b) in s.x.iter().zip(&row.x).chain(s.v.iter().zip(&row.v)) {
                    assert!((a - b).abs() <= 1e-9, "{} tick {k}: {a} vs {b}", cfg.id);
                }
            }
        }
    }
    eprintln!("{recorded} of 6002 states recorded under the flood");
    assert!(
        recorded * 100 >= 6002 * 99,
        "{recorded} of 6002 states recorded (missing ticks: {:?}): {:?}\n{}",
        states
            .iter()
            .map(|(r, m)| (
                r,
                (0..=3000)
                    .filter(|k| !m.contains_key(k))
                    .collect::<Vec<_>>()
            ))
            .collect::<Vec<_>>(),
        summary.recording,
        plant.stderr()
    );
}
