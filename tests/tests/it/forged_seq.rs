//! Issue 19: well-formed messages from an allowed publisher with far-future sequence numbers.
//!
//! * Commands: before, a plant took one as the newest command and refused every real one
//!   until the number was passed (applying the forged torque meanwhile, or stopping the
//!   robot). Now a plant accepts a command only of the run it is running and for a tick it
//!   has published: the forged ones are refused and counted (`out_of_window`), none is
//!   applied, copied to the tap, recorded or counted by the coordinator.
//! * States: before, a controller answered one and then took every real state for an older
//!   one, went silent, and the plant's watchdog stopped the robot. Now a controller admits a
//!   state only inside its window on the run's clock (`controller::state_window`): the
//!   forged ones are refused and counted.
//!
//! Issue 30: the forger learns the run's id from its Start, as any allowed publisher could,
//! and sends forged commands in a burst at once from that callback — before the plant has
//! started the run (a command of a run the plant is not running was once taken as real by
//! its tap), during its first tick — and after, every millisecond ([`Trigger`]). Lockstep and realtime, per-robot keys and
//! batches. In lockstep the real controller also keeps the arm tracking with no safe stop
//! (realtime tracking on a loaded machine is not what these tests are about).

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;

use node_runtime::ZenohCodec;
use protocol::{
    CmdBatchMsg, CmdMsg, RunMsg, StateBatchMsg, StateMsg, WireMessage, SAFE_STOP_EVENT,
};
use zenoh::Wait;

use crate::harness::*;

/// The forged command's torque: far from what the law asks, so one applied tick shows.
const FORGED_U: [f64; 2] = [9.5, -9.5];

/// Forged messages sent from the Start's callback, before anything else.
const BURST: u64 = 200;

/// What the forger sends.
#[derive(Clone, Copy, PartialEq)]
enum Forged {
    /// Commands to the plant.
    Cmds,
    /// States to the controller.
    States,
}

#[test]
fn forged_future_commands_are_refused_and_the_arm_keeps_tracking() {
    forged_future(false, Forged::Cmds, "lockstep");
}

#[test]
fn forged_future_command_batches_are_refused_and_the_arm_keeps_tracking() {
    forged_future(true, Forged::Cmds, "lockstep");
}

#[test]
fn forged_future_states_are_refused_and_the_arm_keeps_tracking() {
    forged_future(false, Forged::States, "lockstep");
}

#[test]
fn forged_future_state_batches_are_refused_and_the_arm_keeps_tracking() {
    forged_future(true, Forged::States, "lockstep");
}

#[test]
fn forged_future_commands_are_refused_in_realtime() {
    forged_future(false, Forged::Cmds, "realtime");
}

#[test]
fn forged_future_command_batches_are_refused_in_realtime() {
    forged_future(true, Forged::Cmds, "realtime");
}

/// The forged message `sent` for arm-0 of run `run_id`: its payload and encoding. Every other
/// forged command names another run (`run_id ^ 1`): a command of a run the plant is not
/// running, the case the Start burst hits only when it wins its race, made certain.
fn forged_message(
    what: Forged,
    batch: bool,
    run_id: u64,
    sent: u64,
) -> (Vec<u8>, zenoh::bytes::Encoding) {
    let seq = (1 << 40) + sent;
    match what {
        Forged::Cmds => {
            let run_id = if sent % 2 == 1 { run_id ^ 1 } else { run_id };
            let cmd = CmdMsg {
                robot: "arm-0".into(),
                run_id,
                seq,
                t: 1e6,
                u: FORGED_U.to_vec(),
            };
            if batch {
                let b = CmdBatchMsg {
                    node: "forger".into(),
                    cmds: vec![cmd],
                };
                (b.encode(), CmdBatchMsg::encoding())
            } else {
                (cmd.encode(), CmdMsg::encoding())
            }
        }
        Forged::States => {
            let state = StateMsg {
                robot: "arm-0".into(),
                run_id,
                seq,
                t: seq as f64 * 1e-3,
                x: vec![0.3, -0.3],
                v: vec![0.0, 0.0],
                d: vec![0.0, 0.0],
                u_applied: vec![0.0, 0.0],
                deadline_misses: 0,
                clamps: 0,
                rtt_ns: 0,
                late_rtt_ns: 0,
                tick_late_ns: 0,
            };
            if batch {
                let b = StateBatchMsg {
                    node: "forger".into(),
                    states: vec![state],
                };
                (b.encode(), StateBatchMsg::encoding())
            } else {
                (state.encode(), StateMsg::encoding())
            }
        }
    }
}

