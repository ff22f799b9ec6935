//! The soak report's rules on small constructed inputs: fault lines, which robots a fault
//! concerns, gap classification, the stop check, the reorder buffer, memory lives.

use std::path::Path;

use plant_sim::watchdog::SafeStop;
use protocol::{Mode, StateMsg};

use super::clock::Clock;
use super::consistency::{merge_windows, RobotCheck, StopInput};
use super::faults::{parse_faults, Fault, FaultKind, Topology};
use super::memory::{memory_rows, parse_rss};
use super::stops::Stop;
use crate::fleet::Fleet;

const T0: u64 = 1_000_000_000_000;
const DT: f64 = 0.005;

/// An arm on host b controlled from host c, an omni all on a, the coordinator on a.
fn fleet() -> Fleet {
    let text = r#"
[run]
name = "soak-unit"
duration = 10.0
dt = 0.005

[references.circle]
type = "circle"
center = [1.2, 0.0]
radius = 0.3
omega = 0.5

[[robots]]
id = "arm"
kind = "scara2"
reference = "circle"
funnel_x = { p = 0.2, q = 0.02, mu = 0.1 }
funnel_v = { p = 2.0, q = 0.02, mu = 0.1 }
v_bar = 6.0
tau_bar = 10.0
brake = [3.0, 2.0]
bounds = { m_lower = 1.5, m_i = 1.6, v_m = 5.0, d_bar = 2.0, a_r = 6.0 }
plant_host = "b"
controller_host = "c"

[[robots]]
id = "omni"
kind = "omni"
reference = "circle"
funnel_x = { p = 0.1, q = 0.01, mu = 0.1 }
v_bar = [0.07, 0.07, 0.1]
bounds = { d_bar = 0.005 }

[deploy]
hosts = { a = "10.0.0.1", b = "10.0.0.2", c = "10.0.0.3" }
coordinator_host = "a"
default_host = "a"
"#;
    Fleet::load_str("soak-unit.toml", text).expect("the test manifest")
}

fn topo() -> Topology {
    Topology::of_fleet(&fleet(), Path::new("soak-unit.toml")).expect("topology")
}

fn fault(kind: FaultKind, host: &str, start_s: f64, end_s: f64) -> Fault {
    Fault {
        kind,
        host: host.into(),
        start_unix_ns: T0 + (start_s * 1e9) as u64,
        end_unix_ns: T0 + (end_s * 1e9) as u64,
        line: 1,
    }
}

fn clock() -> Clock {
    Clock {
        mode: Mode::Realtime,
        t0_unix_ns: T0,
        dt: DT,
        ticks: 1000,
    }
}

fn state(seq: u64, x: [f64; 2], v: [f64; 2], u: [f64; 2]) -> StateMsg {
    StateMsg {
        robot: "arm".into(),
        run_id: 1,
        seq,
        t: seq as f64 * DT,
        x: x.to_vec(),
        v: v.to_vec(),
        d: vec![0.0, 0.0],
        u_applied: u.to_vec(),
        deadline_misses: 0,
        clamps: 0,
        rtt_ns: 0,
        late_rtt_ns: 0,
        tick_late_ns: 0,
    }
}

fn arm_check(stops: Vec<Stop>, windows: Vec<(u64, u64)>) -> RobotCheck {
    let f = fleet();
    let cfg = f.robot("arm").expect("arm");
    let model = plant_sim::build::model_for(cfg).expect("model");
    let stop = SafeStop::for_robot(cfg, &model);
    assert_eq!(
        stop,
        SafeStop::Brake(vec![3.0, 2.0]),
        "the manifest's gains"
    );
    let mut c = clock();
    c.ticks = 0;
    RobotCheck::new(
        "arm",
        c,
        StopInput { model, stop },
        stops,
        merge_windows(windows, 500_000_000),
    )
}

