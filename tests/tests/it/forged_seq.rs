//! Issue 19: well-formed messages from an allowed publisher with far-future sequence numbers.
//!
//! * Commands: before, a plant took one as the newest command and refused every real one
//!   until the number was passed (applying the forged torque meanwhile, or stopping the
//!   robot). Now a plant accepts a command only for a tick it has published: the forged ones
//!   are refused and counted (`out_of_window`), none is applied or recorded.
//! * States: before, a controller answered one and then took every real state for an older
//!   one, went silent, and the plant's watchdog stopped the robot. Now a controller admits a
//!   state only inside its window on the run's clock (`controller::state_window`): the
//!   forged ones are refused and counted.
//!
//! Either way the real controller keeps the arm tracking with no safe stop. Lockstep,
//! per-robot keys and batches.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use node_runtime::ZenohCodec;
use protocol::{
    CmdBatchMsg, CmdMsg, RunMsg, StateBatchMsg, StateMsg, WireMessage, SAFE_STOP_EVENT,
};
use zenoh::Wait;

use crate::harness::*;

/// The forged command's torque: far from what the law asks, so one applied tick shows.
const FORGED_U: [f64; 2] = [9.5, -9.5];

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
    forged_future(false, Forged::Cmds);
}

#[test]
fn forged_future_command_batches_are_refused_and_the_arm_keeps_tracking() {
    forged_future(true, Forged::Cmds);
}

#[test]
fn forged_future_states_are_refused_and_the_arm_keeps_tracking() {
    forged_future(false, Forged::States);
}

#[test]
fn forged_future_state_batches_are_refused_and_the_arm_keeps_tracking() {
    forged_future(true, Forged::States);
}

