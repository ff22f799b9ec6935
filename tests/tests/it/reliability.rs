//! Issue 8: the command watchdog and a controller that dies and comes back, with real
//! processes over real Zenoh; and hostile publishers on every key of a fleet.

use std::collections::BTreeMap;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use node_runtime::ZenohCodec;
use protocol::{EventMsg, TelemetryMsg, SAFE_STOP_EVENT};
use zenoh::Wait;

use crate::harness::*;

/// A test-side session on a fleet's events and telemetry.
struct Tap {
    _session: zenoh::Session,
    _subs: Vec<zenoh::pubsub::Subscriber<()>>,
    /// Safe-stop events with the wall instant they arrived.
    stops: Arc<Mutex<Vec<(EventMsg, Instant)>>>,
    /// Telemetry by robot and tick.
    telemetry: Arc<Mutex<BTreeMap<String, BTreeMap<u64, TelemetryMsg>>>>,
}

impl Tap {
    fn connect(fleet: &str, peers: &[u16]) -> Tap {
        let args = node_runtime::zenoh_args::CommonArgs {
            connect: peers.iter().map(|p| endpoint(*p)).collect(),
            no_multicast_scouting: true,
            ..Default::default()
        };
        let session = zenoh::open(args.to_config().expect("config"))
            .wait()
            .expect("open zenoh");
        let stops: Arc<Mutex<Vec<(EventMsg, Instant)>>> = Arc::default();
        let telemetry: Arc<Mutex<BTreeMap<String, BTreeMap<u64, TelemetryMsg>>>> = Arc::default();
        let (s2, t2) = (stops.clone(), telemetry.clone());
        let subs = vec![
            session
                .declare_subscriber(format!("ppc/{fleet}/events"))
                .callback(move |s| {
                    if let Ok(e) = EventMsg::decode(s.encoding(), &s.payload().to_bytes()) {
                        if e.kind == SAFE_STOP_EVENT {
                            s2.lock().unwrap().push((e, Instant::now()));
                        }
                    }
                })
                .wait()
                .expect("subscribe events"),
            session
                .declare_subscriber(format!("ppc/{fleet}/robot/*/telemetry"))
                .callback(move |s| {
                    if let Ok(t) = TelemetryMsg::decode(s.encoding(), &s.payload().to_bytes()) {
                        t2.lock()
                            .unwrap()
                            .entry(t.robot.clone())
                            .or_default()
                            .insert(t.seq, t);
                    }
                })
                .wait()
                .expect("subscribe telemetry"),
        ];
        Tap {
            _session: session,
            _subs: subs,
            stops,
            telemetry,
        }
    }

