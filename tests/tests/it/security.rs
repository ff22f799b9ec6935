//! Issue 8: the shipped mutual-TLS + access-control configuration (`deploy/security/`),
//! with a CA and certificates from `make-certs.sh`, a router, and the fleet's nodes as its
//! clients: the authorised controller commands its robot; a session without a certificate
//! cannot connect; a session with a monitor certificate may watch but its commands never
//! reach the plant, even at 1 200 forged commands/s. Lockstep, over QUIC links (mutual TLS
//! 1.3 inside QUIC: zenoh's `tls/` link is unsound, see `node_runtime::zenoh_args`).

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;

use node_runtime::ZenohCodec;
use protocol::{CmdMsg, StateMsg, WireMessage};
use zenoh::Wait;

use crate::harness::*;

pub(crate) fn deploy_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/security")
}

/// The shipped config of `role`, its certificate paths pointed at `certs`.
pub(crate) fn config_for(role: &str, certs: &Path, dir: &TempDir) -> PathBuf {
    let text = std::fs::read_to_string(deploy_dir().join(format!("{role}.json5")))
        .unwrap_or_else(|e| panic!("deploy/security/{role}.json5: {e}"));
    dir.write(
        &format!("{role}.json5"),
        &text.replace("/etc/ppc/certs", &certs.display().to_string()),
    )
}

/// A test-side session from a config file, connecting to `endpoint`.
pub(crate) fn session_from(config: &Path, endpoint: &str) -> zenoh::Result<zenoh::Session> {
    let mut c = zenoh::Config::from_file(config)?;
    c.insert_json5("connect/endpoints", &format!("[\"{endpoint}\"]"))?;
    zenoh::open(c).wait()
}

