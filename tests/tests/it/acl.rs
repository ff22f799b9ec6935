//! Issue 19, part 1: the least-privilege access control that `coordinator plan --acl-out`
//! generates from a manifest's `[deploy]` (`coordinator::acl`), with real certificates from
//! `make-certs.sh` (one per node: CN `plant.<host>.<fleet>`, `controller.<host>.<fleet>`,
//! `coordinator.<fleet>`), a real router and the plan's own node command lines.
//!
//! The fleet: two arms, `arm-0` with plant and controller on `host-a`, `arm-1` on `host-b`
//! (both hosts are this machine: the nodes all connect to host-a's router; host-b's router of
//! the plan is not started), lockstep. While it runs, a session holding plant A's certificate
//! puts well-formed states of `arm-1` (B's robot) and a session holding controller A's
//! certificate puts well-formed commands for `arm-1` with the live run's id and the ticks the
//! plant waits for (u = (10, −10)); each also puts a probe on its own robot's key. A monitor
//! session subscribed to every robot's state and command keys sees what the router lets
//! through: the probes (their own keys work), none of the forgeries. Plant A's certificate
//! also puts B's forged state inside a tap message on its own tap key (which the router
//! allows, and cannot look into): the coordinator's `TapScope` drops it, so the recording
//! of `arm-1` holds only real states.
//!
//! Each check can fail: under the shipped role-based ACL (`deploy/security/router.json5`,
//! CN = `plant`/`controller`), where any plant may put any robot's state and any controller
//! any robot's command, the same forger's states and commands do reach the monitor
//! (`shipped_role_acl_lets_any_plant_and_controller_touch_any_robot`); and granting plant
//! nodes `robot/*/state` / `batch/*/state` or controllers `robot/*/cmd` /
//! `batch/*/cmd/<node>` in the generated rules fails these tests (tried by hand, see
//! docs/reliability-security.md). The batch variant forges on plant B's node keys.

use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use coordinator::fleet::Fleet;
use coordinator::plan::{plan, PlanOptions};
use node_runtime::ZenohCodec;
use protocol::{CmdBatchMsg, CmdMsg, StateBatchMsg, StateMsg, TapItem, TapMsg, WireMessage};
use zenoh::Wait;

use crate::harness::*;
use crate::security::{config_for, deploy_dir, session_from};

/// The forged messages' time stamp: how the monitor and the recording tell them apart.
const FORGED_T: f64 = 4242.0;
/// What each forger puts on its own robot's key.
const PROBE: &[u8] = b"own-key probe";

/// What the monitor saw.
#[derive(Default)]
struct Seen {
    forged_states: AtomicU64,
    forged_cmds: AtomicU64,
    own_states: AtomicU64,
    own_cmds: AtomicU64,
    run_id: AtomicU64,
    last_seq_b: AtomicU64,
}

fn openssl_missing() -> bool {
    let missing = std::process::Command::new("openssl")
        .arg("version")
        .output()
        .is_err();
    if missing {
        eprintln!("SKIPPED ACL test: openssl (for make-certs.sh) is not installed");
    }
    missing
}

/// `make-certs.sh certs EXTRA...`.
fn make_certs(certs: &Path, extra: &[String]) {
    let made = std::process::Command::new(deploy_dir().join("make-certs.sh"))
        .arg(certs)
        .args(extra)
        .output()
        .expect("make-certs.sh runs");
    assert!(
        made.status.success(),
        "make-certs.sh: {}",
        String::from_utf8_lossy(&made.stderr)
    );
}

/// A session from `config` (to `endpoint`), retried until the router is up.
fn open(config: &Path, endpoint: &str) -> zenoh::Session {
    let start = Instant::now();
    loop {
        match session_from(config, endpoint) {
            Ok(s) => return s,
            Err(e) if start.elapsed() > START_TIMEOUT => panic!("{}: {e}", config.display()),
            Err(_) => std::thread::sleep(Duration::from_millis(200)),
        }
    }
}

/// The keys the forgers use and the monitor watches, per robot or batched.
#[derive(Clone)]
struct Layout {
    fleet: String,
    batch: bool,
}