#[test]
fn a_bad_fault_line_is_refused_naming_file_and_line() {
    let t = topo();
    let p = Path::new("out/faults.jsonl");
    let good = r#"{"kind": "link-cut", "host": "b", "start_unix_ns": 5, "end_unix_ns": 9}"#;
    let ok = parse_faults(p, &format!("{good}\n\n{good}\n"), &t).expect("two faults");
    assert_eq!((ok.len(), ok[0].line, ok[1].line), (2, 1, 3));
    for (bad, want) in [
        (
            r#"{"kind": "reboot", "host": "b", "start_unix_ns": 5, "end_unix_ns": 9}"#,
            "not a fault",
        ),
        (
            r#"{"kind": "link-cut", "host": "z", "start_unix_ns": 5, "end_unix_ns": 9}"#,
            "unknown host \"z\"",
        ),
        (
            r#"{"kind": "link-cut", "host": "b", "start_unix_ns": 9, "end_unix_ns": 5}"#,
            "before start",
        ),
        ("{not json", "not a fault"),
    ] {
        let e = parse_faults(p, &format!("{good}\n{bad}\n"), &t)
            .expect_err(bad)
            .to_string();
        assert!(e.starts_with("out/faults.jsonl:2: "), "{e}");
        assert!(e.contains(want), "{e}");
    }
}

#[test]
fn faults_concern_the_robots_whose_loop_or_states_cross_them() {
    let t = topo();
    let expect = |k, h| t.stops_expected(&fault(k, h, 0.0, 1.0));
    assert_eq!(expect(FaultKind::ControllerKill, "c"), ["arm"]);
    assert_eq!(expect(FaultKind::ControllerKill, "a"), ["omni"]);
    assert_eq!(expect(FaultKind::LinkCut, "b"), ["arm"]);
    assert_eq!(expect(FaultKind::LinkCut, "c"), ["arm"]);
    assert!(expect(FaultKind::CoordinatorRestart, "a").is_empty());
    // the arm's states cross b's link (not c's); the omni's cross none
    let gap = |k, h, r| t.explains_gap(&fault(k, h, 0.0, 1.0), r);
    assert!(gap(FaultKind::LinkCut, "b", "arm"));
    assert!(!gap(FaultKind::LinkCut, "c", "arm"));
    assert!(!gap(FaultKind::LinkCut, "b", "omni"));
    assert!(!gap(FaultKind::ControllerKill, "c", "arm"));
    assert!(gap(FaultKind::CoordinatorRestart, "a", "omni"));
}

#[test]
fn a_gap_outside_the_faults_is_flagged_and_one_inside_a_cut_is_not() {
    // a cut from 1.0 s to 2.0 s (ticks 200..400): slack 0.5 s covers ticks 100..=500
    let cut = fault(FaultKind::LinkCut, "b", 1.0, 2.0);
    let mut c = arm_check(vec![], vec![(cut.start_unix_ns, cut.end_unix_ns)]);
    let s = |k| state(k, [0.1, 0.2], [0.0, 0.0], [0.0, 0.0]);
    let seqs = (0..150).chain(420..700).chain(720..800);
    for k in seqs {
        c.push(s(k), 0);
    }
    let f = c.finish();
    assert_eq!((f.gaps_in_faults, f.missing_in_faults), (1, 270));
    assert_eq!(f.gaps_outside.len(), 1, "{:?}", f.gaps_outside);
    assert_eq!(
        (f.gaps_outside[0].from_seq, f.gaps_outside[0].len),
        (700, 20)
    );
    assert_eq!(f.missing_outside, 20);
    assert_eq!(f.violation_count, 0, "{:?}", f.violations);
    // just past the slack: 501 is missing too, outside
    let mut c = arm_check(vec![], vec![(cut.start_unix_ns, cut.end_unix_ns)]);
    for k in (0..150).chain(502..510) {
        c.push(s(k), 0);
    }
    assert_eq!(c.finish().gaps_outside.len(), 1);
}

#[test]
fn a_command_applied_during_a_stop_is_flagged() {
    let stop = Stop {
        robot: "arm".into(),
        start_tick: 10,
        end_tick: Some(14),
        start_wall_ns: 0,
        end_wall_ns: None,
    };
    let mut c = arm_check(vec![stop], vec![]);
    // ticks 10..14 are braked: u(k) = clamp(−K_b ⊙ v(k−1)) with K_b = (3, 2), |u| ≤ 10
    let v = |k: u64| [1.0 + k as f64, -0.5];
    let brake = |k: u64| {
        let v = v(k);
        [(-3.0 * v[0]).clamp(-10.0, 10.0), -2.0 * v[1]]
    };
    for k in 0..20u64 {
        let u = match k {
            // one command through (off by 1e-9) in the stop
            13 => [brake(12)[0], brake(12)[1] + 1e-9],
            11..=14 => brake(k - 1),
            _ => [0.7, 0.7],
        };
        c.push(state(k, [0.3, 0.4], v(k), u), 0);
    }
    let f = c.finish();
    assert_eq!(
        f.stop_ticks_checked, 4,
        "states 11..=14 follow a stopped tick"
    );
    assert_eq!(f.violation_count, 1, "{:?}", f.violations);
    assert_eq!(f.violations[0].seq, 13);
    assert!(f.violations[0]
        .what
        .contains("during the safe stop at tick 12"));
}