fn forged_future(batch: bool, what: Forged, mode: &str) {
    let name = match (what, batch, mode) {
        (Forged::Cmds, false, "lockstep") => "forged1",
        (Forged::Cmds, true, "lockstep") => "forged2",
        (Forged::States, false, _) => "forged3",
        (Forged::States, true, _) => "forged4",
        (Forged::Cmds, false, _) => "forged5",
        (Forged::Cmds, true, _) => "forged6",
    };
    let dir = TempDir::new(name);
    let mut manifest = mixed_manifest(name, 1, 0, 3.0, mode);
    if batch {
        manifest = manifest.replacen("[run]\n", "[run]\nbatch = true\n", 1);
    }
    let path = dir.write("fleet.toml", &manifest);
    let (pc, pp, pk) = (free_port(), free_port(), free_port());
    let node = |id: &str, z: Vec<String>| {
        [node_args(name, z), vec!["--node-id".into(), id.into()]].concat()
    };
    let mut plant = Proc::start(
        dir.path(),
        "plant",
        "plant-sim",
        &node(PLANT, zenoh_args(pp, &[pc])),
    );
    let mut ctl = Proc::start(
        dir.path(),
        "controller",
        "controller",
        &node("controller", zenoh_args(pk, &[pc, pp])),
    );
    // the forger listens first and the coordinator connects to it, so its subscription to
    // the run's Start is in place before any Start is sent (however slow the start)
    let pf = free_port();
    let forger = Forger::start(name, pf, &[pp, pk], batch, what);
    let out = dir.path().join("out");
    let mut coord = Proc::start(
        dir.path(),
        "coordinator",
        "coordinator",
        &coordinator_args(&path, &out, zenoh_args(pc, &[pp, pk, pf])),
    );
    forger.wait_start(&coord);
    let status = coord.wait_timeout(START_TIMEOUT);
    let sent = forger.stop();
    let realtime = mode == "realtime";
    // realtime: exit 5 is a robot that broke its guarantee (misses on a loaded machine)
    let ok = status.is_some_and(|s| s.success() || (realtime && s.code() == Some(5)));
    assert!(ok, "coordinator ({status:?}): {}", coord.stderr());
    assert!(sent > BURST, "the forger sent {sent}");
    plant.wait_ok(START_TIMEOUT);
    ctl.wait_ok(START_TIMEOUT);
    assert_no_forged_command_counted(&out);
    if !realtime {
        assert_the_arm_tracked(&out);
    }
    // and counted where they were refused
    let attacked = match what {
        Forged::Cmds => plant.stderr(),
        Forged::States => ctl.stderr(),
    };
    let refused = out_of_window(&attacked);
    assert!(
        refused >= BURST && refused <= sent,
        "refused {refused} of {sent}"
    );
}

/// The plant's node id (its batch command key is `batch/<PLANT>/cmd/<controller>`).
const PLANT: &str = "plant";

/// The forger: its own session, listening on a port of its own and connected to the nodes;
/// it learns the run id from the run's Start, as any allowed publisher could, sends a burst
/// of [`BURST`] forged messages (see [`Trigger`]), then one every millisecond until stopped.
struct Forger {
    burst_sent: Arc<AtomicU64>,
    stop: Arc<AtomicBool>,
    thread: std::thread::JoinHandle<u64>,
    _session: zenoh::Session,
    _subs: Vec<zenoh::pubsub::Subscriber<()>>,
}