    /// Waits for `robot`'s safe-stop event that is open (`closed = false`) or closed, and
    /// began at run time `after` or later.
    fn wait_stop(
        &self,
        robot: &str,
        closed: bool,
        after: f64,
        t: Duration,
    ) -> Option<(EventMsg, Instant)> {
        let start = Instant::now();
        loop {
            let found = self
                .stops
                .lock()
                .unwrap()
                .iter()
                .find(|(e, _)| {
                    e.robot.as_deref() == Some(robot)
                        && e.t_end.is_some() == closed
                        && e.t_start >= after
                })
                .cloned();
            if found.is_some() || start.elapsed() > t {
                return found;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// Waits for `robot`'s safe stop in effect after a kill: the latest stop that opened and
    /// has had no close for `settle` of wall time (a live controller ends a stop within
    /// milliseconds, so only the kill's stop stays open; a short stop that a load spike
    /// opened just before the kill is never taken for it). It began after the kill or, where
    /// a loaded machine had already made the robot miss 20 commands in a row, before it.
    fn wait_stop_in_effect(
        &self,
        robot: &str,
        settle: Duration,
        t: Duration,
    ) -> Option<(EventMsg, Instant)> {
        let start = Instant::now();
        loop {
            {
                let stops = self.stops.lock().unwrap();
                let mine = || {
                    stops
                        .iter()
                        .filter(|(e, _)| e.robot.as_deref() == Some(robot))
                };
                let open = mine()
                    .filter(|(e, _)| e.t_end.is_none())
                    .filter(|(e, _)| {
                        !mine().any(|(c, _)| c.t_end.is_some() && c.t_start == e.t_start)
                    })
                    .max_by(|a, b| a.0.t_start.total_cmp(&b.0.t_start));
                if let Some((e, at)) = open.filter(|(_, at)| at.elapsed() > settle) {
                    return Some((e.clone(), *at));
                }
            }
            if start.elapsed() > t {
                return None;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }
}

/// One SCARA (explicit brake gains, and no disturbance, so that its braking is pure
/// dissipation) and one kinematic omni; the watchdog at its default 20.
fn manifest(name: &str, mode: &str, duration: f64) -> String {
    let arm_disturbance =
        "disturbance = { type = \"sinusoid\", amplitude = [2.0], omega = [1.0] }\n";
    let text = mixed_manifest(name, 1, 1, duration, mode);
    assert!(
        text.contains(arm_disturbance),
        "the mixed manifest's arm disturbance"
    );
    text.replace(arm_disturbance, "")
        .replace(
            "[references.circle]",
            "telemetry_every = 1\nlockstep_timeout = 1.0\n\n[references.circle]",
        )
        .replace("id = \"arm-0\"\n", "id = \"arm-0\"\nbrake = [3.0, 2.0]\n")
}

/// The SCARA's kinetic energy ½ vᵀ M(x) v (the manifest's default arm: m = l = 1, g = 0).
fn scara_kinetic_energy(s: &protocol::StateMsg) -> f64 {
    use plant_sim::ElModel;
    let arm = plant_sim::Scara2::new(plant_sim::Scara2Params::default()).expect("default arm");
    let mut m = nalgebra::DMatrix::zeros(2, 2);
    arm.mass_matrix(&s.x, &mut m);
    let v = nalgebra::DVector::from_column_slice(&s.v);
    0.5 * v.dot(&(&m * &v))
}

/// Kill the controller mid-run: each robot is in safe stop exactly 20 ticks after its last
/// command (brake τ = −K_b v on the arm, zero velocity on the omni), the event reaches the
/// fleet and the summary; a restarted controller (configs from the coordinator, states from
/// the plant) ends the stop and — checked in lockstep — the robots track inside their
/// funnels again. In realtime the wall time from the kill to the event is printed.
fn kill_and_restart_the_controller(name: &str, mode: &str) {
    let dir = TempDir::new(name);
    // in realtime the run's clock goes on whatever the machine's load: 30 s, so that the
    // kill, the stop's checks and the restarted controller's start (configs fetched, first
    // command) cannot outlast it; the run is stopped once it has resumed. In lockstep a
    // silent controller holds the run's clock, so 8 s, run to the end, suffice
    let realtime = mode == "realtime";
    let duration = if realtime { 30.0 } else { 8.0 };
    let ticks = (duration / 0.001) as u64;
    let text = manifest(name, mode, duration);
    let path = dir.write("fleet.toml", &text);
    let (pc, pp, pk) = (free_port(), free_port(), free_port());
    let rec = StateRecorder::connect(name, &[pp]);
    let tap = Tap::connect(name, &[pp]);
    let node = |z: Vec<String>| node_args(name, z);
    let _plant = Proc::start(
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
    let mut coord = Proc::start(
        dir.path(),
        "coordinator",
        "coordinator",
        &coordinator_args(&path, &dir.path().join("out"), zenoh_args(pc, &[pp, pk])),
    );
    assert!(
        rec.wait_seq("arm-0", 1000, START_TIMEOUT),
        "run started: {}",
        coord.stderr()
    );
    ctl.kill9();
    let killed = Instant::now();
    // the run time of the kill, less 50 ms for the states still on their way (for the report)
    let killed_t = rec.last_seq("arm-0").unwrap() as f64 * 0.001 - 0.05;

    let mut stopped_at = BTreeMap::new();
    for robot in ["arm-0", "omni-0"] {
        let (ev, at) = tap
            .wait_stop_in_effect(robot, Duration::from_secs(2), Duration::from_secs(60))
            .unwrap_or_else(|| panic!("{robot}: no safe stop\n{}", coord.stderr()));
        stopped_at.insert(robot, ev.t_start);
        if ev.t_start >= killed_t {
            eprintln!(
                "{mode}: {robot} in safe stop {:.1} ms (wall) after the controller was killed",
                at.duration_since(killed).as_secs_f64() * 1e3
            );
        } else {
            eprintln!(
                "{mode}: {robot} already in safe stop at the kill (since t = {} s: commands \
                 late under load)",
                ev.t_start
            );
        }
        assert_eq!(
            ev.value,
            Some(20.0),
            "{robot}: stopped after 20 silent ticks"
        );
        // the stop begins at the 20th tick in a row without a command
        let stop_tick = (ev.t_start / 0.001).round() as u64;
        assert!(rec.wait_seq(robot, stop_tick + 14, Duration::from_secs(30)));
        let states = rec.states.lock().unwrap();
        let s = &states[robot];
        let misses_at = |k: u64| s.get(&k).map(|m| m.deadline_misses);
        // (in realtime a state may be missing: any pair 20 ticks apart inside the silence
        // shows it — each of its ticks adds one miss)
        let diff = (0..10).find_map(|j| {
            misses_at(stop_tick + 1 + j)
                .zip(misses_at(stop_tick + 1 + j - 20))
                .map(|(a, b)| a - b)
        });
        assert_eq!(
            diff,
            Some(20),
            "{robot}: 20 ticks without a command up to the stop at tick {stop_tick}"
        );
        // the safe-stop input, from the tick after the stop on
        let mut checked = 0;
        for k in stop_tick + 1..stop_tick + 12 {
            let (Some(prev), Some(cur)) = (s.get(&k), s.get(&(k + 1))) else {
                continue;
            };
            checked += 1;
            match robot {
                "arm-0" => {
                    for (i, gain) in [3.0f64, 2.0].iter().enumerate() {
                        let want = (-gain * prev.v[i]).clamp(-10.0, 10.0);
                        assert!(
                            (cur.u_applied[i] - want).abs() < 1e-9,
                            "arm-0 tick {k} axis {i}: brake {} vs {want}",
                            cur.u_applied[i]
                        );
                    }
                }
                _ => assert!(
                    cur.u_applied.iter().all(|u| *u == 0.0),
                    "omni: zero velocity {:?}",
                    cur.u_applied
                ),
            }
        }
        assert!(
            checked >= 3,
            "{robot}: {checked} pairs of states in the stop"
        );
    }
    // the arm brakes: with no disturbance and τ = clamp(−K_b v), whose power vᵀτ ≤ 0, its
    // kinetic energy only falls while stopped (the joint speeds alone need not: M(x) couples
    // them)
    {
        let states = rec.states.lock().unwrap();
        let s = &states["arm-0"];
        let stop_t = stopped_at["arm-0"];
        let stop_tick = (stop_t / 0.001).round() as u64;
        let in_stop: Vec<&protocol::StateMsg> = s
            .range(stop_tick + 1..stop_tick + 16)
            .map(|(_, m)| m)
            .collect();
        let energies: Vec<f64> = in_stop.iter().map(|m| scara_kinetic_energy(m)).collect();
        assert!(
            in_stop.len() >= 3,
            "{} arm states in the stop",
            in_stop.len()
        );
        for (w, m) in energies.windows(2).zip(in_stop.windows(2)) {
            assert!(
                w[1] <= w[0] * (1.0 + 1e-9) + 1e-12,
                "braking: the arm's kinetic energy rose from {} (tick {}) to {} (tick {})",
                w[0],
                m[0].seq,
                w[1],
                m[1].seq
            );
        }
        let (first, last) = (energies[0], energies[energies.len() - 1]);
        assert!(
            first < 1e-12 || last < first,
            "braking: kinetic energy {first} at the stop, {last} after"
        );
    }

    let _ctl2 = Proc::start(
        dir.path(),
        "controller-2",
        "controller",
        &node(zenoh_args(free_port(), &[pc, pp])),
    );
    let mut resumed_at = 0;
    for robot in ["arm-0", "omni-0"] {
        let (ev, _) = tap
            .wait_stop(robot, true, stopped_at[robot], START_TIMEOUT)
            .unwrap_or_else(|| panic!("{robot}: the restarted controller did not end the stop"));
        let t_end = ev.t_end.unwrap();
        assert!(t_end > ev.t_start);
        resumed_at = resumed_at.max((t_end / 0.001).round() as u64);
    }
    if realtime {
        // a second of the resumed run seen, then the fleet client's stop ends it early
        for robot in ["arm-0", "omni-0"] {
            assert!(
                rec.wait_seq(robot, resumed_at + 1000, START_TIMEOUT),
                "{robot}: the run went on after the resumption at tick {resumed_at}"
            );
        }
        stop_run(name, &[pc]);
    }
    let status = coord.wait_ok(START_TIMEOUT);
    // a safe stop broke the run's promise: the coordinator says so in its exit status
    assert_eq!(
        status.code(),
        Some(coordinator::verdict::EXIT_GUARANTEE_BROKEN as i32),
        "coordinator: {}",
        coord.stderr()
    );

    let summary = run_summary(&dir.path().join("out"));
    for v in &summary.verdicts {
        assert!(!v.kept, "{v:?}");
        assert!(v.safe_stops > 0, "{v:?}");
        assert!(v.broken.iter().any(|b| b.contains("safe stop")), "{v:?}");
    }
    for r in &summary.robots {
        let id = r.robot.as_str();
        if realtime {
            // stopped after a second past the resumption, before the end
            let last = r.last_seq.expect("states seen");
            assert!(
                last >= resumed_at + 1000 && last < ticks,
                "{id}: last tick {last}, resumed at {resumed_at}, stopped before {ticks}"
            );
        } else {
            assert_eq!(r.last_seq, Some(ticks), "{id} reached the end");
        }
        let stops = r.events.get(SAFE_STOP_EVENT).copied().unwrap_or(0);
        let seen = tap
            .stops
            .lock()
            .unwrap()
            .iter()
            .filter(|(e, _)| e.robot.as_deref() == Some(id) && e.t_end.is_none())
            .count() as u64;
        assert!(
            stops >= 1 && stops == seen,
            "{id}: {stops} in the summary, {seen} on the wire"
        );
    }
    // back inside the funnels after the resumption, and inside from then to the end (with
    // at least a second of the run left to show it); in lockstep only, where the trajectory
    // does not depend on the machine's load
    if mode != "lockstep" {
        return;
    }
    let tel = tap.telemetry.lock().unwrap();
    for robot in ["arm-0", "omni-0"] {
        let after: Vec<&TelemetryMsg> = tel[robot].range(resumed_at..).map(|(_, t)| t).collect();
        let inside = |t: &TelemetryMsg| t.e_x.iter().zip(&t.rho_x).all(|(e, rho)| e.abs() < *rho);
        let last_outside = after.iter().rposition(|t| !inside(t));
        let back_in = last_outside.map_or(resumed_at, |i| after[i].seq + 1);
        eprintln!(
            "{mode}: {robot} resumed at tick {resumed_at}, inside its funnels from tick {back_in} on"
        );
        assert!(
            back_in + 1000 <= ticks && after.len() > 1000,
            "{robot}: not back inside its funnels a second before the end (from tick {back_in})"
        );
    }
}

#[test]
fn killed_controller_safe_stops_the_robots_and_a_restarted_one_resumes_lockstep() {
    kill_and_restart_the_controller("wd-lock", "lockstep");
}

#[test]
fn killed_controller_safe_stops_the_robots_and_a_restarted_one_resumes_realtime() {
    kill_and_restart_the_controller("wd-rt", "realtime");
}

/// A network partition between the plant and the controller: the plant-sim (with the
/// coordinator) in one network namespace, the controller in another, joined by a veth pair
/// that the test takes down for 3 s mid-run. Both robots safe-stop during the cut, resume
/// after it, and no command is applied while they are stopped — not even the ones that
/// were queued during the cut and delivered late.
#[test]
fn partition_between_plant_and_controller_safe_stops_and_resumes() {
    if let Err(why) = crate::netns::Netns::available() {
        eprintln!("SKIPPED partition test: cannot create network namespaces here ({why})");
        return;
    }
    let name = "wd-part";
    let dir = TempDir::new(name);
    let duration = 14.0;
    let ticks = (duration / 0.001) as u64;
    let path = dir.write("fleet.toml", &manifest(name, "realtime", duration));
    let mut ns = crate::netns::Netns::new("ppcp", 2).expect("namespaces");
    let pid = std::process::id();
    let net = format!("10.{}.{}", 20 + pid % 200, (pid / 200) % 250);
    let (a, b) = (format!("{net}.1"), format!("{net}.2"));
    ns.link(0, &a, 1, &b).expect("veth link");
    let ep = |host: &str, port: u16| format!("tcp/{host}:{port}");
    let (pc, pp, pk) = (free_port(), free_port(), free_port());
    let zargs = |listen: String, peers: Vec<String>| {
        let mut v = vec!["--no-multicast-scouting".to_string(), "-l".into(), listen];
        for p in peers {
            v.extend(["-e".to_string(), p]);
        }
        v
    };
    let node = |z: Vec<String>| node_args(name, z);
    let (na, nb) = (ns.names[0].clone(), ns.names[1].clone());
    let _plant = Proc::start_in_netns(
        dir.path(),
        "plant",
        &na,
        "plant-sim",
        &node(zargs(ep(&a, pp), vec![ep(&a, pc)])),
    );
    let _ctl = Proc::start_in_netns(
        dir.path(),
        "controller",
        &nb,
        "controller",
        &node(zargs(ep(&b, pk), vec![ep(&a, pc), ep(&a, pp)])),
    );
    let out = dir.path().join("out");
    let mut coord = Proc::start_in_netns(
        dir.path(),
        "coordinator",
        &na,
        "coordinator",
        &coordinator_args(&path, &out, zargs(ep(&a, pc), vec![ep(&a, pp), ep(&b, pk)])),
    );
    let started = Instant::now();
    while !coord.stderr().contains(" started: ") {
        assert!(
            started.elapsed() < START_TIMEOUT,
            "run did not start: {}",
            coord.stderr()
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    std::thread::sleep(Duration::from_secs(3));
    let cut_ns = node_runtime::node::unix_now_ns();
    ns.set_link(0, false).expect("cut");
    std::thread::sleep(Duration::from_secs(3));
    let restore_ns = node_runtime::node::unix_now_ns();
    ns.set_link(0, true).expect("restore");
    let status = coord.wait_ok(START_TIMEOUT);
    // a safe stop broke the run's promise: the coordinator says so in its exit status
    assert_eq!(
        status.code(),
        Some(coordinator::verdict::EXIT_GUARANTEE_BROKEN as i32),
        "coordinator: {}",
        coord.stderr()
    );

    let rec = coordinator::record::read_recording(&out.join("run.mcap")).expect("recording");
    let t0 = rec
        .messages
        .iter()
        .filter(|m| m.topic.ends_with("/run"))
        .find_map(
            |m| match serde_json::from_slice::<protocol::RunMsg>(&m.data) {
                Ok(protocol::RunMsg::Start { t0_unix_ns, .. }) => Some(t0_unix_ns),
                _ => None,
            },
        )
        .expect("the run's start is recorded");
    let (t_cut, t_restore) = (
        (cut_ns as f64 - t0 as f64) / 1e9,
        (restore_ns as f64 - t0 as f64) / 1e9,
    );
    let events: Vec<EventMsg> = rec
        .messages
        .iter()
        .filter(|m| m.topic.ends_with("/events"))
        .filter_map(|m| serde_json::from_slice::<EventMsg>(&m.data).ok())
        .filter(|e| e.kind == SAFE_STOP_EVENT)
        .collect();
    let summary = run_summary(&out);
    for robot in ["arm-0", "omni-0"] {
        // the stop over the cut: of this robot's closed stops, the one that overlaps the cut
        // most (a loaded machine can add short stops just before the cut, which the live
        // link then ends, or have the robot already stopped when the cut comes)
        let overlap = |e: &EventMsg| {
            e.t_end.map_or(0.0, |end| {
                (end.min(t_restore) - e.t_start.max(t_cut)).max(0.0)
            })
        };
        let closed = events
            .iter()
            .filter(|e| e.robot.as_deref() == Some(robot) && overlap(e) > 0.0)
            .max_by(|a, b| overlap(a).total_cmp(&overlap(b)))
            .unwrap_or_else(|| {
                panic!(
                    "{robot}: no safe stop over the cut {t_cut:.3}..{t_restore:.3} s: {events:?}"
                )
            });
        let (t_stop, t_end) = (closed.t_start, closed.t_end.unwrap());
        eprintln!(
            "{robot}: cut at {t_cut:.3} s, safe stop at {t_stop:.3} s, link back at \
             {t_restore:.3} s, commands again at {t_end:.3} s"
        );
        assert!(
            t_stop <= t_cut + 0.5,
            "{robot}: stopped {:.3} s after the cut",
            t_stop - t_cut
        );
        assert!(
            t_end >= t_restore - 0.02,
            "{robot}: resumed before the link was back"
        );
        // every tick of the stop applied the safe-stop input, nothing else
        let states: BTreeMap<u64, protocol::StateMsg> = rec
            .messages
            .iter()
            .filter(|m| m.topic == format!("ppc/{name}/robot/{robot}/state"))
            .filter_map(|m| serde_json::from_slice::<protocol::StateMsg>(&m.data).ok())
            .map(|s| (s.seq, s))
            .collect();
        let (k_stop, k_end) = (
            (t_stop / 0.001).round() as u64,
            (t_end / 0.001).round() as u64,
        );
        let mut checked = 0;
        for k in k_stop..k_end {
            let (Some(prev), Some(cur)) = (states.get(&k), states.get(&(k + 1))) else {
                continue;
            };
            checked += 1;
            for (i, u) in cur.u_applied.iter().enumerate() {
                let want = if robot == "arm-0" {
                    (-[3.0f64, 2.0][i] * prev.v[i]).clamp(-10.0, 10.0)
                } else {
                    0.0
                };
                assert!(
                    (u - want).abs() < 1e-9,
                    "{robot} tick {}: applied {u} during the safe stop, not the stop's {want}",
                    k + 1
                );
            }
        }
        assert!(
            checked > 2000,
            "{robot}: {checked} ticks of the stop recorded"
        );
        let r = summary.robot(robot).unwrap();
        assert_eq!(r.last_seq, Some(ticks), "{robot} reached the end");
    }
}