#[test]
fn states_out_of_order_are_reordered_and_a_differing_duplicate_is_flagged() {
    let mut c = arm_check(vec![], vec![]);
    let s = |k, x| state(k, [x, 0.0], [0.0, 0.0], [0.0, 0.0]);
    for k in [0, 2, 1, 3, 3, 4] {
        c.push(s(k, 0.1), 0);
    }
    c.push(s(4, 0.2), 0);
    let mut bad_t = s(5, 0.1);
    bad_t.t += 1e-6;
    c.push(bad_t, 0);
    let mut nan = s(6, 0.1);
    nan.v[1] = f64::NAN;
    c.push(nan, 0);
    let f = c.finish();
    assert_eq!((f.states, f.duplicates, f.seqs), (7, 2, Some((0, 6))));
    assert!(f.gaps_outside.is_empty());
    let whats: Vec<(u64, &str)> = f
        .violations
        .iter()
        .map(|v| (v.seq, v.what.as_str()))
        .collect();
    assert_eq!(whats.len(), 3, "{whats:?}");
    assert!(
        whats[0].0 == 4 && whats[0].1.contains("differently: x"),
        "{whats:?}"
    );
    assert!(
        whats[1].0 == 5 && whats[1].1.contains("is not seq·dt"),
        "{whats:?}"
    );
    assert!(
        whats[2].0 == 6 && whats[2].1.contains("v is not finite"),
        "{whats:?}"
    );
}

#[test]
fn memory_is_measured_per_process_life() {
    // ctl restarted at minute 3: its first sample caught it starting (50 KiB)
    let text = "0\tctl\t10\t900\n1\tctl\t10\t1000\n2\tctl\t10\t1040\n3\tctl\t11\t50\n\
                4\tctl\t11\t2000\n5\tctl\t11\t2200\n\
                1\trouter\t5\t100\n10\trouter\t5\t104\n30\trouter\t5\t103\n";
    let rows = memory_rows(&parse_rss(Path::new("rss.tsv"), text).expect("rss"));
    assert_eq!(rows.len(), 3);
    let (a, b, r) = (&rows[0], &rows[1], &rows[2]);
    assert!(a.restarted && a.pid == 10 && a.base == (1, 1000) && a.flat);
    assert!((a.growth - 0.04).abs() < 1e-12);
    assert!(b.pid == 11 && b.base == (4, 2000) && !b.flat, "{b:?}");
    assert!((b.worst_growth - 0.1).abs() < 1e-12);
    assert!(!r.restarted && r.at_10 == Some((10, 104)) && r.at_30 == Some((30, 103)));
    assert!((r.worst_growth - 0.04).abs() < 1e-12 && r.flat);
    assert!(
        a.anon.is_none() && a.file.is_none(),
        "no parts sampled: {a:?}"
    );
    let e = parse_rss(Path::new("rss.tsv"), "1\tctl\tx\t5\n").expect_err("bad pid");
    assert!(e.to_string().starts_with("rss.tsv:1: pid \"x\""), "{e}");
}

/// With RssAnon and RssFile sampled, the anonymous part is judged on its own: here the
/// resident set grows 6 % (file-backed pages), the anonymous part 2 %; and the other way.
#[test]
fn the_anonymous_part_of_the_memory_is_judged_on_its_own() {
    let text = "1\tcoord\t7\t1000\t500\t500\n5\tcoord\t7\t1060\t510\t550\n\
                9\tcoord\t7\t1030\t505\t525\n\
                1\trouter\t8\t1000\t200\t800\n9\trouter\t8\t1030\t230\t800\n";
    let rows = memory_rows(&parse_rss(Path::new("rss.tsv"), text).expect("rss"));
    let (c, r) = (&rows[0], &rows[1]);
    assert!(!c.flat && (c.worst_growth - 0.06).abs() < 1e-12, "{c:?}");
    let a = c.anon.as_ref().expect("anon sampled");
    assert!(
        a.flat && (a.worst_growth - 0.02).abs() < 1e-12 && a.last_kib == 505,
        "{a:?}"
    );
    assert_eq!(c.file, Some((500, 525)));
    assert!(r.flat, "RSS +3 %: {r:?}");
    let a = r.anon.as_ref().expect("anon sampled");
    assert!(
        !a.flat && (a.growth - 0.15).abs() < 1e-12,
        "anon +15 %: {a:?}"
    );
    let e = parse_rss(Path::new("rss.tsv"), "1\tctl\t3\t5\t4\n").expect_err("5 fields");
    assert!(e.to_string().contains("5 fields"), "{e}");
    let e = parse_rss(Path::new("rss.tsv"), "1\tctl\t3\t5\t4\tz\n").expect_err("file");
    assert!(e.to_string().contains("file_kib \"z\""), "{e}");
}