/// When the forger's burst goes out.
///
/// * Forged commands: from the Start's own callback, before the plant can have stepped the
///   run's first tick, often before it started the run (the race issue 30 found).
/// * Forged states: from the callback of the run's first real command on the wire, once the
///   controller has answered a state of the run. A forged state that reaches a controller
///   before it has seen anything of the run (not its Start, no state answered) is believed:
///   the gap docs/reliability-security.md leaves to the access control, not tested here.
struct Trigger {
    run_id: AtomicU64,
    burst_sent: Arc<AtomicU64>,
}

impl Trigger {
    /// Sends the burst with `forge` once, for the run seen.
    fn fire(&self, forge: &impl Fn(u64, u64)) {
        let run_id = self.run_id.load(Ordering::SeqCst);
        if run_id != 0 && self.burst_sent.load(Ordering::SeqCst) == 0 {
            (0..BURST).for_each(|k| forge(run_id, k));
            self.burst_sent.store(run_id, Ordering::SeqCst);
        }
    }
}

impl Forger {
    fn start(name: &'static str, listen: u16, peers: &[u16], batch: bool, what: Forged) -> Self {
        let args = node_runtime::zenoh_args::CommonArgs {
            listen: vec![endpoint(listen)],
            connect: peers.iter().map(|p| endpoint(*p)).collect(),
            no_multicast_scouting: true,
            ..Default::default()
        };
        let session = zenoh::open(args.to_config().unwrap()).wait().unwrap();
        let key = match (batch, what) {
            (true, Forged::Cmds) => format!("ppc/{name}/batch/{PLANT}/cmd/forger"),
            (false, Forged::Cmds) => format!("ppc/{name}/robot/arm-0/cmd"),
            (true, Forged::States) => format!("ppc/{name}/batch/forger/state"),
            (false, Forged::States) => format!("ppc/{name}/robot/arm-0/state"),
        };
        let forge = {
            let (session, key) = (session.clone(), key.clone());
            move |run_id: u64, sent: u64| {
                let (bytes, enc) = forged_message(what, batch, run_id, sent);
                session.put(&key, bytes).encoding(enc).wait().unwrap();
            }
        };
        let burst_sent = Arc::new(AtomicU64::new(0));
        let trigger = Arc::new(Trigger {
            run_id: AtomicU64::new(0),
            burst_sent: burst_sent.clone(),
        });
        let subs = arm(&session, name, (what, batch), trigger, forge.clone());
        let (stop, sent_for) = (Arc::new(AtomicBool::new(false)), burst_sent.clone());
        let st = stop.clone();
        let thread = std::thread::spawn(move || {
            let mut sent = BURST;
            while !st.load(Ordering::SeqCst) {
                match sent_for.load(Ordering::SeqCst) {
                    0 => {} // no burst yet
                    run => {
                        forge(run, sent);
                        sent += 1;
                    }
                }
                std::thread::sleep(Duration::from_millis(1));
            }
            sent
        });
        Forger {
            burst_sent,
            stop,
            thread,
            _session: session,
            _subs: subs,
        }
    }