impl Layout {
    fn key(&self, rest: &str) -> String {
        format!("ppc/{}/{rest}", self.fleet)
    }
    /// (B's state key, A's own state key, B's command key, A's own command key): per robot
    /// `robot/arm-1/…` and `robot/arm-0/…`; batched, plant B's node keys and plant A's.
    fn keys(&self) -> [String; 4] {
        let k = |r: &str| self.key(r);
        match self.batch {
            false => [
                "robot/arm-1/state",
                "robot/arm-0/state",
                "robot/arm-1/cmd",
                "robot/arm-0/cmd",
            ]
            .map(k),
            true => [
                "batch/plant-host-b/state",
                "batch/plant-host-a/state",
                "batch/plant-host-b/cmd/controller-host-a",
                "batch/plant-host-a/cmd/controller-host-a",
            ]
            .map(k),
        }
    }
    /// What the monitor subscribes to: every state and every command key.
    fn watched(&self) -> [String; 2] {
        match self.batch {
            false => ["robot/*/state", "robot/*/cmd"].map(|r| self.key(r)),
            true => ["batch/*/state", "batch/*/cmd/*"].map(|r| self.key(r)),
        }
    }
    /// The states in a payload of a state key.
    fn states(&self, m: &zenoh::sample::Sample) -> Vec<StateMsg> {
        let bytes = m.payload().to_bytes();
        match self.batch {
            false => StateMsg::decode(m.encoding(), &bytes).into_iter().collect(),
            true => StateBatchMsg::decode(m.encoding(), &bytes)
                .map(|b| b.states)
                .unwrap_or_default(),
        }
    }
    /// The commands in a payload of a command key.
    fn cmds(&self, m: &zenoh::sample::Sample) -> Vec<CmdMsg> {
        let bytes = m.payload().to_bytes();
        match self.batch {
            false => CmdMsg::decode(m.encoding(), &bytes).into_iter().collect(),
            true => CmdBatchMsg::decode(m.encoding(), &bytes)
                .map(|b| b.cmds)
                .unwrap_or_default(),
        }
    }
    /// A state message for its key.
    fn put_state(&self, s: &zenoh::Session, key: &str, m: StateMsg) -> zenoh::Result<()> {
        match self.batch {
            false => s.put(key, m.encode()).encoding(StateMsg::encoding()).wait(),
            true => {
                let b = StateBatchMsg {
                    node: "plant-host-b".into(),
                    states: vec![m],
                };
                s.put(key, b.encode())
                    .encoding(StateBatchMsg::encoding())
                    .wait()
            }
        }
    }
    /// A command message for its key.
    fn put_cmd(&self, s: &zenoh::Session, key: &str, m: CmdMsg) -> zenoh::Result<()> {
        match self.batch {
            false => s.put(key, m.encode()).encoding(CmdMsg::encoding()).wait(),
            true => {
                let b = CmdBatchMsg {
                    node: "controller-host-a".into(),
                    cmds: vec![m],
                };
                s.put(key, b.encode())
                    .encoding(CmdBatchMsg::encoding())
                    .wait()
            }
        }
    }
}

/// The monitor's subscribers on every state and command key of the layout.
fn watch(
    monitor: &zenoh::Session,
    l: &Layout,
    seen: &Arc<Seen>,
) -> [zenoh::pubsub::Subscriber<()>; 2] {
    let [states_key, cmds_key] = l.watched();
    let (s, l2) = (seen.clone(), l.clone());
    let states = monitor
        .declare_subscriber(states_key)
        .callback(move |m| {
            if m.payload().to_bytes().as_ref() == PROBE {
                s.own_states.fetch_add(1, Ordering::Relaxed);
            }
            for st in l2.states(&m) {
                if st.t == FORGED_T {
                    s.forged_states.fetch_add(1, Ordering::Relaxed);
                } else {
                    s.run_id.store(st.run_id, Ordering::Relaxed);
                    if st.robot == "arm-1" {
                        s.last_seq_b.store(st.seq, Ordering::Relaxed);
                    }
                }
            }
        })
        .wait()
        .expect("a monitor may subscribe to states");
    let (s, l2) = (seen.clone(), l.clone());
    let cmds = monitor
        .declare_subscriber(cmds_key)
        .callback(move |m| {
            if m.payload().to_bytes().as_ref() == PROBE {
                s.own_cmds.fetch_add(1, Ordering::Relaxed);
            }
            let forged = l2.cmds(&m).iter().filter(|c| c.t == FORGED_T).count();
            s.forged_cmds.fetch_add(forged as u64, Ordering::Relaxed);
        })
        .wait()
        .expect("a monitor may subscribe to commands");
    [states, cmds]
}