#[test]
fn faults_are_matched_with_the_stops_they_caused() {
    let t = topo();
    let c = clock();
    let kill = fault(FaultKind::ControllerKill, "c", 1.0, 1.5);
    let mut cut = fault(FaultKind::LinkCut, "b", 3.0, 5.0);
    cut.line = 2;
    let stop = |robot: &str, start_s: f64, end_s: f64| Stop {
        robot: robot.into(),
        start_tick: c
            .tick_of_wall(T0 + (start_s * 1e9) as u64)
            .expect("realtime"),
        end_tick: Some(c.tick_of_t(end_s)),
        start_wall_ns: T0 + (start_s * 1e9) as u64,
        end_wall_ns: Some(T0 + (end_s * 1e9) as u64),
    };
    let stops: std::collections::BTreeMap<String, Vec<Stop>> = [
        // the arm stops 0.1 s after the kill and resumes 0.3 s after the restart; the cut
        // that should stop it does not; the omni stops in the cut's window, unexpected,
        // and once more at 9 s, explained by nothing
        ("arm".to_string(), vec![stop("arm", 1.1, 1.8)]),
        (
            "omni".to_string(),
            vec![stop("omni", 4.0, 4.5), stop("omni", 9.0, 9.5)],
        ),
    ]
    .into_iter()
    .collect();
    let faults = [kill, cut];
    let tick = |i: usize, _: &str| c.tick_of_wall(faults[i].start_unix_ns);
    let o = super::stops::outcomes(&faults, &t, &stops, &tick);
    let arm = &o[0].stops[0];
    assert_eq!(
        (arm.fault_tick, arm.stop_tick, arm.latency_ticks),
        (Some(200), Some(220), Some(20))
    );
    assert!((arm.resumed_after_end_s.expect("resumed") - 0.3).abs() < 1e-9);
    assert!((arm.resumed_after_start_s.expect("resumed") - 0.8).abs() < 1e-9);
    assert_eq!(
        (o[1].not_stopped.as_slice(), o[1].unexpected.as_slice()),
        (&["arm".to_string()][..], &["omni".to_string()][..])
    );
    let k = super::stops::by_kind(&o);
    assert_eq!((k[0].count, k[0].worst_latency_ticks), (1, Some(20)));
    assert_eq!(k[1].not_stopped, ["arm (line 2)"]);
    assert_eq!(k[2].count, 0);
    let u = super::stops::unexplained(&faults, &t, &stops);
    let u: Vec<(&str, u64)> = u.iter().map(|s| (s.robot.as_str(), s.start_tick)).collect();
    assert_eq!(u, [("omni", 800), ("omni", 1800)]);
}

#[test]
fn an_unclosed_stop_is_checked_up_to_the_next_gap_only() {
    let stop = Stop {
        robot: "arm".into(),
        start_tick: 10,
        end_tick: None,
        start_wall_ns: 0,
        end_wall_ns: None,
    };
    let cut = fault(FaultKind::CoordinatorRestart, "a", 0.0, 1.0);
    let mut c = arm_check(vec![stop], vec![(cut.start_unix_ns, cut.end_unix_ns)]);
    let v = [0.5, 0.25];
    let brake = [-1.5, -0.5];
    for k in (0..15).chain(40..50) {
        // braked from 11 to 14; commands again after the gap (its close was lost there)
        let u = if (11..15).contains(&k) {
            brake
        } else {
            [0.7, 0.7]
        };
        c.push(state(k, [0.3, 0.4], v, u), 0);
    }
    let f = c.finish();
    assert_eq!(
        (f.stop_ticks_checked, f.violation_count),
        (4, 0),
        "{:?}",
        f.violations
    );
    assert_eq!((f.unclosed_cut_at_gap, f.gaps_in_faults), (1, 1));
}