#[test]
fn tls_and_acl_let_the_controller_command_and_keep_others_out() {
    if std::process::Command::new("openssl")
        .arg("version")
        .output()
        .is_err()
    {
        eprintln!("SKIPPED TLS test: openssl (for make-certs.sh) is not installed");
        return;
    }
    let name = "secure1";
    let dir = TempDir::new(name);
    let certs = dir.path().join("certs");
    let made = std::process::Command::new(deploy_dir().join("make-certs.sh"))
        .arg(&certs)
        .output()
        .expect("make-certs.sh runs");
    assert!(
        made.status.success(),
        "make-certs.sh: {}",
        String::from_utf8_lossy(&made.stderr)
    );
    // lockstep: the trajectory and the counts do not depend on the machine's load
    let manifest = mixed_manifest(name, 1, 1, 2.0, "lockstep").replace("dt = 0.001", "dt = 0.005");
    let path = dir.write("fleet.toml", &manifest);
    let pr = free_port();
    let router_ep = format!("quic/localhost:{pr}");
    let _router = Proc::start(
        dir.path(),
        "router",
        "zenoh-router",
        &[
            "-c".into(),
            config_for("router", &certs, &dir).display().to_string(),
            "-l".into(),
            format!("quic/127.0.0.1:{pr}"),
        ],
    );
    let client = |role: &str| {
        vec![
            "-c".to_string(),
            config_for(role, &certs, &dir).display().to_string(),
            "-e".into(),
            router_ep.clone(),
        ]
    };
    // nodes start before the router is up: give them retries
    let retry = |mut v: Vec<String>| {
        v.extend([
            "--cfg".to_string(),
            "connect/timeout_ms:{client: 60000}".into(),
            "--cfg".into(),
            "connect/retry:{period_init_ms: 100, period_max_ms: 500}".into(),
        ]);
        v
    };
    let node = |role: &str| node_args(name, retry(client(role)));
    let mut plant = Proc::start(dir.path(), "plant", "plant-sim", &node("plant"));
    let mut ctl = Proc::start(dir.path(), "controller", "controller", &node("controller"));

    // no certificate: the router refuses the TLS handshake, the client cannot open
    let no_cert = dir.write(
        "no-cert.json5",
        &format!(
            "{{ mode: \"client\", scouting: {{ multicast: {{ enabled: false }} }}, \
             transport: {{ link: {{ tls: {{ root_ca_certificate: \"{}\" }} }} }} }}",
            certs.join("ca.pem").display()
        ),
    );

    // a monitor: may watch, and tries to command the arm all run long (its session retried
    // until the router listens, which on a loaded machine can take seconds)
    let monitor_cfg = config_for("monitor", &certs, &dir);
    let monitor = open_retrying("a monitor certificate connects", || {
        session_from(&monitor_cfg, &router_ep)
    });
    // only now that a certified session got in is the router known to be up, so a refusal
    // is the handshake's and not a router that is not listening yet
    assert!(
        session_from(&no_cert, &router_ep).is_err(),
        "a session without a certificate connected"
    );
    let seen = Arc::new(AtomicU64::new(0));
    let run_id = Arc::new(AtomicU64::new(0));
    let (s2, r2) = (seen.clone(), run_id.clone());
    let _watch = monitor
        .declare_subscriber(format!("ppc/{name}/robot/*/state"))
        .callback(move |s| {
            if let Ok(m) = StateMsg::decode(s.encoding(), &s.payload().to_bytes()) {
                s2.fetch_add(1, Ordering::Relaxed);
                r2.store(m.run_id, Ordering::Relaxed);
            }
        })
        .wait()
        .expect("a monitor may subscribe");
    let stop = Arc::new(AtomicBool::new(false));
    let (st, run) = (stop.clone(), run_id.clone());
    let forger = std::thread::spawn(move || {
        let mut sent = 0u64;
        while !st.load(Ordering::SeqCst) {
            for seq in [0u64, 1, 2, 100, 200, 300] {
                let c = CmdMsg {
                    robot: "arm-0".into(),
                    // the live run's id, once seen: a command the plant would apply
                    run_id: run.load(Ordering::Relaxed),
                    seq,
                    t: seq as f64 * 5e-3,
                    u: vec![10.0, -10.0],
                };
                if monitor
                    .put(format!("ppc/{name}/robot/arm-0/cmd"), c.encode())
                    .encoding(CmdMsg::encoding())
                    .wait()
                    .is_ok()
                {
                    sent += 1;
                }
            }
            // 1 200 forged commands/s (over tls/ links this rate stalled or crashed the
            // fleet: docs/reliability-security.md)
            std::thread::sleep(Duration::from_millis(5));
        }
        sent
    });

    let out = dir.path().join("out");
    let mut coord = Proc::start(
        dir.path(),
        "coordinator",
        "coordinator",
        &coordinator_args(&path, &out, retry(client("coordinator"))),
    );
    let status = coord.wait_ok(START_TIMEOUT);
    stop.store(true, Ordering::SeqCst);
    let forged = forger.join().expect("forger thread");
    assert!(status.success(), "coordinator: {}", coord.stderr());
    for p in [&mut plant, &mut ctl] {
        let s = p.wait_ok(Duration::from_secs(60));
        assert!(s.success(), "{} ({s}): {}", p.name, p.stderr());
    }
    assert!(forged > 100, "the monitor put {forged} commands");
    assert!(
        seen.load(Ordering::Relaxed) > 100,
        "the monitor watched the states"
    );

    // the authorised controller commanded the robots through the router to the end, and no
    // forged command was ever applied: the arm's applied input is never the forged one
    let summary = run_summary(&out);
    for r in &summary.robots {
        let id = &r.robot;
        assert_eq!(r.last_seq, Some(400), "{id} reached the end");
        assert!(r.cmds_seen > 200, "{id}: commanded: {r:?}");
    }
    let rec = coordinator::record::read_recording(&out.join("run.mcap")).unwrap();
    let applied: Vec<Vec<f64>> = rec
        .messages
        .iter()
        .filter(|m| m.topic == format!("ppc/{name}/robot/arm-0/state"))
        .filter_map(|m| serde_json::from_slice::<StateMsg>(&m.data).ok())
        .map(|s| s.u_applied)
        .collect();
    assert!(applied.len() > 200, "{} arm states recorded", applied.len());
    assert!(
        applied.iter().all(|u| u.as_slice() != [10.0, -10.0]),
        "a forged command was applied"
    );
    // and nobody received a monitor's command: the coordinator, which records every
    // command it receives, has none of them
    let forged_recorded = rec
        .messages
        .iter()
        .filter(|m| m.topic.ends_with("/cmd"))
        .filter_map(|m| serde_json::from_slice::<CmdMsg>(&m.data).ok())
        .filter(|c| c.u == [10.0, -10.0])
        .count();
    assert_eq!(forged_recorded, 0, "forged commands got through the router");
}

