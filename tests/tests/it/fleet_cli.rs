//! Issue 16: the fleet CLI `ppc`, run as separate processes against a running fleet (lockstep,
//! spawned by the coordinator, which listens on a port of the test's own): `status --json`,
//! `events --json`, `echo` of a per-robot key and of a batch key (split per robot), `hz`,
//! `stop` ending the run cleanly (the coordinator's normal summary, a complete recording),
//! and `top` in a detached tmux session of 12 lines showing 20 robots, scrolled.

use std::collections::BTreeSet;
use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use protocol::EventMsg;
use serde_json::Value;

use crate::harness::*;

/// Runs `ppc ARGS` with `PPC_FLEET` and `PPC_CONNECT` set (killed after `limit`).
pub fn ppc_env(fleet: &str, endpoint: &str, args: &[&str], limit: Duration) -> Output {
    let mut child = Command::new(bin("ppc"))
        .args(args)
        .env("PPC_FLEET", fleet)
        .env("PPC_CONNECT", endpoint)
        .env("RUST_LOG", "warn,zenoh=error")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("starting ppc");
    let start = Instant::now();
    while child.try_wait().ok().flatten().is_none() {
        if start.elapsed() > limit {
            let _ = child.kill();
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().expect("ppc's output")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// The JSON lines of a successful `ppc` run.
fn json_lines(out: &Output, what: &str) -> Vec<Value> {
    assert!(
        out.status.success(),
        "{what}: {}\n{}",
        out.status,
        text(&out.stderr)
    );
    text(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{what}: {l:?}: {e}")))
        .collect()
}

/// Polls `ppc status --json` until the run is in progress: the status.
fn wait_running(fleet: &str, ep: &str, coord: &mut Proc) -> Value {
    let start = Instant::now();
    loop {
        let out = ppc_env(
            fleet,
            ep,
            &["status", "--json", "--timeout", "2"],
            START_TIMEOUT,
        );
        if out.status.success() {
            let s: Value = serde_json::from_slice(&out.stdout).expect("status JSON");
            if s["phase"] == "running" && s["robots"].as_array().is_some_and(|r| !r.is_empty()) {
                return s;
            }
        }
        assert!(
            coord.wait_timeout(Duration::ZERO).is_none(),
            "the coordinator exited: {}",
            coord.stderr()
        );
        assert!(
            start.elapsed() < START_TIMEOUT,
            "no running status: {}",
            coord.stderr()
        );
        std::thread::sleep(Duration::from_millis(200));
    }
}

/// Starts a lockstep fleet of `manifest` (spawned by the coordinator) that the test reaches
/// on its own port: the coordinator, its out dir and the endpoint.
fn start_fleet(dir: &TempDir, manifest: &str) -> (Proc, std::path::PathBuf, String) {
    let port = free_port();
    let ep = endpoint(port);
    let (coord, out) = run_spawning(
        dir,
        manifest,
        &["--no-plots", "--no-multicast-scouting", "-l", &ep],
    );
    (coord, out, ep)
}

/// `ppc stop`, then the coordinator's normal end: exit 0, its summary, a complete and
/// readable recording of the run stopped before its end.
fn stop_and_check(fleet: &str, ep: &str, coord: &mut Proc, out: &Path, ticks: u64) {
    let stop = ppc_env(fleet, ep, &["stop"], START_TIMEOUT);
    let ack: Value = serde_json::from_slice(&stop.stdout).unwrap_or_else(|e| {
        panic!(
            "stop's answer: {e}: {}{}",
            text(&stop.stdout),
            text(&stop.stderr)
        )
    });
    assert!(stop.status.success(), "ppc stop: {ack}");
    assert_eq!(ack["accepted"], true, "{ack}");
    let status = coord.wait_ok(START_TIMEOUT);
    assert!(
        status.success(),
        "coordinator ({status}): {}",
        coord.stderr()
    );
    let err = coord.stderr();
    assert!(err.contains("stop requested (ppc stop)"), "{err}");
    assert!(coord.stdout().contains("verdict:"), "the normal summary");
    let summary = run_summary(out);
    assert!(!summary.verdicts.is_empty(), "verdicts written");
    let rec = summary.recording.as_ref().expect("recording stats");
    let c = rec.completeness.as_ref().expect("completeness checked");
    assert!(c.complete(), "recording complete: {c:?}\n{err}");
    for r in &summary.robots {
        let last = r.last_seq.expect("states seen");
        assert!(
            last > 0 && last < ticks,
            "{} stopped early: {last}",
            r.robot
        );
    }
    let file = coordinator::record::read_recording(&out.join("run.mcap")).expect("readable");
    assert!(file.has_summary, "a cleanly finished MCAP file");
    assert!(file.truncated.is_none(), "{:?}", file.truncated);
}

#[test]
fn ppc_reads_status_events_and_messages_and_stops_the_run() {
    let name = "cli1";
    let dir = TempDir::new(name);
    let manifest = mixed_manifest(name, 2, 1, 600.0, "lockstep");
    let (mut coord, out, ep) = start_fleet(&dir, &manifest);
    let status = wait_running(name, &ep, &mut coord);
    let robots: BTreeSet<&str> = status["robots"]
        .as_array()
        .expect("robots")
        .iter()
        .filter_map(|r| r["robot"].as_str())
        .collect();
    assert_eq!(robots, BTreeSet::from(["arm-0", "arm-1", "omni-0"]));
    assert_eq!(status["fleet"], name);
    assert!(status["run_id"].as_u64().is_some_and(|r| r > 0), "{status}");

    // a per-robot key, fleet-relative: decoded states of that robot, ticks increasing
    let limit = Duration::from_secs(60);
    let echo = ppc_env(
        name,
        &ep,
        &["echo", "robot/arm-1/state", "--json", "--count", "5"],
        limit,
    );
    let lines = json_lines(&echo, "echo");
    assert_eq!(lines.len(), 5);
    let seqs: Vec<u64> = lines
        .iter()
        .filter_map(|l| l["msg"]["seq"].as_u64())
        .collect();
    assert_eq!(seqs.len(), 5, "{lines:?}");
    assert!(seqs.windows(2).all(|w| w[0] < w[1]), "{seqs:?}");
    for l in &lines {
        assert_eq!(
            (l["kind"].as_str(), l["robot"].as_str()),
            (Some("State"), Some("arm-1"))
        );
        assert_eq!(l["msg"]["x"].as_array().map(Vec::len), Some(2), "{l}");
    }
    // a full key expression with a wildcard: every robot's commands
    let full = format!("ppc/{name}/robot/*/cmd");
    let cmds = json_lines(
        &ppc_env(
            name,
            &ep,
            &["echo", &full, "--json", "--count", "30"],
            limit,
        ),
        "echo cmds",
    );
    let cmd_robots: BTreeSet<&str> = cmds.iter().filter_map(|l| l["robot"].as_str()).collect();
    assert_eq!(
        cmd_robots,
        BTreeSet::from(["arm-0", "arm-1", "omni-0"]),
        "{cmds:?}"
    );

    // the run's events so far: every line an event of a robot of the fleet
    let events = ppc_env(name, &ep, &["events", "--json"], limit);
    let evs: Vec<EventMsg> = json_lines(&events, "events")
        .into_iter()
        .map(|v| serde_json::from_value(v).expect("an EventMsg"))
        .collect();
    assert!(!evs.is_empty(), "a disturbed arm at its bounds has events");
    for e in &evs {
        let r = e.robot.as_deref().unwrap_or("-");
        assert!(robots.contains(r), "event of {r}: {e:?}");
    }

    // rates: every robot's states, per robot, judged on the last of four 2 s windows (the
    // first may open before ppc's new session reaches the plant, which on a loaded machine
    // can take seconds; by the last, 6 s on, it has)
    let hz = ppc_env(
        name,
        &ep,
        &["hz", "robot/*/state", "--window", "2", "--windows", "4"],
        limit,
    );
    let all = text(&hz.stdout);
    assert_eq!(
        all.matches("average rate").count(),
        4,
        "four windows' reports: {all}{}",
        text(&hz.stderr)
    );
    let report = &all[all.rfind(&format!("ppc/{name}/robot/*/state:")).unwrap()..];
    assert!(report.contains("average rate"), "{report}");
    for r in &robots {
        let line = report
            .lines()
            .find(|l| l.trim_start().starts_with(&format!("{r}:")))
            .unwrap_or_else(|| panic!("{r} in {report}"));
        let rate: f64 = line
            .split_whitespace()
            .nth(1)
            .and_then(|v| v.parse().ok())
            .unwrap_or_else(|| panic!("{line}"));
        assert!(rate > 0.0, "{line}");
    }
    stop_and_check(name, &ep, &mut coord, &out, 600_000);
}

/// tmux's screen of pane `target` on server `sock`.
fn capture(sock: &str, target: &str) -> Vec<String> {
    let out = Command::new("tmux")
        .args(["-L", sock, "capture-pane", "-p", "-t", target])
        .output()
        .expect("tmux capture-pane");
    text(&out.stdout).lines().map(str::to_string).collect()
}

fn tmux(sock: &str, args: &[&str]) {
    let s = Command::new("tmux")
        .args(["-L", sock])
        .args(args)
        .status()
        .expect("tmux");
    assert!(s.success(), "tmux {args:?}");
}

/// Waits until the pane shows a screen `ok` accepts: that screen.
fn wait_screen(sock: &str, target: &str, ok: impl Fn(&[String]) -> bool) -> Vec<String> {
    let start = Instant::now();
    loop {
        let s = capture(sock, target);
        if ok(&s) {
            return s;
        }
        assert!(start.elapsed() < START_TIMEOUT, "tmux screen: {s:#?}");
        std::thread::sleep(Duration::from_millis(200));
    }
}

/// A table row, whole: robot id, t, worst ratio, saturation, misses, events.
fn row_ok(l: &str, ids: &[String]) -> bool {
    let f: Vec<&str> = l.split_whitespace().collect();
    f.len() == 6
        && ids.iter().any(|i| i == f[0])
        && f[1..4].iter().all(|v| v.parse::<f64>().is_ok())
        && f[4..].iter().all(|v| v.parse::<u64>().is_ok())
}

#[test]
fn ppc_top_scrolls_twenty_robots_in_twelve_lines_and_echo_splits_batches() {
    assert!(
        Command::new("tmux").arg("-V").output().is_ok(),
        "tmux is not installed: run tests/clients/setup.sh (it installs it)"
    );
    let name = "cli2";
    let dir = TempDir::new(name);
    let manifest = mixed_manifest(name, 10, 10, 600.0, "lockstep").replacen(
        "[run]\n",
        "[run]\nbatch = true\n",
        1,
    );
    let (mut coord, out, ep) = start_fleet(&dir, &manifest);
    wait_running(name, &ep, &mut coord);
    let mut ids: Vec<String> = (0..10)
        .flat_map(|i| [format!("arm-{i}"), format!("omni-{i}")])
        .collect();
    ids.sort();

    // batches split per robot: each line one robot's state under its own key
    let limit = Duration::from_secs(60);
    let echo = ppc_env(
        name,
        &ep,
        &["echo", "batch/*/state", "--json", "--count", "40"],
        limit,
    );
    let lines = json_lines(&echo, "echo batch");
    let seen: BTreeSet<String> = lines
        .iter()
        .map(|l| {
            let r = l["robot"].as_str().expect("robot").to_string();
            assert_eq!(l["key"], format!("ppc/{name}/robot/{r}/state"), "{l}");
            assert!(
                l["batch"].as_str().is_some_and(|b| b.ends_with("/state")),
                "{l}"
            );
            assert_eq!(l["msg"]["robot"], r.as_str());
            r
        })
        .collect();
    assert_eq!(
        seen,
        ids.iter().cloned().collect(),
        "every robot of the batches"
    );

    // top in a detached tmux session of 12 lines
    let sock = format!("ppc-it-{}", std::process::id());
    let cmd = format!(
        "env PPC_FLEET={name} PPC_CONNECT={ep} {} top --interval 0.3",
        bin("ppc").display()
    );
    tmux(
        &sock,
        &[
            "new-session",
            "-d",
            "-s",
            "top",
            "-x",
            "100",
            "-y",
            "12",
            &cmd,
        ],
    );
    let first = wait_screen(&sock, "top", |s| {
        s.len() == 12 && s[11].starts_with("robots 1-9 of 20")
    });
    assert!(
        first[0].starts_with(&format!("fleet {name}  phase running")),
        "{first:#?}"
    );
    assert!(
        first[1].starts_with("robot") && first[1].contains("worst |e|/rho"),
        "{first:#?}"
    );
    for (k, l) in first[2..11].iter().enumerate() {
        assert!(row_ok(l, &ids), "row {k} whole: {first:#?}");
        assert!(
            l.starts_with(&format!("{} ", ids[k])),
            "in id order: {first:#?}"
        );
    }
    tmux(&sock, &["send-keys", "-t", "top", "NPage"]);
    let paged = wait_screen(&sock, "top", |s| {
        s.len() == 12 && s[11].starts_with("robots 10-18")
    });
    for (k, l) in paged[2..11].iter().enumerate() {
        assert!(
            row_ok(l, &ids) && l.starts_with(&format!("{} ", ids[9 + k])),
            "{paged:#?}"
        );
    }
    tmux(&sock, &["send-keys", "-t", "top", "j"]);
    let down = wait_screen(&sock, "top", |s| {
        s.len() == 12 && s[11].starts_with("robots 11-19")
    });
    assert!(down[10].starts_with(&format!("{} ", ids[18])), "{down:#?}");
    tmux(&sock, &["send-keys", "-t", "top", "q"]);
    let start = Instant::now();
    while Command::new("tmux")
        .args(["-L", &sock, "has-session", "-t", "top"])
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
    {
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "q did not quit top"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    let _ = Command::new("tmux")
        .args(["-L", &sock, "kill-server"])
        .status();
    stop_and_check(name, &ep, &mut coord, &out, 600_000);
}

/// The subcommands `ppc --help` lists (without `help`).
fn subcommands() -> Vec<String> {
    let out = Command::new(bin("ppc"))
        .arg("--help")
        .output()
        .expect("ppc --help");
    let help = text(&out.stdout);
    help.lines()
        .skip_while(|l| !l.starts_with("Commands:"))
        .skip(1)
        .take_while(|l| l.starts_with("  "))
        .filter_map(|l| l.split_whitespace().next())
        .filter(|c| *c != "help")
        .map(str::to_string)
        .collect()
}

#[test]
fn completions_and_the_man_page_name_every_subcommand() {
    let cmds = subcommands();
    for want in [
        "status",
        "top",
        "events",
        "echo",
        "hz",
        "stop",
        "completions",
        "man",
    ] {
        assert!(cmds.iter().any(|c| c == want), "{want} in {cmds:?}");
    }
    let run = |args: &[&str]| {
        let out = Command::new(bin("ppc")).args(args).output().expect("ppc");
        assert!(out.status.success(), "ppc {args:?}: {}", text(&out.stderr));
        text(&out.stdout)
    };
    for shell in ["bash", "zsh", "fish", "elvish", "powershell"] {
        let script = run(&["completions", shell]);
        for c in &cmds {
            assert!(script.contains(c.as_str()), "{shell} completion names {c}");
        }
    }
    let bash = run(&["completions", "bash"]);
    assert!(
        bash.contains("complete -F") && bash.contains("--fleet"),
        "a bash script"
    );
    let man = run(&["man"]);
    assert!(man.contains(".TH ppc 1"), "a roff page: {man}");
    for c in &cmds {
        assert!(man.contains(&format!("ppc\\-{c}(1)")), "man names {c}");
        let page = run(&["man", c]);
        assert!(
            page.contains(&format!(".TH ppc-{c} 1")),
            "ppc-{c}(1): {page}"
        );
    }
    let stop = run(&["man", "stop"]);
    assert!(stop.contains("operator"), "ppc-stop(1) says who may stop");
    assert!(
        man.contains("PPC_FLEET") && man.contains("PPC_CONNECT"),
        "the environment"
    );
}