    /// Waits until the forger sent its burst.
    fn wait_start(&self, coord: &Proc) {
        let start = std::time::Instant::now();
        while self.burst_sent.load(Ordering::SeqCst) == 0 {
            assert!(
                start.elapsed() < START_TIMEOUT,
                "no run started: {}",
                coord.stderr()
            );
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// Stops it; the messages it sent.
    fn stop(self) -> u64 {
        self.stop.store(true, Ordering::SeqCst);
        self.thread.join().expect("forger")
    }
}

/// Subscribes to fleet `name`'s run Start (the run id; for forged commands the burst) and,
/// for forged states, to arm-0's real commands (the burst on the first).
fn arm(
    session: &zenoh::Session,
    name: &str,
    (what, batch): (Forged, bool),
    trigger: Arc<Trigger>,
    forge: impl Fn(u64, u64) + Clone + Send + Sync + 'static,
) -> Vec<zenoh::pubsub::Subscriber<()>> {
    let (t, f) = (trigger.clone(), forge.clone());
    let start = session
        .declare_subscriber(format!("ppc/{name}/run"))
        .callback(move |s| {
            if let Ok(RunMsg::Start { run_id, .. }) =
                RunMsg::decode(s.encoding(), &s.payload().to_bytes())
            {
                let _ = t
                    .run_id
                    .compare_exchange(0, run_id, Ordering::SeqCst, Ordering::SeqCst);
                if what == Forged::Cmds {
                    t.fire(&f);
                }
            }
        })
        .wait()
        .unwrap();
    if what == Forged::Cmds {
        return vec![start];
    }
    let answered = session
        .declare_subscriber(match batch {
            true => format!("ppc/{name}/batch/{PLANT}/cmd/*"),
            false => format!("ppc/{name}/robot/arm-0/cmd"),
        })
        .callback(move |_| trigger.fire(&forge))
        .wait()
        .unwrap();
    vec![start, answered]
}

/// No forged command was applied, recorded or counted: the coordinator's last command of the
/// arm is a real one, no recorded command is forged, and no state shows the forged torque.
fn assert_no_forged_command_counted(out: &std::path::Path) {
    let summary = run_summary(out);
    let arm = &summary.robots[0];
    assert!(
        arm.last_cmd_seq.is_some_and(|s| s <= 3000),
        "every command the coordinator counted is a real one: {:?}",
        arm.last_cmd_seq
    );
    let rec = coordinator::record::reader::read_recording(&out.join("run.mcap")).unwrap();
    let of = |leaf: &'static str| {
        rec.messages
            .iter()
            .filter(move |m| m.topic.ends_with(leaf))
            .filter_map(|m| serde_json::from_slice::<serde_json::Value>(&m.data).ok())
    };
    let forged_cmds = of("/arm-0/cmd")
        .filter(|c| {
            c["seq"].as_u64().is_none_or(|s| s > 3000) || c["u"] == serde_json::json!(FORGED_U)
        })
        .count();
    assert_eq!(forged_cmds, 0, "forged commands recorded");
    let applied_forged = of("/arm-0/state")
        .filter(|s| s["u_applied"] == serde_json::json!(FORGED_U))
        .count();
    assert_eq!(applied_forged, 0, "states with the forged torque applied");
    let c = summary
        .recording
        .as_ref()
        .and_then(|r| r.completeness.as_ref());
    assert!(
        c.is_some_and(|c| c.surplus.is_empty()),
        "nothing recorded beyond what the nodes published: {c:?}"
    );
}

/// The arm ran to its last tick inside its funnels with no safe stop, its last command the
/// last tick's.
fn assert_the_arm_tracked(out: &std::path::Path) {
    let summary = run_summary(out);
    let arm = &summary.robots[0];
    assert_eq!(arm.last_seq, Some(3000), "the arm ran to the end");
    assert_eq!(
        arm.events.get(SAFE_STOP_EVENT),
        None,
        "no safe stop: {:?}",
        arm.events
    );
    assert_eq!(arm.ticks_outside_x, 0, "{arm:?}");
    assert!(arm.worst_ex_ratio < 1.0, "{arm:?}");
    assert_eq!(
        arm.last_cmd_seq,
        Some(3000),
        "every command recorded is a real one"
    );
}

/// The `out_of_window` count of a node's `refused payloads` line.
fn out_of_window(log: &str) -> u64 {
    let log = strip_ansi(log);
    log.split("out_of_window=")
        .nth(1)
        .and_then(|s| s.split(|c: char| !c.is_ascii_digit()).next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no out_of_window count in the log: {log}"))
}

/// `text` without its ANSI colour sequences (`ESC [ … m`), as tracing writes a log.
fn strip_ansi(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut chars = text.chars();
    while let Some(c) = chars.next() {
        if c == '\u{1b}' {
            chars.by_ref().find(|&c| c == 'm');
        } else {
            out.push(c);
        }
    }
    out
}