/// Issue 16: under the shipped access control, `ppc stop` from a monitor's certificate is
/// refused (no answer; the run goes on, and the same monitor still reads the status), and
/// from the new operator role's it ends the run cleanly.
#[test]
fn a_monitor_may_not_stop_the_run_and_an_operator_may() {
    if std::process::Command::new("openssl")
        .arg("version")
        .output()
        .is_err()
    {
        eprintln!("SKIPPED TLS test: openssl (for make-certs.sh) is not installed");
        return;
    }
    let name = "secure2";
    let dir = TempDir::new(name);
    let certs = dir.path().join("certs");
    let made = std::process::Command::new(deploy_dir().join("make-certs.sh"))
        .arg(&certs)
        .output()
        .expect("make-certs.sh runs");
    assert!(
        made.status.success(),
        "{}",
        String::from_utf8_lossy(&made.stderr)
    );
    assert!(
        certs.join("operator.pem").exists(),
        "an operator certificate"
    );
    let manifest =
        mixed_manifest(name, 1, 0, 600.0, "lockstep").replace("dt = 0.001", "dt = 0.005");
    let path = dir.write("fleet.toml", &manifest);
    let pr = free_port();
    let router_ep = format!("quic/localhost:{pr}");
    let _router = Proc::start(
        dir.path(),
        "router",
        "zenoh-router",
        &[
            "-c".into(),
            config_for("router", &certs, &dir).display().to_string(),
            "-l".into(),
            format!("quic/127.0.0.1:{pr}"),
        ],
    );
    let client = |role: &str| {
        vec![
            "-c".to_string(),
            config_for(role, &certs, &dir).display().to_string(),
            "-e".into(),
            router_ep.clone(),
            "--cfg".into(),
            "connect/timeout_ms:{client: 60000}".into(),
            "--cfg".into(),
            "connect/retry:{period_init_ms: 100, period_max_ms: 500}".into(),
        ]
    };
    let _plant = Proc::start(
        dir.path(),
        "plant",
        "plant-sim",
        &node_args(name, client("plant")),
    );
    let _ctl = Proc::start(
        dir.path(),
        "controller",
        "controller",
        &node_args(name, client("controller")),
    );
    let out = dir.path().join("out");
    let mut coord = Proc::start(
        dir.path(),
        "coordinator",
        "coordinator",
        &coordinator_args(&path, &out, client("coordinator")),
    );
    let ppc = |role: &str, args: &[&str]| {
        let mut a: Vec<String> = client(role);
        a.extend(["--fleet".to_string(), name.into()]);
        a.extend(args.iter().map(|s| s.to_string()));
        let out = std::process::Command::new(bin("ppc"))
            .args(&a)
            .env("RUST_LOG", "error")
            .stdin(std::process::Stdio::null())
            .output()
            .expect("ppc runs");
        (
            out.status.success(),
            String::from_utf8_lossy(&out.stdout).into_owned(),
        )
    };
    // the monitor reads the status once the run is under way
    let start = std::time::Instant::now();
    loop {
        let (ok, s) = ppc("monitor", &["status", "--json", "--timeout", "3"]);
        let running = ok
            && serde_json::from_str::<serde_json::Value>(&s).is_ok_and(|v| v["phase"] == "running");
        if running {
            break;
        }
        assert!(
            start.elapsed() < START_TIMEOUT,
            "no running status: {}",
            coord.stderr()
        );
        std::thread::sleep(Duration::from_millis(300));
    }
    let (ok, ack) = ppc("monitor", &["stop", "--timeout", "4"]);
    assert!(
        !ok && ack.is_empty(),
        "a monitor's stop was answered: {ack}"
    );
    assert!(
        coord.wait_timeout(Duration::from_secs(2)).is_none(),
        "the run went on after the monitor's stop: {}",
        coord.stderr()
    );
    // the same monitor still reads the status, and it is running: retried while unanswered
    // (a loaded machine can delay an answer past one query's timeout), but any answer must
    // say running (a stopped run never goes back to running)
    let start = std::time::Instant::now();
    loop {
        let (ok, s) = ppc("monitor", &["status", "--json", "--timeout", "3"]);
        if ok {
            assert!(s.contains("\"phase\":\"running\""), "{s}");
            break;
        }
        assert!(
            start.elapsed() < START_TIMEOUT,
            "the monitor's status went unanswered: {}",
            coord.stderr()
        );
        std::thread::sleep(Duration::from_millis(300));
    }

    let (ok, ack) = ppc("operator", &["stop", "--timeout", "20"]);
    assert!(
        ok && ack.contains("\"accepted\":true"),
        "operator's stop: {ack}"
    );
    let status = coord.wait_ok(START_TIMEOUT);
    assert!(
        status.success(),
        "coordinator ({status}): {}",
        coord.stderr()
    );
    assert!(coord.stderr().contains("stop requested (ppc stop)"));
    let summary = run_summary(&out);
    let last = summary.robots[0].last_seq.expect("states seen");
    assert!(last > 0 && last < 120_000, "stopped early at tick {last}");
}

