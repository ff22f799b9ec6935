//! Issue 16, item 4: `coordinator replay` of a lockstep recording (complete, commands
//! included) recorded again by a second coordinator process (`coordinator record`), whose
//! `analyze` gives the same per-robot figures; replay refusing a live fleet's keys and a
//! running replay's name; an interrupted replay ending its run.

use std::collections::BTreeMap;
use std::path::Path;
use std::time::{Duration, Instant};

use coordinator::record::reader::read_as_recorded;
use node_runtime::ZenohCodec;
use protocol::RunMsg;
use zenoh::Wait;

use crate::harness::*;

/// A fleet of two arms and one mobile robot, lockstep, 1 s, with `[run] batch` when asked.
fn manifest(name: &str, batch: bool) -> String {
    let m = mixed_manifest(name, 2, 1, 1.0, "lockstep");
    if batch {
        m.replacen("[run]\n", "[run]\nbatch = true\n", 1)
    } else {
        m
    }
}

/// Waits until `p`'s stderr contains `text`, failing with it after `START_TIMEOUT`.
fn wait_for_stderr(p: &Proc, text: &str) {
    let start = Instant::now();
    while !p.stderr().contains(text) {
        assert!(
            start.elapsed() < START_TIMEOUT,
            "{}: no {text:?} in\n{}",
            p.name,
            p.stderr()
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// `coordinator analyze --json FILE`, parsed.
fn analyze(dir: &Path, tag: &str, file: &Path) -> serde_json::Value {
    let args = vec![
        "analyze".into(),
        "--json".into(),
        file.display().to_string(),
    ];
    let mut p = Proc::start(dir, &format!("analyze-{tag}"), "coordinator", &args);
    assert!(p.wait_ok(START_TIMEOUT).success(), "{}", p.stderr());
    serde_json::from_str(&p.stdout()).unwrap_or_else(|e| panic!("{tag}: {e}\n{}", p.stdout()))
}

/// Asserts `a` and `b` equal, numbers to 1e-12 (relative beyond 1), naming the field.
fn assert_same(path: &str, a: &serde_json::Value, b: &serde_json::Value) {
    use serde_json::Value as V;
    match (a, b) {
        (V::Number(x), V::Number(y)) => {
            let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
            let tol = 1e-12 * x.abs().max(1.0);
            assert!((x - y).abs() <= tol, "{path}: {x} vs {y}");
        }
        (V::Array(x), V::Array(y)) => {
            assert_eq!(x.len(), y.len(), "{path}: lengths");
            for (i, (x, y)) in x.iter().zip(y).enumerate() {
                assert_same(&format!("{path}[{i}]"), x, y);
            }
        }
        (V::Object(x), V::Object(y)) => {
            let (kx, ky): (Vec<_>, Vec<_>) = (x.keys().collect(), y.keys().collect());
            assert_eq!(kx, ky, "{path}: fields");
            for (k, v) in x {
                assert_same(&format!("{path}.{k}"), v, &y[k]);
            }
        }
        _ => assert_eq!(a, b, "{path}"),
    }
}

/// Messages per topic as recorded (batches whole), the fleet chunk replaced by `<fleet>`.
fn counts(file: &Path, fleet: &str) -> BTreeMap<String, u64> {
    let rec = read_as_recorded(file).expect("recording reads");
    let mut n = BTreeMap::new();
    for m in &rec.messages {
        let topic = m
            .topic
            .replacen(&format!("ppc/{fleet}/"), "ppc/<fleet>/", 1);
        *n.entry(topic).or_default() += 1;
    }
    n
}

/// A test-side Zenoh session connected to `port`.
fn open_session(port: u16) -> zenoh::Session {
    let args = node_runtime::zenoh_args::CommonArgs {
        connect: vec![endpoint(port)],
        no_multicast_scouting: true,
        ..Default::default()
    };
    zenoh::open(args.to_config().expect("config"))
        .wait()
        .expect("open zenoh")
}

/// The replay fleet's status answer once it says `running` (fails if the replay ends first).
fn status_while_running(
    session: &zenoh::Session,
    fleet: &str,
    replay: &mut Proc,
) -> serde_json::Value {
    loop {
        let replies = session
            .get(format!("ppc/{fleet}/status"))
            .timeout(Duration::from_millis(500))
            .wait()
            .expect("status query");
        while let Ok(r) = replies.recv() {
            let Ok(s) = r.result() else { continue };
            let v: serde_json::Value =
                serde_json::from_slice(&s.payload().to_bytes()).expect("status JSON");
            if v["phase"] == "running" {
                return v;
            }
        }
        assert!(
            replay.wait_timeout(Duration::from_millis(20)).is_none(),
            "the replay ended before its status said running: {}",
            replay.stderr()
        );
    }
}

/// Each message of a re-recorded replay: its receipt time less its log time divided by
/// `speed` (both from the first message's), in s; (1st percentile, median, 99th
/// percentile). With the original timing kept, the spread p99 − p1 is small; a replay that
/// did not wait spreads by the run's length divided by the speed. Percentiles rather than
/// min and max: one deschedule of the replay or the recorder on a loaded machine delays the
/// messages due meanwhile (the replay then catches up: its schedule is absolute), and those
/// few must not decide.
fn timing_lag(file: &Path, speed: f64) -> (f64, f64, f64) {
    let rec = read_as_recorded(file).expect("recording reads");
    let timed: Vec<_> = rec
        .messages
        .iter()
        .filter(|m| !m.topic.ends_with("/run"))
        .collect();
    let first = timed.first().expect("messages");
    let mut lag: Vec<f64> = timed
        .iter()
        .map(|m| {
            let recv = m.publish_time.saturating_sub(first.publish_time) as f64 * 1e-9;
            let due = m.log_time.saturating_sub(first.log_time) as f64 * 1e-9 / speed;
            recv - due
        })
        .collect();
    lag.sort_by(f64::total_cmp);
    let at = |q: f64| lag[(q * (lag.len() - 1) as f64).round() as usize];
    eprintln!(
        "lag min {:.4} s, max {:.4} s over {} messages",
        lag[0],
        lag[lag.len() - 1],
        lag.len()
    );
    (at(0.01), at(0.5), at(0.99))
}

/// The wall time a replay reports (`… in 0.52 s`).
fn replay_wall_s(stderr: &str) -> f64 {
    let line = stderr
        .lines()
        .find(|l| l.starts_with("replayed "))
        .expect("the replay's report");
    let s = line
        .rsplit(" in ")
        .next()
        .and_then(|s| s.strip_suffix(" s"));
    s.and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("no wall time in {line:?}"))
}

/// Run → replay (at `speed`, with commands) → record: both files analyse the same, robot by
/// robot and field by field, and hold the same messages on every channel; a timed replay
/// takes the run's time divided by the speed.
fn replay_round_trip(name: &str, batch: bool, speed: f64) {
    let dir = TempDir::new(name);
    let (mut run, out) = run_spawning(&dir, &manifest(name, batch), &["--no-plots"]);
    assert!(run.wait_ok(START_TIMEOUT).success(), "{}", run.stderr());
    let summary = run_summary(&out);
    let c = summary
        .recording
        .as_ref()
        .and_then(|r| r.completeness.as_ref());
    assert!(
        c.is_some_and(|c| c.complete()),
        "the recording is complete: {c:?}"
    );
    let original = out.join("run.mcap");
    let replayed = format!("{name}-replay");
    let port = free_port();
    let again = dir.path().join("again");
    let record_args: Vec<String> = [
        vec!["record".into(), "--fleet".into(), replayed.clone()],
        vec![
            "--out".into(),
            again.display().to_string(),
            "--wait".into(),
            "120".into(),
        ],
        zenoh_args(port, &[]),
    ]
    .concat();
    let mut record = Proc::start(dir.path(), "record", "coordinator", &record_args);
    wait_for_stderr(&record, "waiting for its run");
    let replay_args: Vec<String> = [
        vec![
            "replay".into(),
            original.display().to_string(),
            "--commands".into(),
        ],
        vec![
            "--speed".into(),
            speed.to_string(),
            "--wait-subscribers".into(),
            "60".into(),
        ],
        vec![
            "--no-multicast-scouting".into(),
            "-e".into(),
            endpoint(port),
        ],
    ]
    .concat();
    let session = (speed > 0.0).then(|| open_session(port));
    let mut replay = Proc::start(dir.path(), "replay", "coordinator", &replay_args);
    if let Some(session) = &session {
        let status = status_while_running(session, &replayed, &mut replay);
        assert_eq!(status["fleet"], replayed.as_str());
        assert_eq!(status["replay"], original.display().to_string());
        assert_eq!(status["run_id"], summary.run_id);
        assert_eq!(status["speed"], speed);
        let progress = status["progress"].as_f64().expect("progress");
        assert!((0.0..=1.0).contains(&progress), "{status}");
    }
    assert!(
        replay.wait_ok(START_TIMEOUT).success(),
        "{}",
        replay.stderr()
    );
    assert!(
        record.wait_ok(START_TIMEOUT).success(),
        "{}",
        record.stderr()
    );
    assert!(
        record.stderr().contains("until its Stop"),
        "{}",
        record.stderr()
    );
    if speed > 0.0 {
        // the recording spans t = 0 … 1 s of run time
        let wall = replay_wall_s(&replay.stderr());
        assert!(
            wall >= 1.0 / speed && wall < 1.0 / speed + 10.0,
            "{wall} s at speed {speed}"
        );
        let lag = timing_lag(&again.join("run.mcap"), speed);
        eprintln!("{name}: receipt − log time / speed, (p1, median, p99) s: {lag:?}");
        // a quarter of the replay's length (1 s of run time / speed): a replay that put
        // everything at once would spread by all of it (1/speed), one paced at 1 instead
        // of 0.25 by three quarters; a stall of the machine shorter than that, or longer
        // but over less than 1 % of the messages, does not
        let bound = 0.25 / speed;
        assert!(
            lag.2 - lag.0 < bound,
            "messages arrived on their time (p99 − p1 < {bound} s): {lag:?}"
        );
    }
    let file = again.join("run.mcap");
    // record's summary.json: the same run, robots and verdicts as the run's own
    let resummed = run_summary(&again);
    assert_eq!(
        (resummed.fleet.as_str(), resummed.run_id),
        (replayed.as_str(), summary.run_id)
    );
    assert_eq!((resummed.ticks, resummed.robots.len()), (summary.ticks, 3));
    let kept = |s: &coordinator::run_summary::RunSummary| -> Vec<(String, bool)> {
        s.verdicts
            .iter()
            .map(|v| (v.robot.clone(), v.kept))
            .collect()
    };
    assert_eq!(kept(&resummed), kept(&summary));
    assert_eq!(resummed.feasibility, summary.feasibility);
    let (a, b) = (
        analyze(dir.path(), "a", &original),
        analyze(dir.path(), "b", &file),
    );
    assert_eq!(
        (a["fleet"].as_str(), b["fleet"].as_str()),
        (Some(name), Some(replayed.as_str()))
    );
    assert_eq!(a["run_id"], b["run_id"]);
    assert_eq!(
        (a["undecodable"].as_u64(), b["undecodable"].as_u64()),
        (Some(0), Some(0))
    );
    let robots = a["robots"].as_array().expect("robots");
    assert_eq!(robots.len(), 3);
    for r in robots {
        assert_eq!(r["ticks_seen"], 1001, "{}", r["robot"]);
        assert!(
            r["cmds_seen"].as_u64() > Some(990),
            "{}: commands recorded",
            r["robot"]
        );
    }
    assert_same("robots", &a["robots"], &b["robots"]);
    assert_same("events", &a["events"], &b["events"]);
    // every fleet channel holds the same messages; the run channel gains the replay's Stop;
    // the 3D view's channels (`…/viz/…`, derived, not wire messages) are not replayed
    let (mut ca, mut cb) = (counts(&original, name), counts(&file, &replayed));
    assert!(
        ca.keys().any(|k| k.contains("/viz/tf/")),
        "3D channels: {ca:?}"
    );
    ca.retain(|k, _| !k.contains("/viz/"));
    assert_eq!(ca.remove("ppc/<fleet>/run"), Some(1), "the run's Start");
    assert_eq!(
        cb.remove("ppc/<fleet>/run"),
        Some(2),
        "Start and the replay's Stop"
    );
    assert_eq!(ca, cb);
    let batched = ca.keys().filter(|k| k.contains("/batch/")).count();
    assert_eq!(batched > 0, batch, "batches recorded as sent: {ca:?}");
}

#[test]
fn replay_of_a_lockstep_run_recorded_again_analyzes_the_same() {
    replay_round_trip("rpk", false, 0.0);
}

/// Batched, and with its original timing (its status queryable answering meanwhile), at a
/// quarter of real time: the 1 s run takes 4 s, so the status is caught while running and
/// the pacing is judged over a span that a loaded machine's stalls are small against.
#[test]
fn replay_of_a_batched_lockstep_run_recorded_again_analyzes_the_same() {
    replay_round_trip("rpb", true, 0.25);
}

/// A replay under the name of a fleet that is running refuses, and puts no run marker of
/// its recording there; under the recorded fleet's own name it refuses too.
#[test]
fn replay_refuses_the_keys_of_a_live_fleet() {
    let src = TempDir::new("rpl-src");
    let short = mixed_manifest("rplsrc", 1, 0, 0.2, "lockstep");
    let (mut run, out) = run_spawning(&src, &short, &["--no-plots"]);
    assert!(run.wait_ok(START_TIMEOUT).success(), "{}", run.stderr());
    let recording = out.join("run.mcap");
    let recorded_run = run_summary(&out).run_id;

    let live = TempDir::new("rpl-live");
    let port = free_port();
    let long = mixed_manifest("rpllive", 1, 0, 120.0, "realtime");
    let zenoh = ["--no-multicast-scouting", "-l", &endpoint(port)];
    let mut flags = vec!["--no-plots", "--no-preflight", "--pin", "off"];
    flags.extend(zenoh);
    let (mut fleet, _) = run_spawning(&live, &long, &flags);
    let states = StateRecorder::connect("rpllive", &[port]);
    assert!(
        states.wait_seq("arm-0", 10, START_TIMEOUT),
        "{}",
        fleet.stderr()
    );

    // a subscriber on the live fleet's run key, counting the recorded run's markers
    let session = open_session(port);
    let markers = std::sync::Arc::new(std::sync::atomic::AtomicU64::new(0));
    let m = markers.clone();
    let _sub = session
        .declare_subscriber("ppc/rpllive/run")
        .callback(move |s| {
            let msg = RunMsg::decode(s.encoding(), &s.payload().to_bytes());
            let id = match msg {
                Ok(RunMsg::Start { run_id, .. } | RunMsg::Stop { run_id }) => run_id,
                Err(_) => return,
            };
            if id == recorded_run {
                m.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
            }
        })
        .wait()
        .unwrap();

    let replay = |tag: &str, fleet_name: &str| {
        let args: Vec<String> = [
            vec![
                "replay".into(),
                recording.display().to_string(),
                "--speed".into(),
                "0".into(),
            ],
            vec![
                "--fleet".into(),
                fleet_name.into(),
                // generous: the live fleet's answer may be slow on a loaded machine
                "--live-timeout".into(),
                "20".into(),
            ],
            vec![
                "--no-multicast-scouting".into(),
                "-e".into(),
                endpoint(port),
            ],
        ]
        .concat();
        let mut p = Proc::start(live.path(), tag, "coordinator", &args);
        let status = p.wait_ok(START_TIMEOUT);
        (status, p.stderr())
    };
    let (status, err) = replay("replay-live", "rpllive");
    assert_eq!(status.code(), Some(1), "{err}");
    assert!(
        err.contains("refusing to replay on fleet \"rpllive\": it is live"),
        "{err}"
    );
    assert!(
        err.contains("coordinator/c") && err.contains("plant/"),
        "names what answered: {err}"
    );
    assert!(err.contains("ppc/rpllive/status answers"), "{err}");
    let (status, err) = replay("replay-same", "rplsrc");
    assert_eq!(status.code(), Some(1), "{err}");
    assert!(
        err.contains("recorded fleet's own name \"rplsrc\""),
        "{err}"
    );
    // the live fleet goes on, and heard no run marker of the recording
    let seq = states.last_seq("arm-0").unwrap_or(0);
    assert!(
        states.wait_seq("arm-0", seq + 10, START_TIMEOUT),
        "the live run goes on"
    );
    assert_eq!(markers.load(std::sync::atomic::Ordering::SeqCst), 0);
    // SAFETY: kill(2) on the pid of a child this test started.
    unsafe { libc::kill(fleet.pid() as i32, libc::SIGINT) };
    fleet.wait_ok(START_TIMEOUT);
}

/// While a replay runs, a second one under its name refuses (the first's token and status
/// answer); the first, interrupted, puts its run's `Stop`, so a recorder of it ends.
#[test]
fn a_second_replay_refuses_and_an_interrupted_one_puts_its_stop() {
    let dir = TempDir::new("rp-twice");
    let (mut run, out) = run_spawning(
        &dir,
        &mixed_manifest("rpt", 1, 0, 1.0, "lockstep"),
        &["--no-plots"],
    );
    assert!(run.wait_ok(START_TIMEOUT).success(), "{}", run.stderr());
    let recording = out.join("run.mcap").display().to_string();
    let run_id = run_summary(&out).run_id;
    let port = free_port();
    let again = dir.path().join("again");
    let record_args: Vec<String> = [
        vec![
            "record".into(),
            "--fleet".into(),
            "rpt-replay".into(),
            "--out".into(),
        ],
        vec![again.display().to_string(), "--wait".into(), "120".into()],
        zenoh_args(port, &[]),
    ]
    .concat();
    let mut record = Proc::start(dir.path(), "record", "coordinator", &record_args);
    wait_for_stderr(&record, "waiting for its run");
    let replay_args = |extra: &[&str]| -> Vec<String> {
        let mut a: Vec<String> = vec!["replay".into(), recording.clone()];
        a.extend(extra.iter().map(|s| s.to_string()));
        a.extend([
            "--no-multicast-scouting".into(),
            "-e".into(),
            endpoint(port),
        ]);
        a
    };
    // 1 s of run time at 1/50 of real time: 50 s, unless interrupted
    let slow = replay_args(&["--speed", "0.02", "--wait-subscribers", "60"]);
    let mut first = Proc::start(dir.path(), "replay-1", "coordinator", &slow);
    let session = open_session(port);
    let status = status_while_running(&session, "rpt-replay", &mut first);
    assert_eq!(status["run_id"], run_id);
    let mut second = Proc::start(
        dir.path(),
        "replay-2",
        "coordinator",
        // a generous wait for the first replay's answer on a loaded machine
        &replay_args(&["--speed", "0", "--live-timeout", "20"]),
    );
    let s = second.wait_ok(START_TIMEOUT);
    let err = second.stderr();
    assert_eq!(s.code(), Some(1), "{err}");
    let token = format!("coordinator/replay-{} alive", first.pid());
    assert!(
        err.contains("\"rpt-replay\": it is live") && err.contains(&token),
        "{err}"
    );
    assert!(err.contains("ppc/rpt-replay/status answers"), "{err}");
    // SAFETY: kill(2) on the pid of a child this test started.
    unsafe { libc::kill(first.pid() as i32, libc::SIGINT) };
    let s = first.wait_ok(START_TIMEOUT);
    assert_eq!(s.code(), Some(130), "interrupted: {}", first.stderr());
    assert!(
        record.wait_ok(START_TIMEOUT).success(),
        "{}",
        record.stderr()
    );
    assert!(
        record.stderr().contains("until its Stop"),
        "{}",
        record.stderr()
    );
    let n = counts(&again.join("run.mcap"), "rpt-replay");
    assert_eq!(
        n.get("ppc/<fleet>/run"),
        Some(&2),
        "Start and the interrupted replay's Stop"
    );
    let states = n.get("ppc/<fleet>/robot/arm-0/state").copied().unwrap_or(0);
    assert!(states < 1001, "interrupted before the end: {states} states");
}
