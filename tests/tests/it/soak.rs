//! Issue 19 item 5: `coordinator soak-report` on a soak folder built without network
//! namespaces — a short lockstep batch run of real processes (plant-sim, controller,
//! coordinator over Zenoh) whose controller is SIGKILLed and started again, with the
//! `faults.jsonl` of those instants and an `rss.tsv` sampled from /proc; then corrupted
//! copies of its recording (rewritten with the mcap crate) that the report must refuse.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use crate::harness::*;

const DT: f64 = 0.001;
const WATCHDOG_TICKS: u64 = 20;

/// One SCARA and one omni in batch mode on one `[deploy]` host ("local", the hub), every
/// law in the controller process; a lockstep command is waited for 1 s.
fn manifest(name: &str, duration: f64) -> String {
    mixed_manifest(name, 1, 1, duration, "lockstep")
        .replacen("[run]\n", "[run]\nbatch = true\nlockstep_timeout = 1.0\n", 1)
        + "\n[deploy]\nhosts = { local = \"127.0.0.1\" }\ncoordinator_host = \"local\"\ndefault_host = \"local\"\n"
}

/// `minute<TAB>name<TAB>pid<TAB>VmRSS<TAB>RssAnon<TAB>RssFile` (KiB) of each process, from
/// /proc/<pid>/status, as `deploy/multihost/soak.sh` samples it.
fn rss_lines(minute: u64, procs: &[(&str, u32)]) -> String {
    let mut s = String::new();
    for (name, pid) in procs {
        let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
        let kib = |field: &str| {
            status
                .lines()
                .find_map(|l| l.strip_prefix(field))
                .and_then(|v| v.split_whitespace().next())
                .and_then(|v| v.parse::<u64>().ok())
        };
        if let (Some(rss), Some(anon), Some(file)) =
            (kib("VmRSS:"), kib("RssAnon:"), kib("RssFile:"))
        {
            s += &format!("{minute}\t{name}\t{pid}\t{rss}\t{anon}\t{file}\n");
        }
    }
    s
}

/// Runs `coordinator soak-report DIR --json DIR/report.json`: (exit code, stdout + stderr,
/// the JSON when written).
fn soak_report(dir: &Path) -> (i32, String, Option<serde_json::Value>) {
    let json = dir.join("report.json");
    let out = Command::new(bin("coordinator"))
        .arg("soak-report")
        .arg(dir)
        .arg("--json")
        .arg(&json)
        .output()
        .expect("run coordinator soak-report");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    let report = std::fs::read(&json)
        .ok()
        .and_then(|b| serde_json::from_slice(&b).ok());
    (out.status.code().unwrap_or(-1), text, report)
}

/// A copy of soak folder `src` at `dst` whose run-2/run.mcap is rewritten with the mcap
/// crate, every state of every batch passed through `edit` (false: delete it).
fn corrupted_copy(src: &Path, dst: &Path, edit: &dyn Fn(&mut serde_json::Value) -> bool) {
    std::fs::create_dir_all(dst.join("run-2")).expect("copy dir");
    for f in ["fleet.toml", "faults.jsonl", "rss.tsv"] {
        std::fs::copy(src.join(f), dst.join(f)).expect("copy input");
    }
    let bytes = std::fs::read(src.join("run-2/run.mcap")).expect("recording");
    let file = std::fs::File::create(dst.join("run-2/run.mcap")).expect("create copy");
    let mut w = mcap::Writer::new(std::io::BufWriter::new(file)).expect("mcap writer");
    let mut channels: BTreeMap<u16, u16> = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).expect("mcap stream") {
        let m = m.expect("message");
        let id = match channels.get(&m.channel.id) {
            Some(id) => *id,
            None => {
                let sid = match &m.channel.schema {
                    Some(s) => w.add_schema(&s.name, &s.encoding, &s.data).expect("schema"),
                    None => 0,
                };
                let id = w
                    .add_channel(
                        sid,
                        &m.channel.topic,
                        &m.channel.message_encoding,
                        &m.channel.metadata,
                    )
                    .expect("channel");
                channels.insert(m.channel.id, id);
                id
            }
        };
        let mut data = m.data.to_vec();
        if m.channel.topic.contains("/batch/") && m.channel.topic.ends_with("/state") {
            let mut batch: serde_json::Value = serde_json::from_slice(&data).expect("batch json");
            let states = batch["states"].as_array_mut().expect("states");
            states.retain_mut(|s| edit(s));
            data = serde_json::to_vec(&batch).expect("batch json");
        }
        let header = mcap::records::MessageHeader {
            channel_id: id,
            sequence: m.sequence,
            log_time: m.log_time,
            publish_time: m.publish_time,
        };
        w.write_to_known_channel(&header, &data).expect("write");
    }
    w.finish().expect("finish copy");
}