/// The forged message `sent` for arm-0 of run `run_id`: its payload and encoding.
fn forged_message(
    what: Forged,
    batch: bool,
    run_id: u64,
    sent: u64,
) -> (Vec<u8>, zenoh::bytes::Encoding) {
    let seq = (1 << 40) + sent;
    match what {
        Forged::Cmds => {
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

fn forged_future(batch: bool, what: Forged) {
    let name = match (what, batch) {
        (Forged::Cmds, false) => "forged1",
        (Forged::Cmds, true) => "forged2",
        (Forged::States, false) => "forged3",
        (Forged::States, true) => "forged4",
    };
    let dir = TempDir::new(name);
    let mut manifest = mixed_manifest(name, 1, 0, 3.0, "lockstep");
    if batch {
        manifest = manifest.replacen("[run]\n", "[run]\nbatch = true\n", 1);
    }
    let path = dir.write("fleet.toml", &manifest);
    let (pc, pp, pk) = (free_port(), free_port(), free_port());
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
    let out = dir.path().join("out");
    let mut coord = Proc::start(
        dir.path(),
        "coordinator",
        "coordinator",
        &coordinator_args(&path, &out, zenoh_args(pc, &[pp, pk])),
    );
    let forger = Forger::start(name, &[pc, pp, pk], batch, what, &coord);
    let status = coord.wait_ok(START_TIMEOUT);
    let sent = forger.stop();
    assert!(
        status.success(),
        "coordinator ({status}): {}",
        coord.stderr()
    );
    assert!(sent > 100, "the forger sent {sent}");
    plant.wait_ok(START_TIMEOUT);
    ctl.wait_ok(START_TIMEOUT);
    assert_the_arm_tracked_untouched(&out);
    // and counted where they were refused
    let attacked = match what {
        Forged::Cmds => plant.stderr(),
        Forged::States => ctl.stderr(),
    };
    let refused = out_of_window(&attacked);
    assert!(
        refused >= 100 && refused <= sent,
        "refused {refused} of {sent}"
    );
}

/// The forger: its own session, connected to every node; it learns the run id (and in
/// batch mode the plant's node id) from the wire, as any allowed publisher could, then puts
/// a forged message every millisecond until stopped.
struct Forger {
    stop: Arc<AtomicBool>,
    thread: std::thread::JoinHandle<u64>,
}

impl Forger {
    fn start(name: &'static str, ports: &[u16], batch: bool, what: Forged, coord: &Proc) -> Self {
        let args = node_runtime::zenoh_args::CommonArgs {
            connect: ports.iter().map(|p| endpoint(*p)).collect(),
            no_multicast_scouting: true,
            ..Default::default()
        };
        let session = zenoh::open(args.to_config().unwrap()).wait().unwrap();
        let (run_id, plant_node) = learn_the_run(&session, name, batch, coord);
        let stop = Arc::new(AtomicBool::new(false));
        let st = stop.clone();
        let thread = std::thread::spawn(move || {
            let key = match (&plant_node, what) {
                (Some(node), Forged::Cmds) => format!("ppc/{name}/batch/{node}/cmd/forger"),
                (None, Forged::Cmds) => format!("ppc/{name}/robot/arm-0/cmd"),
                (Some(_), Forged::States) => format!("ppc/{name}/batch/forger/state"),
                (None, Forged::States) => format!("ppc/{name}/robot/arm-0/state"),
            };
            let mut sent = 0u64;
            while !st.load(Ordering::SeqCst) {
                let (bytes, enc) = forged_message(what, batch, run_id, sent);
                session.put(&key, bytes).encoding(enc).wait().unwrap();
                sent += 1;
                std::thread::sleep(Duration::from_millis(1));
            }
            sent
        });
        Forger { stop, thread }
    }

    /// Stops it; the messages it sent.
    fn stop(self) -> u64 {
        self.stop.store(true, Ordering::SeqCst);
        self.thread.join().expect("forger")
    }
}

/// The run id of fleet `name`'s run once it starts, and in batch mode its plant's node id.
fn learn_the_run(
    session: &zenoh::Session,
    name: &str,
    batch: bool,
    coord: &Proc,
) -> (u64, Option<String>) {
    let run_id = Arc::new(AtomicU64::new(0));
    let r = run_id.clone();
    let _run = session
        .declare_subscriber(format!("ppc/{name}/run"))
        .callback(move |s| {
            if let Ok(RunMsg::Start { run_id, .. }) =
                RunMsg::decode(s.encoding(), &s.payload().to_bytes())
            {
                r.store(run_id, Ordering::SeqCst);
            }
        })
        .wait()
        .unwrap();
    let plant_node: Arc<Mutex<Option<String>>> = Arc::default();
    let pn = plant_node.clone();
    let _batches = session
        .declare_subscriber(format!("ppc/{name}/batch/*/state"))
        .callback(move |s| {
            if let Ok(b) = StateBatchMsg::decode(s.encoding(), &s.payload().to_bytes()) {
                *pn.lock().unwrap_or_else(|e| e.into_inner()) = Some(b.node);
            }
        })
        .wait()
        .unwrap();
    let start = std::time::Instant::now();
    while run_id.load(Ordering::SeqCst) == 0 || (batch && plant_node.lock().unwrap().is_none()) {
        assert!(
            start.elapsed() < START_TIMEOUT,
            "no run started: {}",
            coord.stderr()
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    let node = plant_node.lock().unwrap().clone();
    (run_id.load(Ordering::SeqCst), node)
}

/// The arm ran to its last tick inside its funnels with no safe stop, every command
/// recorded is a real one, and no state shows the forged torque applied.
fn assert_the_arm_tracked_untouched(out: &std::path::Path) {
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
    let rec = coordinator::record::reader::read_recording(&out.join("run.mcap")).unwrap();
    let applied_forged = rec
        .messages
        .iter()
        .filter(|m| m.topic.ends_with("/arm-0/state"))
        .filter_map(|m| serde_json::from_slice::<serde_json::Value>(&m.data).ok())
        .filter(|s| s["u_applied"] == serde_json::json!(FORGED_U))
        .count();
    assert_eq!(applied_forged, 0, "states with the forged torque applied");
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