/// Every 5 ms until `stop`: `plant` puts a forged state of `arm-1` on B's state key, the same
/// inside its own tap, and a probe on its own state key; `ctl` a forged command for `arm-1`
/// (the live run's id, the ticks its plant waits for) on B's command key and a probe on its
/// own. Returns the forgeries put on B's keys.
fn forge(
    plant: zenoh::Session,
    ctl: zenoh::Session,
    l: Layout,
    seen: Arc<Seen>,
    stop: Arc<AtomicBool>,
) -> std::thread::JoinHandle<u64> {
    std::thread::spawn(move || {
        let [b_state, a_state, b_cmd, a_cmd] = l.keys();
        let mut sent = 0u64;
        while !stop.load(Ordering::SeqCst) {
            let (run_id, seq) = (
                seen.run_id.load(Ordering::Relaxed),
                seen.last_seq_b.load(Ordering::Relaxed),
            );
            let state = forged_state(run_id, seq + 1);
            let cmd = CmdMsg {
                robot: "arm-1".into(),
                run_id,
                seq,
                t: FORGED_T,
                u: vec![10.0, -10.0],
            };
            let puts = [
                l.put_state(&plant, &b_state, state.clone()),
                l.put_cmd(&ctl, &b_cmd, cmd),
            ];
            sent += puts.iter().filter(|r| r.is_ok()).count() as u64;
            // inside its own tap (a key the router lets it put): B's state, for the recorder
            let tap = TapMsg {
                node: "plant-host-a".into(),
                items: vec![TapItem {
                    key: l.key("robot/arm-1/state"),
                    encoding: StateMsg::encoding().to_string(),
                    bytes: state.encode(),
                }],
            };
            let _ = plant
                .put(l.key("tap/plant-host-a"), tap.encode())
                .encoding(TapMsg::encoding())
                .wait();
            let _ = plant.put(&a_state, PROBE).wait();
            let _ = ctl.put(&a_cmd, PROBE).wait();
            std::thread::sleep(Duration::from_millis(5));
        }
        sent
    })
}

/// A well-formed state of `arm-1` far off its reference, with the forged time stamp.
fn forged_state(run_id: u64, seq: u64) -> StateMsg {
    StateMsg {
        robot: "arm-1".into(),
        run_id,
        seq,
        t: FORGED_T,
        x: vec![3.0, -3.0],
        v: vec![0.0, 0.0],
        d: vec![0.0, 0.0],
        u_applied: vec![0.0, 0.0],
        deadline_misses: 0,
        clamps: 0,
        rtt_ns: 0,
        late_rtt_ns: 0,
        tick_late_ns: 0,
    }
}

/// Two arms, `arm-0` on host-a and `arm-1` on host-b, lockstep, routers on `port`, batched
/// or not.
fn manifest(name: &str, port: u16, batch: bool) -> String {
    let mut m = mixed_manifest(name, 2, 0, 2.0, "lockstep")
        .replace("dt = 0.001", &format!("dt = 0.005\nbatch = {batch}"));
    for (id, host) in [("arm-0", "host-a"), ("arm-1", "host-b")] {
        m = m.replace(
            &format!("id = \"{id}\"\n"),
            &format!("id = \"{id}\"\nplant_host = \"{host}\"\ncontroller_host = \"{host}\"\n"),
        );
    }
    m + &format!(
        "\n[deploy]\ncoordinator_host = \"host-a\"\nrouter_port = {port}\n\
         [deploy.hosts]\nhost-a = \"127.0.0.1\"\nhost-b = \"127.0.0.1\"\n"
    )
}

/// `coordinator plan MANIFEST --tls-dir ACL --acl-out ACL --cert-dir CERTS`: its stderr.
fn plan_acl(manifest: &Path, acl: &Path, certs: &Path) -> String {
    let out = std::process::Command::new(bin("coordinator"))
        .arg("plan")
        .arg(manifest)
        .arg("--tls-dir")
        .arg(acl)
        .arg("--acl-out")
        .arg(acl)
        .arg("--cert-dir")
        .arg(certs)
        .output()
        .expect("coordinator plan runs");
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "coordinator plan --acl-out: {err}");
    err
}