/// Issue 17: under the shipped access control a streamed reference (the Python `Fleet`
/// client's `stream_reference`, a teleoperator) needs the operator role: an operator's
/// samples reach a controller, a monitor's are dropped at the router.
#[test]
fn an_operator_may_stream_a_reference_and_a_monitor_may_not() {
    use protocol::RefSampleMsg;
    use std::sync::Mutex;
    if std::process::Command::new("openssl")
        .arg("version")
        .output()
        .is_err()
    {
        eprintln!("SKIPPED TLS test: openssl (for make-certs.sh) is not installed");
        return;
    }
    let dir = TempDir::new("secure3");
    let certs = dir.path().join("certs");
    let made = std::process::Command::new(deploy_dir().join("make-certs.sh"))
        .arg(&certs)
        .output()
        .expect("make-certs.sh runs");
    assert!(
        made.status.success(),
        "{}",
        String::from_utf8_lossy(&made.stderr)
    );
    let pr = free_port();
    let router_ep = format!("quic/localhost:{pr}");
    let _router = Proc::start(
        dir.path(),
        "router",
        "zenoh-router",
        &[
            "-c".into(),
            config_for("router", &certs, &dir).display().to_string(),
            "-l".into(),
            format!("quic/127.0.0.1:{pr}"),
        ],
    );
    let open = |role: &str| {
        let config = config_for(role, &certs, &dir);
        open_retrying(&format!("{role} session"), || {
            session_from(&config, &router_ep)
        })
    };
    let controller = open("controller");
    let got: Arc<Mutex<Vec<RefSampleMsg>>> = Arc::default();
    let g = got.clone();
    let _sub = controller
        .declare_subscriber("ppc/secure3/ref/teleop")
        .callback(move |s| {
            if let Ok(m) = RefSampleMsg::decode(s.encoding(), &s.payload().to_bytes()) {
                g.lock().unwrap_or_else(|e| e.into_inner()).push(m);
            }
        })
        .wait()
        .expect("controller subscribes");
    let sample = |x: f64, seq: u64| RefSampleMsg {
        name: "teleop".into(),
        seq,
        t: 0.0,
        x: vec![x, 0.0, 0.0],
        v: vec![0.0; 3],
    };
    let put = |s: &zenoh::Session, m: RefSampleMsg| {
        s.put("ppc/secure3/ref/teleop", m.encode())
            .encoding(RefSampleMsg::encoding())
            .wait()
            .expect("put")
    };
    let (operator, monitor) = (open("operator"), open("monitor"));
    let from = |x: f64| {
        got.lock()
            .unwrap_or_else(|e| e.into_inner())
            .iter()
            .filter(|m| m.x[0] == x)
            .count()
    };
    // the operator's samples arrive once the subscription has reached the router
    let start = std::time::Instant::now();
    let mut seq = 0;
    while from(1.0) == 0 {
        assert!(
            start.elapsed() < START_TIMEOUT,
            "no operator sample reached the controller"
        );
        put(&operator, sample(1.0, seq));
        seq += 1;
        std::thread::sleep(Duration::from_millis(50));
    }
    for k in 0..50 {
        put(&monitor, sample(2.0, k));
    }
    // a marker from the operator after the monitor's samples: once it is in, they had time
    put(&operator, sample(3.0, seq));
    let start = std::time::Instant::now();
    while from(3.0) == 0 {
        assert!(
            start.elapsed() < START_TIMEOUT,
            "the operator's marker never arrived"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(500));
    assert_eq!(
        from(2.0),
        0,
        "a monitor's reference samples reached the controller"
    );
}