/// From the recording: per robot, seq → (deadline_misses, receipt).
fn recorded(out: &Path) -> BTreeMap<String, BTreeMap<u64, (u64, u64)>> {
    let rec = coordinator::record::read_recording(&out.join("run.mcap")).expect("recording");
    let mut m: BTreeMap<String, BTreeMap<u64, (u64, u64)>> = BTreeMap::new();
    for msg in rec.messages.iter().filter(|m| m.topic.ends_with("/state")) {
        let s: protocol::StateMsg = serde_json::from_slice(&msg.data).expect("state");
        m.entry(s.robot)
            .or_default()
            .entry(s.seq)
            .or_insert((s.deadline_misses, msg.publish_time));
    }
    m
}

/// Kill the controller mid-run and start it again: the report finds the kill and each
/// robot's safe stop, with latency = (first silent tick − kill tick) + watchdog_ticks − 1.
/// In lockstep the plant waits for command k (1 s, then 50 ms per silent tick), so run time
/// does not follow the wall clock: the report places the kill on each robot's ticks by the
/// coordinator's receipts (the last state received by the kill's instant, which the test
/// recomputes from the recording); the first silent tick (state k+1 counts one more missed
/// command than state k) is that tick or a few later — commands the dying controller still
/// sent for states the coordinator had not yet received — and the stop begins at its
/// watchdog_ticks-th silent tick. The consistency check passes; a copy
/// with one braked state's u_applied changed, or with one state deleted well before the
/// kill, fails naming the robot and the seq.
#[test]
fn soak_report_finds_a_controller_kill_and_refuses_corrupted_recordings() {
    let name = "soak-kill";
    let dir = TempDir::new(name);
    let duration = 6.0;
    let ticks = (duration / DT).round() as u64;
    let path = dir.write("fleet.toml", &manifest(name, duration));
    let (pc, pp, pk) = (free_port(), free_port(), free_port());
    let rec = StateRecorder::connect(name, &[pp]);
    let node = |z: Vec<String>| node_args(name, z);
    let plant = Proc::start(
        dir.path(),
        "plant",
        "plant-sim",
        &node(zenoh_args(pp, &[pc])),
    );
    let mut ctl = Proc::start(
        dir.path(),
        "controller-1",
        "controller",
        &node(zenoh_args(pk, &[pc, pp])),
    );
    let out = dir.path().join("run-2");
    let mut coord = Proc::start(
        dir.path(),
        "coordinator",
        "coordinator",
        &coordinator_args(&path, &out, zenoh_args(pc, &[pp, pk])),
    );
    assert!(
        rec.wait_seq("arm-0", 1000, START_TIMEOUT),
        "run started: {}",
        coord.stderr()
    );
    let mut rss = rss_lines(
        0,
        &[
            ("plant-sim", plant.pid()),
            ("controller", ctl.pid()),
            ("coordinator", coord.pid()),
        ],
    );
    let kill_ns = node_runtime::node::unix_now_ns();
    ctl.kill9();
    // the stop is on after 20 silent ticks: let it last 20 more (the plant's states count
    // the misses)
    let waited = Instant::now();
    while rec
        .states
        .lock()
        .unwrap()
        .get("arm-0")
        .and_then(|s| s.values().next_back())
        .is_none_or(|s| s.deadline_misses < 2 * WATCHDOG_TICKS)
    {
        assert!(
            waited.elapsed() < START_TIMEOUT,
            "no safe stop: {}",
            coord.stderr()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let ctl2 = Proc::start(
        dir.path(),
        "controller-2",
        "controller",
        &node(zenoh_args(free_port(), &[pc, pp])),
    );
    let restart_ns = node_runtime::node::unix_now_ns();
    // the second sample once the run goes on (the restarted controller has its configs)
    assert!(
        rec.wait_seq("arm-0", 1500, START_TIMEOUT),
        "resumed: {}",
        coord.stderr()
    );
    rss += &rss_lines(
        1,
        &[
            ("plant-sim", plant.pid()),
            ("controller", ctl2.pid()),
            ("coordinator", coord.pid()),
        ],
    );
    coord.wait_timeout(START_TIMEOUT).expect("the run ended");
    dir.write(
        "faults.jsonl",
        &format!("{{\"kind\": \"controller-kill\", \"host\": \"local\", \"start_unix_ns\": {kill_ns}, \"end_unix_ns\": {restart_ns}}}\n"),
    );
    dir.write("rss.tsv", &rss);

    let took = Instant::now();
    let (code, text, report) = soak_report(dir.path());
    eprintln!(
        "{text}soak-report took {:.2} s",
        took.elapsed().as_secs_f64()
    );
    assert_eq!(code, 0, "soak-report: {text}");
    let report = report.expect("the JSON report");
    assert_eq!(report["passed"], true, "{text}");
    let states = recorded(&out);
    let kill = &report["faults"][0];
    assert_eq!(kill["fault"]["kind"], "controller-kill");
    let stops = kill["stops"].as_array().expect("stops");
    assert_eq!(
        stops.len(),
        2,
        "both robots' controller was on host local: {text}"
    );
    for s in stops {
        let robot = s["robot"].as_str().expect("robot");
        let mine = &states[robot];
        let fault_tick = mine
            .iter()
            .filter(|(_, (_, at))| *at <= kill_ns)
            .map(|(k, _)| *k)
            .max()
            .expect("states before the kill");
        // the first tick stepped without its command: state k+1 counts one miss more
        let first_silent = mine
            .range(fault_tick..)
            .find(|(k, (m, _))| mine.get(&(*k + 1)).is_some_and(|(n, _)| n > m))
            .map(|(k, _)| *k)
            .expect("a missed command after the kill");
        let stop_tick = first_silent + WATCHDOG_TICKS - 1;
        eprintln!("{robot}: kill at tick {fault_tick}, first silent tick {first_silent}, stop at {stop_tick}, resumed {} s after the restart", s["resumed_after_end_s"]);
        assert_eq!(s["fault_tick"].as_u64(), Some(fault_tick), "{robot}: {s}");
        assert_eq!(s["stop_tick"].as_u64(), Some(stop_tick), "{robot}: {s}");
        assert_eq!(
            s["latency_ticks"].as_i64(),
            Some((stop_tick - fault_tick) as i64),
            "{robot}: {s}"
        );
        // the ticks between the kill and the plant noticing: commands the controller still
        // sent for states the coordinator had not yet received at the kill's instant — the
        // plant was waiting at tick `first_silent` already just after the kill, and waited
        // its lockstep timeout (1 s) there. The times are the coordinator's receipts
        // (through its 5 ms tap), which a loaded machine delays by up to hundreds of ms, so
        // the bounds leave room for that and still tell the cases apart: the state of the
        // first silent tick arrives before a lockstep timeout (1 s) could have run out after
        // the kill (so the plant was waiting there already, not after another timeout), and
        // the next one more than 0.5 s later, which the 1 s wait gives even with a receipt
        // delayed by half of it and the 50 ms of a later silent tick does not
        let at = |k: u64| mine.get(&k).map(|(_, at)| *at).expect("recorded");
        assert!(
            at(first_silent) < kill_ns + 1_000_000_000,
            "{robot}: tick {first_silent} published {} ms after the kill",
            (at(first_silent) as f64 - kill_ns as f64) * 1e-6
        );
        assert!(
            at(first_silent + 1) - at(first_silent) > 500_000_000,
            "{robot}: the plant waited its lockstep timeout at tick {first_silent}"
        );
        let resumed = s["resumed_after_end_s"].as_f64().expect("resumed");
        assert!(
            resumed > 0.0 && resumed < START_TIMEOUT.as_secs_f64(),
            "{robot}: {s}"
        );
    }
    let kinds = report["by_kind"].as_array().expect("by kind");
    assert_eq!(kinds[0]["count"], 1);
    assert_eq!(kinds[0]["not_stopped"].as_array().map(Vec::len), Some(0));
    for r in report["robots"].as_array().expect("robots") {
        assert_eq!(
            r["states"].as_u64(),
            Some(ticks + 1),
            "every state recorded: {r}"
        );
        assert!(
            r["stop_ticks_checked"].as_u64() >= Some(WATCHDOG_TICKS),
            "the 20 stopped ticks before the restart: {r}"
        );
        assert_eq!(r["violation_count"], 0, "{r}");
    }
    let controllers: Vec<&serde_json::Value> = report["memory"]
        .as_array()
        .expect("memory")
        .iter()
        .filter(|m| m["name"] == "controller")
        .collect();
    assert!(
        controllers.len() == 2 && controllers.iter().all(|m| m["restarted"] == true),
        "{controllers:?}"
    );
    // the resident set's parts are read: anonymous plus file-backed is the resident set
    for m in report["memory"].as_array().expect("memory") {
        let (anon, file) = (m["anon"]["base_kib"].as_u64(), m["file"][0].as_u64());
        assert!(
            anon.zip(file).is_some_and(|(a, f)| a > 0
                && f > 0
                && a + f <= m["base"][1].as_u64().unwrap_or(0)),
            "RssAnon + RssFile (+ RssShmem) is VmRSS: {m}"
        );
    }

    // one braked state's u_applied changed
    let stop = stops.iter().find(|s| s["robot"] == "arm-0").expect("arm-0");
    let bad_seq = stop["stop_tick"].as_u64().expect("stop") + 2;
    let edited: PathBuf = dir.path().join("edited");
    corrupted_copy(dir.path(), &edited, &|s| {
        if s["robot"] == "arm-0" && s["seq"].as_u64() == Some(bad_seq) {
            let u = s["u_applied"][0].as_f64().expect("u");
            s["u_applied"][0] = serde_json::json!(u + 0.25);
        }
        true
    });
    let (code, text, _) = soak_report(&edited);
    assert_eq!(code, 1, "{text}");
    assert!(text.contains(&format!("arm-0: 1 violation(s); the first at seq {bad_seq}: command applied during the safe stop")), "{text}");

    // one state deleted long before the kill
    let deleted = dir.path().join("deleted");
    corrupted_copy(dir.path(), &deleted, &|s| {
        !(s["robot"] == "omni-0" && s["seq"].as_u64() == Some(300))
    });
    let (code, text, _) = soak_report(&deleted);
    assert_eq!(code, 1, "{text}");
    assert!(text.contains("omni-0 from seq 300, 1 missing"), "{text}");
}