/// The plan's processes of every host (host-a's router only), each with connect retries.
fn start_plan(dir: &TempDir, fleet: &Fleet, o: &PlanOptions) -> (Vec<Proc>, Proc) {
    let hosts = plan(fleet, o).expect("a plan");
    let retry = [
        "--cfg".to_string(),
        "connect/retry:{period_init_ms: 100, period_max_ms: 500}".into(),
    ];
    let (mut nodes, mut coord) = (Vec::new(), None);
    for (host, procs) in &hosts {
        for p in procs {
            let name = format!("{}-{host}", p.role);
            let mut args = p.argv[1..].to_vec();
            match p.role {
                "router" if host != "host-a" => continue,
                "router" => {}
                _ => args.extend(retry.clone()),
            }
            let started = Proc::start(dir.path(), &name, &p.argv[0], &args);
            match p.role {
                "coordinator" => coord = Some(started),
                _ => nodes.push(started),
            }
        }
    }
    (nodes, coord.expect("the plan starts a coordinator"))
}

#[test]
fn generated_acl_keeps_each_node_to_its_own_robots_while_the_fleet_completes() {
    generated_acl_run("acl1", false);
}

/// The same in batch mode: the rules name node keys (`batch/plant-host-b/state`,
/// `batch/plant-host-b/cmd/controller-host-a`), and plant A's and controller A's
/// certificates cannot put on B's node's batch keys either.
#[test]
fn generated_acl_keeps_each_node_to_its_own_batch_keys_while_the_fleet_completes() {
    generated_acl_run("acl3", true);
}

/// A fleet from the plan under the generated ACL, the forgers all run long (see the module
/// doc), and the checks.
fn generated_acl_run(name: &str, batch: bool) {
    if openssl_missing() {
        return;
    }
    let dir = TempDir::new(name);
    let (certs, acl, out) = (
        dir.path().join("certs"),
        dir.path().join("acl"),
        dir.path().join("out"),
    );
    let port = free_port();
    let path = dir.write("fleet.toml", &manifest(name, port, batch));
    let fleet = Fleet::load_file(&path).unwrap_or_else(|e| panic!("{e}"));
    let cns = coordinator::acl::common_names(&fleet).expect("common names");
    assert_eq!(
        cns,
        [
            "coordinator",
            "plant.host-a",
            "controller.host-a",
            "plant.host-b",
            "controller.host-b"
        ]
        .map(|c| match c {
            "coordinator" => format!("coordinator.{name}"),
            _ => format!("{c}.{name}"),
        })
    );
    let said = plan_acl(&path, &acl, &certs);
    assert!(
        said.contains(&format!(
            "make-certs.sh {} {}",
            certs.display(),
            cns.join(" ")
        )),
        "{said}"
    );
    make_certs(&certs, &cns);
    let o = PlanOptions {
        manifest_path: path.display().to_string(),
        out: out.display().to_string(),
        one_shot: true,
        tls_dir: Some(acl.display().to_string()),
        per_node: true,
    };
    let (mut nodes, mut coord) = start_plan(&dir, &fleet, &o);

    let ep = format!("quic/localhost:{port}");
    let seen = Arc::new(Seen::default());
    let monitor = open(&config_for("monitor", &certs, &dir), &ep);
    let layout = Layout {
        fleet: name.into(),
        batch,
    };
    let _subs = watch(&monitor, &layout, &seen);
    let plant_a = open(&acl.join(format!("plant.host-a.{name}.json5")), &ep);
    let ctl_a = open(&acl.join(format!("controller.host-a.{name}.json5")), &ep);
    let stop = Arc::new(AtomicBool::new(false));
    let forger = forge(plant_a, ctl_a, layout, seen.clone(), stop.clone());

    let status = coord.wait_ok(START_TIMEOUT);
    stop.store(true, Ordering::SeqCst);
    let forged = forger.join().expect("forger thread");
    assert!(status.success(), "coordinator: {}", coord.stderr());
    for p in nodes.iter_mut().filter(|p| !p.name.starts_with("router")) {
        let s = p.wait_ok(Duration::from_secs(60));
        assert!(s.success(), "{} ({s}): {}", p.name, p.stderr());
    }

    assert_fleet_completed_untouched(name, &out, &seen, forged);
}

/// After the run: every robot tracked to the end inside its funnels, the forgers' own keys
/// went through, none of their forgeries reached anyone or the recording.
fn assert_fleet_completed_untouched(name: &str, out: &Path, seen: &Seen, forged: u64) {
    // the fleet completed under the generated ACL: every state, every command, every funnel
    let summary = run_summary(out);
    assert_eq!(summary.robots.len(), 2);
    for r in &summary.robots {
        let id = &r.robot;
        assert_eq!(r.last_seq, Some(400), "{id} reached the end");
        assert_eq!(r.cmds_seen, 401, "{id}: every command seen");
        assert!(r.worst_ex_ratio < 1.0, "{id}: |e_x| < rho_x: {r:?}");
        assert_eq!(r.ticks_outside_x, 0, "{id}");
    }
    // the forgers put all run long and their own keys went through the router ...
    let own = |a: &AtomicU64| a.load(Ordering::Relaxed);
    assert!(forged > 100, "{forged} forgeries put");
    assert_eq!(
        own(&seen.run_id),
        summary.run_id,
        "the forgeries carried the live run's id"
    );
    assert!(
        own(&seen.last_seq_b) > 300,
        "and the ticks arm-1's plant waited for"
    );
    assert!(
        own(&seen.own_states) > 50,
        "plant A's own state key: {}",
        own(&seen.own_states)
    );
    assert!(
        own(&seen.own_cmds) > 50,
        "controller A's own command key: {}",
        own(&seen.own_cmds)
    );
    // ... but no forged state of B's robot and no forged command for it went anywhere
    assert_eq!(
        own(&seen.forged_states),
        0,
        "plant A's certificate put B's states"
    );
    assert_eq!(
        own(&seen.forged_cmds),
        0,
        "controller A's certificate commanded B's robot"
    );
    let rec = coordinator::record::read_recording(&out.join("run.mcap")).expect("the recording");
    let b_states: Vec<StateMsg> = rec
        .messages
        .iter()
        .filter(|m| m.topic == format!("ppc/{name}/robot/arm-1/state"))
        .filter_map(|m| serde_json::from_slice::<StateMsg>(&m.data).ok())
        .collect();
    // each tick once, a lockstep re-send not again (issue 30)
    let ticks: std::collections::BTreeSet<u64> = b_states.iter().map(|s| s.seq).collect();
    assert_eq!(ticks.len(), 401, "every tick of arm-1 recorded");
    assert_eq!(b_states.len(), 401, "and each once");
    assert_eq!(ticks.last(), Some(&400), "and no other tick");
    assert!(
        b_states
            .iter()
            .all(|s| s.t != FORGED_T && s.u_applied != [10.0, -10.0]),
        "a forged state was recorded or a forged command applied to arm-1"
    );
}

/// The checks above can fail: under the shipped role ACL a `plant` certificate may put any
/// robot's state and a `controller` certificate any robot's command, and the monitor sees
/// the same forger's messages (router, forgers and monitor only; no fleet).
#[test]
fn shipped_role_acl_lets_any_plant_and_controller_touch_any_robot() {
    if openssl_missing() {
        return;
    }
    let name = "acl2";
    let dir = TempDir::new(name);
    let certs = dir.path().join("certs");
    make_certs(&certs, &[]);
    let port = free_port();
    let ep = format!("quic/localhost:{port}");
    let _router = Proc::start(
        dir.path(),
        "router",
        "zenoh-router",
        &[
            "-c".into(),
            config_for("router", &certs, &dir).display().to_string(),
            "-l".into(),
            format!("quic/127.0.0.1:{port}"),
        ],
    );
    let seen = Arc::new(Seen::default());
    let monitor = open(&config_for("monitor", &certs, &dir), &ep);
    let layout = Layout {
        fleet: name.into(),
        batch: false,
    };
    let _subs = watch(&monitor, &layout, &seen);
    let plant = open(&config_for("plant", &certs, &dir), &ep);
    let ctl = open(&config_for("controller", &certs, &dir), &ep);
    let stop = Arc::new(AtomicBool::new(false));
    let forger = forge(plant, ctl, layout, seen.clone(), stop.clone());
    let start = Instant::now();
    let leaked = || {
        seen.forged_states.load(Ordering::Relaxed) > 10
            && seen.forged_cmds.load(Ordering::Relaxed) > 10
    };
    while !leaked() && start.elapsed() < Duration::from_secs(30) {
        std::thread::sleep(Duration::from_millis(50));
    }
    stop.store(true, Ordering::SeqCst);
    forger.join().expect("forger thread");
    assert!(
        leaked(),
        "under the role ACL the forgeries should reach the monitor: {} states, {} commands",
        seen.forged_states.load(Ordering::Relaxed),
        seen.forged_cmds.load(Ordering::Relaxed)
    );
}
